"""How the reports name and print things: weightings, optimizers, scores, p-values and
Markdown tables, shared by the tables, the figures and the summary."""
from __future__ import annotations

import math

from ..problem import weighting_label, weighting_text  # noqa: F401 (the reports' names for them)

DISPLAY_NAMES = {"ccd": "CCD", "gps": "GPS", "nms": "NMS", "asa": "ASA", "cma": "CMA",
                 "pso": "PSO", "firefly": "Firefly"}


def display_name(optimizer: str) -> str:
    """'CMA': an optimizer as the paper names it."""
    return DISPLAY_NAMES.get(optimizer, optimizer)


def score_text(value: float) -> str:
    """A score as Table 1 prints it: 4 significant digits, '(unstable)' for +inf."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if math.isinf(value):
        return "(unstable)"
    return f"{value:.4g}"


def bound_text(value: float) -> str:
    """A quartile of an interquartile range: 4 significant digits or 'inf'."""
    return "inf" if math.isinf(value) else f"{value:.4g}"


def p_text(p: float) -> str:
    """A p-value: 3 significant digits, scientific notation below 1e-4."""
    if p is None or math.isnan(p):
        return "n/a"
    return f"{p:.3g}" if p >= 1e-4 else f"{p:.1e}"


def bullets(items) -> str:
    """A Markdown list, one item a line."""
    return "\n".join(f"- {item}" for item in items)


def markdown_table(header: list[str], rows: list[list[str]], align: list[str] | None = None) -> str:
    """A GitHub-flavoured Markdown table; align holds 'l' or 'r' per column."""
    align = align or ["l"] * len(header)
    rule = ["---:" if a == "r" else "---" for a in align]

    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    return "\n".join([line(header), "| " + " | ".join(rule) + " |", *map(line, rows)])
