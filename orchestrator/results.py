"""The study's CSV files: their columns, and writing and reading them safely.

evaluations.csv gets one row per objective call, appended and flushed as the call is
told to its optimizer, so a killed study loses at most the row being written. Floats
are written with repr(), which round-trips exactly: a resumed study replays the very
scores its optimizers saw. When a study finishes (or resumes) the file is rewritten in
canonical order (run, then call), so the same config gives the same file however many
workers ran it. See docs/reading_results.md for the meaning of every column.
"""
from __future__ import annotations

import csv
import math
import os
from pathlib import Path

from . import design

EVALUATION_COLUMNS = (
    "run_id", "optimizer", "w_gf", "w_rc", "trial", "seed", "call", "batch", *design.NAMES,
    "ground_following", "ride_comfort", "penalty", "score", "failed", "failed_seeds", "reason",
    "cached", "wall_time",
)
RUN_COLUMNS = (
    "run_id", "optimizer", "w_gf", "w_rc", "trial", "seed", "best_score", "best_call", *design.NAMES,
    "best_ground_following", "best_ride_comfort", "calls", "distinct_points", "simulated_points",
    "failed_calls", "wall_time",
)
WALL_TIME_COLUMNS = ("wall_time",)

_INTEGERS = {"trial", "seed", "call", "batch", "best_call", "calls", "distinct_points",
             "simulated_points", "failed_calls"}
_BOOLEANS = {"failed", "cached"}
_TEXT = {"run_id", "optimizer", "failed_seeds", "reason"}


def _format(value) -> str:
    if isinstance(value, bool):
        return "True" if value else "False"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else ("inf" if value > 0 else ("-inf" if value < 0 else "nan"))
    return str(value)


def _parse(column: str, text: str):
    if column in _TEXT:
        return text
    if column in _BOOLEANS:
        if text not in ("True", "False"):
            raise ValueError(f"{column} = {text!r} is not True or False")
        return text == "True"
    if column in _INTEGERS:
        return int(text)
    return float(text)


class CsvLog:
    """Append rows to a CSV, header first if the file is new, flushed after every row."""

    def __init__(self, path: str | Path, columns):
        self.path, self.columns = Path(path), tuple(columns)
        new = not self.path.exists() or self.path.stat().st_size == 0
        self._file = open(self.path, "a", newline="")
        self._writer = csv.writer(self._file)
        if new:
            self._writer.writerow(self.columns)
            self._file.flush()

    def write(self, row: dict) -> None:
        self._writer.writerow([_format(row[c]) for c in self.columns])
        self._file.flush()

    def close(self) -> None:
        self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_rows(path: str | Path, columns) -> list[dict]:
    """Every complete, well-formed row. A last line cut short by a kill is dropped;
    damage anywhere else is an error naming the line."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="") as f:
        lines = list(csv.reader(f))
    if not lines:
        return []
    if tuple(lines[0]) != tuple(columns):
        raise ValueError(f"{path}: the header is not that of this file type "
                         f"(expected {', '.join(columns)})")
    rows = []
    for number, fields in enumerate(lines[1:], 2):
        try:
            if len(fields) != len(columns):
                raise ValueError(f"{len(fields)} fields instead of {len(columns)}")
            rows.append({c: _parse(c, v) for c, v in zip(columns, fields)})
        except ValueError as error:
            if number == len(lines):          # the row in flight when the study was killed
                break
            raise ValueError(f"{path} line {number}: {error}") from None
    return rows


def write_rows(path: str | Path, columns, rows) -> Path:
    """Write the whole file at once (via a temporary file, so a reader never sees half)."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial")
    with open(partial, "w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(columns)
        for row in rows:
            writer.writerow([_format(row[c]) for c in columns])
    os.replace(partial, path)
    return path


def canonical_evaluations(rows: list[dict], run_order: list[str]) -> list[dict]:
    """Rows in (run, call) order, with `cached` true exactly for the calls whose point
    appeared earlier in that order: independent of which worker finished first."""
    rank = {run_id: i for i, run_id in enumerate(run_order)}
    ordered = sorted(rows, key=lambda r: (rank[r["run_id"]], r["call"]))
    simulation_time: dict[tuple, float] = {}
    for row in ordered:
        key = tuple(row[n] for n in design.NAMES)
        simulation_time[key] = max(simulation_time.get(key, 0.0), row["wall_time"])
    seen = set()
    for row in ordered:
        key = tuple(row[n] for n in design.NAMES)
        row["cached"] = key in seen
        row["wall_time"] = 0.0 if row["cached"] else simulation_time[key]
        seen.add(key)
    return ordered
