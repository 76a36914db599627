"""The sensitivity figure and summary lines, drawn from a `sensitivity_<weighting>.csv` alone
(study/sensitivity.py writes it; nothing is simulated here).

The figure has one small panel per parameter: the score against the parameter's value,
the design marked, the values where a point breaks a limit (a damping ratio or a
[constraints] limit: the penalty jumps), is implausible or fails shaded, the points that
bisection added (where a limit ends the window) marked, and the 1 % window drawn as a band
under its score level, each end's kind in the title. The k1 panel has the sag each spring
rate gives on its top axis.
"""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import MaxNLocator

from .. import design
from ..files import read_csv_exact
from ..problem import weighting_text
from ..study import sensitivity
from . import style
from .drawing import INLINE
from .formatting import markdown_table

WINDOW_COLOUR = "#a1d99b"
WINDOW_LINE = "#41ab5d"
LIMIT_COLOUR = style.RIM            # breaks a damping-ratio or [constraints] limit: the penalty jumps
IMPLAUSIBLE_COLOUR = style.AIR      # implausible: judged, not penalized
FAILED_COLOUR = "#525252"
BISECTION_COLOUR = "#d94801"
CURVE_COLOUR = style.FRAME
OFF_SCALE_SHARE = 0.06              # the top of a panel where off-scale points are drawn
UNITS = {p.name: p.unit for p in design.PARAMETERS}


def read_table(path: str | Path) -> pd.DataFrame:
    """A sensitivity CSV, its text columns read as text (empty, not NaN). A table written before
    the sweeps had bisection points and recorded their ends' kinds gets the columns it lacks:
    no bisection point, and an end's kind known only when it was open."""
    text = ("parameter", "reason", "implausible_reasons", "broken_limits", "active_limits",
            "window_low_end", "window_high_end")
    table = read_csv_exact(path, dtype={column: str for column in text})
    for side in ("low", "high"):
        if f"window_{side}_end" not in table and f"window_{side}_open" in table:
            table[f"window_{side}_end"] = np.where(table[f"window_{side}_open"], sensitivity.OPEN, "")
    for column, default in sensitivity.ADDED_COLUMNS.items():
        if column not in table:
            table[column] = default
    for column in text:
        if column in table:
            table[column] = table[column].fillna("")
    return table


def tables_in(paths, notes: list[str] | None = None) -> list[tuple[tuple[float, float], pd.DataFrame, Path]]:
    """The sensitivity CSVs (a folder's, or those given), each with its weighting, in the paper's
    order ([1, 0] first); one that cannot be read is left out with a note."""
    if isinstance(paths, (str, Path)):
        paths = Path(paths).glob("sensitivity_w*.csv")
    found = []
    for path in map(Path, paths):
        try:
            table = read_table(path)
            missing = set(sensitivity.COLUMNS) - set(table.columns)      # read_table fills the added ones
            if missing:
                raise ValueError(f"it lacks {', '.join(sorted(missing))}")
        except (ValueError, OSError) as error:
            (notes if notes is not None else []).append(f"{path.name} could not be read ({error}): not drawn")
            continue
        if len(table):
            found.append(((float(table["w_gf"].iloc[0]), float(table["w_rc"].iloc[0])), table, path))
    return sorted(found, key=lambda item: (-item[0][0], item[0][1]))


# ---- The figure --------------------------------------------------------------------------------

SCORE_LABEL = "score (w_gf GF + w_rc RC + penalty)"

def figure(table: pd.DataFrame, path: str | Path, title: str | None = None) -> Path:
    """sensitivity_<weighting>.png: a 2 x 4 grid of panels, one per parameter."""
    weights = (float(table["w_gf"].iloc[0]), float(table["w_rc"].iloc[0]))
    fig = style.figure(15.0, 7.6)
    axes = fig.subplots(2, 4).ravel()
    for ax, name in zip(axes, design.NAMES):
        rows = table[table["parameter"] == name].sort_values("value")
        if rows.empty:
            ax.set_axis_off()
            continue
        _panel(ax, rows, name)
    fig.legend(handles=_legend_handles(), loc="outside lower center", ncols=4, fontsize=8, frameon=False)
    style.title(fig, title, f"Sensitivity around the best design of {weighting_text(*weights)}: "
                            f"score against each parameter alone, the others held")
    return style.save(fig, path)


def _panel(ax, rows: pd.DataFrame, name: str) -> None:
    values, scores = rows["value"].to_numpy(float), rows["score"].to_numpy(float)
    first = rows.iloc[0]
    design_value, design_score = float(first["design_value"]), float(first["design_score"])
    level = design_score + sensitivity.WINDOW * abs(design_score)
    low, high = _score_range(rows, design_score, level)
    _shade(ax, values, rows)
    if math.isfinite(first["window_low"]):
        ax.axvspan(first["window_low"], first["window_high"], ymax=0.04, color=WINDOW_COLOUR, lw=0)
        ax.axhline(level, color=WINDOW_LINE, lw=1.0, ls="--")
    shown = np.isfinite(scores) & (scores <= high)
    ax.plot(values[shown], scores[shown], "-o", color=CURVE_COLOUR, ms=3, lw=1.2)
    bisected = shown & rows["bisection"].to_numpy(bool)
    if bisected.any():
        ax.plot(values[bisected], scores[bisected], "d", color=BISECTION_COLOUR, ms=4, zorder=4)
    top = high + (high - low) * OFF_SCALE_SHARE
    for off, marker, colour in ((~shown & np.isfinite(scores), "^", LIMIT_COLOUR),
                                (~np.isfinite(scores), "x", FAILED_COLOUR)):
        if off.any():       # an empty unclipped line would upset the layout
            ax.plot(values[off], np.full(off.sum(), top), marker, color=colour, ms=5, clip_on=False)
    if math.isfinite(design_score):
        ax.plot([design_value], [design_score], "*", color="black", ms=11, zorder=5)
    ax.set_ylim(low, top)
    ax.set_xlim(values.min(), values.max())
    ax.set_xlabel(f"{name} [{UNITS[name]}]", fontsize=9)
    ax.set_ylabel(SCORE_LABEL, fontsize=9)       # each panel has its own scale
    ax.set_title(_panel_title(first), fontsize=8.5)
    ax.tick_params(labelsize=8)
    ax.ticklabel_format(axis="y", useOffset=False)
    if name == "k1":
        _sag_axis(ax, rows)


def _score_range(rows: pd.DataFrame, design_score: float, level: float) -> tuple[float, float]:
    """The scores a panel shows: those of the points that break no limit (a penalty of 100 or
    more would flatten the rest), the design's and its
    1 % level (so a flat curve looks flat against the window); the rest are drawn off scale."""
    scores = rows["score"].to_numpy(float)
    within = np.isfinite(scores) & (rows["broken_limits"] == "").to_numpy()
    kept = [*scores[within], *(v for v in (design_score, level) if math.isfinite(v))]
    if not kept:
        return 0.0, 1.0
    low, high = min(kept), max(kept)
    pad = 0.05 * (high - low) or 0.05 * (abs(high) or 1.0)
    return low - pad, high + pad


def _shade(ax, values: np.ndarray, rows: pd.DataFrame) -> None:
    """Each point's share of the axis (to the midpoints with its neighbours), shaded when it
    breaks a limit, fails, or is implausible."""
    edges = np.concatenate([[values[0]], (values[1:] + values[:-1]) / 2, [values[-1]]])
    for i, (_, row) in enumerate(rows.iterrows()):
        if bool(row["failed"]):
            colour, alpha = FAILED_COLOUR, 0.25
        elif row["broken_limits"]:
            colour, alpha = LIMIT_COLOUR, style.RIM_ALPHA
        elif not bool(row["plausible"]):
            colour, alpha = IMPLAUSIBLE_COLOUR, 0.45
        else:
            continue
        ax.axvspan(edges[i], edges[i + 1], color=colour, alpha=alpha, lw=0)


def _panel_title(row) -> str:
    """'+-10 %: +0.23 % / -0.21 %' and the window, '46 (bound) to 131 (bound)' (window_text)."""
    minus, plus = (_percent_text(row[f"change_{side}_10_percent"]) for side in ("minus", "plus"))
    return f"-10 %: {minus}, +10 %: {plus}\nwindow {window_text(row)}"


def _percent_text(value: float) -> str:
    return "n/a" if not math.isfinite(value) else f"{value:+.3g} %"


# What ends a window, beside the end's value; a bare value is where the score crossed the level.
END_NOTES = {sensitivity.BOUND: " (bound)", sensitivity.LIMIT: " (limit)", sensitivity.FAILURE: " (failure)"}


def window_text(row) -> str:
    """The 1 % window as '6.792 (limit) to 7.032': '…' marks an end where the sweep ended inside
    it (it goes on beyond), '(bound)' one at the parameter's [constraints] bound, '(limit)' one
    where a limit's penalty begins (located by bisection), '(failure)' one where the next point
    failed; a bare value is where the score crossed the 1 % level."""
    if not math.isfinite(row["window_low"]):
        return "n/a"
    low, high = (f"{row[f'window_{side}']:.4g}" for side in ("low", "high"))
    low = "…" + low if bool(row["window_low_open"]) else low + END_NOTES.get(row["window_low_end"], "")
    high = high + ("…" if bool(row["window_high_open"]) else END_NOTES.get(row["window_high_end"], ""))
    return f"{low} to {high}"


def _sag_axis(ax, rows: pd.DataFrame) -> None:
    """The sag each k1 gave (read from the rows, which record it) on the panel's top axis."""
    known = rows[np.isfinite(rows["sag_percent"].to_numpy(float))]
    if len(known) < 2:
        return
    k1, sag = known["value"].to_numpy(float), known["sag_percent"].to_numpy(float)
    axis = ax.secondary_xaxis("top", functions=(lambda v: np.interp(v, k1, sag),
                                                lambda s: np.interp(s, sag[::-1], k1[::-1])))
    ticks = MaxNLocator(5).tick_values(sag.min(), sag.max())
    axis.set_xticks([t for t in ticks if sag.min() <= t <= sag.max()])
    axis.set_xlabel("sag [%]", fontsize=8)
    axis.tick_params(labelsize=7)


def _legend_handles() -> list:
    return [Line2D([], [], color=CURVE_COLOUR, marker="o", ms=3, label="score"),
            Line2D([], [], color="black", marker="*", ls="", ms=10, label="the design"),
            Line2D([], [], color=BISECTION_COLOUR, marker="d", ls="", ms=4, label="bisection point (a limit's edge)"),
            Patch(color=WINDOW_COLOUR, label="1 % window (score within 1 % of the design's, - -)"),
            Patch(color=LIMIT_COLOUR, alpha=style.RIM_ALPHA, label="breaks a limit: damping ratio or [constraints] (^: off scale)"),
            Patch(color=IMPLAUSIBLE_COLOUR, alpha=0.45, label="implausible"),
            Patch(color=FAILED_COLOUR, alpha=0.25, label="failed (x)")]


def write_figures(paths, notes: list[str] | None = None,
                  drawer=INLINE) -> list[tuple[tuple[float, float], pd.DataFrame, Path]]:
    """sensitivity_<weighting>.png beside each sensitivity CSV (of a folder, or those given),
    drawn from the CSV alone (by ``drawer``, reports/drawing.py): (weights, table, png)."""
    written = []
    for weights, table, path in tables_in(paths, notes):
        png = path.with_suffix(".png")
        drawer.submit(figure, table, png)
        written.append((weights, table, png))
    return written


def write_sweeps(tables: dict, out_dir: str | Path) -> list[tuple[tuple[float, float], pd.DataFrame, Path]]:
    """simulate's sweeps: each weighting's sensitivity_<weighting>.csv, then its figure drawn
    from it, into out_dir."""
    paths = [sensitivity.write_table(sensitivity.csv_path(out_dir, weights), rows) for weights, rows in tables.items()]
    return write_figures(paths)


# ---- The words -----------------------------------------------------------------------------------

def summary_rows(table: pd.DataFrame) -> pd.DataFrame:
    """One row per parameter: its summary columns."""
    return table.drop_duplicates("parameter").set_index("parameter")[list(sensitivity.SUMMARY_COLUMNS)]


def strongest(table: pd.DataFrame, within_limits: bool = False) -> tuple[str, float, str] | None:
    """The parameter whose +-10 % move changes the score most: its name, that change (the
    larger of its two moves, in % of the design's score; a failed move is infinite) and the
    limits that move breaks. within_limits: among the moves that break no limit.
    None when no move qualifies."""
    moves = []
    for name, row in summary_rows(table).iterrows():
        for side, factor in (("minus", 1 - sensitivity.STEP), ("plus", 1 + sensitivity.STEP)):
            point = table[(table["parameter"] == name) & (table["value"] == row["design_value"] * factor)]
            change = row[f"change_{side}_10_percent"]
            broken = str(point["broken_limits"].iloc[0]) if len(point) else ""
            if math.isnan(change) or (within_limits and broken):
                continue
            moves.append((abs(change), name, broken))
    if not moves:
        return None
    change, name, broken = max(moves, key=lambda move: move[0])
    return name, change, broken


def summary_lines(table: pd.DataFrame, png: str, csv: str) -> list[str]:
    """summary.md's lines about one weighting's sweeps: the strongest knob (and the strongest
    within the limits, when a limit decides the first), then a table of each parameter's
    +-10 % changes and window."""
    weights = (float(table["w_gf"].iloc[0]), float(table["w_rc"].iloc[0]))
    rows = summary_rows(table)
    lines = [f"- {weighting_text(*weights)} ([{png}]({png}), [{csv}]({csv})), the design scoring "
             f"{rows['design_score'].iloc[0]:.5g}:"]
    first = strongest(table)
    if first is None:
        return lines + ["  no +-10 % move could be scored.", ""]
    name, change, broken = first
    lines[-1] += f" a +-10 % move of **{name}** changes the score most, by up to {change:.3g} %"
    lines[-1] += f" (it breaks {broken})." if broken else "."
    free = strongest(table, within_limits=True) if broken else None
    if free is not None:
        lines[-1] += f" Of the moves that break no limit, **{free[0]}**'s changes it most, by {free[1]:.3g} %."
    body = [[p, f"{r['design_value']:.4g} {UNITS[p]}", _percent_text(r["change_minus_10_percent"]),
             _percent_text(r["change_plus_10_percent"]), window_text(r), lowest_text(r)] for p, r in rows.iterrows()]
    header = ["Parameter", "Design", "-10 %", "+10 %", "1 % window", "Sweep's lowest"]
    return lines + ["", markdown_table(header, body, ["l", "r", "r", "r", "r", "r"]), ""]


def lowest_text(row) -> str:
    """Where the sweep scored lowest (a bisection point just inside a limit counts), when that
    beats the design: '-5.2 % at 131'; else '-'."""
    lowest, best = row["lowest_score"], row["design_score"]
    if not (math.isfinite(best) and best and lowest < best):
        return "-"
    return f"{100.0 * (lowest - best) / abs(best):+.3g} % at {row['lowest_value']:.4g}"
