"""The study's CSV files: their columns, and writing and reading them safely.

evaluations.csv gets one row per objective call, appended as the call is told to its
optimizer, so a killed study loses at most the row being written; a write that fails (disk
full, file system gone read-only) is cut back off, so the file never ends in half a row. Floats
are written with repr(), which round-trips exactly: a resumed study replays the very
scores its optimizers saw. When a study finishes (or resumes) the file is rewritten in
canonical order (run, then call), so the same config gives the same file however many
workers ran it. See docs/reading_results.md for the meaning of every column.
"""
from __future__ import annotations

import csv
import io
import math
import os
from contextlib import suppress
from pathlib import Path

from .. import design, limits
from ..files import naming
from ..problem import weighting_label
from ..sim.outcomes import PointResult

# What a point did and whether a rider could fit it (docs/constraints.md).
RIDE_FACT_COLUMNS = ("rim_strikes", "rim_time", "bottom_outs", "airborne_time", "sag_percent",
                     "tire_compression_percent")
PLAUSIBILITY_COLUMNS = (*RIDE_FACT_COLUMNS, "plausible", "implausible_reasons")
EVALUATION_COLUMNS = (
    "run_id", "optimizer", "w_gf", "w_rc", "trial", "seed", "call", "batch", *design.NAMES,
    "ground_following", "ride_comfort", "penalty", "score", "failed", "failed_seeds", "reason",
    *PLAUSIBILITY_COLUMNS, "cached", "wall_time",
)
RUN_COLUMNS = (
    "run_id", "optimizer", "w_gf", "w_rc", "trial", "seed", "best_score", "best_call", *design.NAMES,
    "best_ground_following", "best_ride_comfort", "calls", "distinct_points", "simulated_points",
    "failed_calls", "wall_time",
)
WALL_TIME_COLUMNS = ("wall_time",)


def condition_columns(tags) -> tuple[str, ...]:
    """GF and RC in each ride condition with columns of its own (EvaluationSettings.condition_tags):
    ground_following_3mps, ride_comfort_3mps, ... for speeds; ground_following_iso-C, ... in a mix."""
    return tuple(f"{objective}_{tag}" for tag in tags for objective in ("ground_following", "ride_comfort"))


def speed_columns(speeds) -> tuple[str, ...]:
    """The columns of [evaluation] speeds: ground_following_3mps, ride_comfort_3mps, ..."""
    return condition_columns(f"{speed:g}mps" for speed in speeds)


def evaluation_columns(tags=()) -> tuple[str, ...]:
    """The columns of a study's evaluations.csv: the per-condition ones follow EVALUATION_COLUMNS
    only when speeds or a mix are set, so a one-terrain, one-speed study keeps the paper's header."""
    return (*EVALUATION_COLUMNS, *condition_columns(tags))


def point_columns(point: PointResult, tags) -> dict:
    """The evaluations.csv columns that belong to a scored point (not to the call that asked it)."""
    return {"ground_following": point.ground_following, "ride_comfort": point.ride_comfort,
            "penalty": point.penalty, "failed": point.failed,
            "failed_seeds": " ".join(map(str, point.failed_seeds)), "reason": point.reason,
            **{c: getattr(point.facts, c) for c in RIDE_FACT_COLUMNS},
            "plausible": point.plausible, "implausible_reasons": point.implausible_reasons,
            **per_condition_columns(point, tags)}


def per_condition_columns(point: PointResult, tags) -> dict[str, float]:
    """condition_columns(tags) -> the point's means in each condition (inf if failed, like GF and RC)."""
    means = [value for tag in tags for value in point.by_condition.get(tag, (math.inf, math.inf))]
    return dict(zip(condition_columns(tags), means))


def point_of_row(row: dict, tags, duration: float) -> PointResult:
    """The scored point a row of evaluations.csv records (without its rides): point_columns'
    inverse, exact since floats are written with repr()."""
    facts = limits.RideFacts(**{c: row[c] for c in RIDE_FACT_COLUMNS}, duration=duration)
    columns = condition_columns(tags)
    by_condition = {tag: (row[gf], row[rc]) for tag, gf, rc in zip(tags, columns[::2], columns[1::2])}
    return PointResult(design.as_vector([row[n] for n in design.NAMES]), row["ground_following"],
                       row["ride_comfort"], row["penalty"], row["failed"], row["reason"],
                       wall_time=row["wall_time"], facts=facts, plausible=row["plausible"],
                       implausible_reasons=row["implausible_reasons"], by_condition=by_condition,
                       failed_seeds=tuple(int(v) for v in row["failed_seeds"].split()))


_INTEGERS = {"trial", "seed", "call", "batch", "best_call", "calls", "distinct_points",
             "simulated_points", "failed_calls"}
_BOOLEANS = {"failed", "cached", "plausible"}
_TEXT = {"run_id", "optimizer", "failed_seeds", "reason", "implausible_reasons", "holdout_seeds"}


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


def _csv_line(fields) -> bytes:
    text = io.StringIO()
    csv.writer(text).writerow(fields)
    return text.getvalue().encode("utf-8")


class CsvLog:
    """Append rows to a CSV, header first if the file is new, each row written whole or
    not at all: a write that fails part way is truncated back off before the error goes on."""

    def __init__(self, path: str | Path, columns):
        self.path, self.columns = Path(path), tuple(columns)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
        try:
            if os.fstat(self._fd).st_size == 0:
                self._append(_csv_line(self.columns))
        except OSError:
            os.close(self._fd)
            raise

    def write(self, row: dict) -> None:
        self._append(_csv_line([_format(row[c]) for c in self.columns]))

    def _append(self, line: bytes) -> None:
        size, written = os.fstat(self._fd).st_size, 0
        with naming(self.path):
            try:
                while written < len(line):
                    written += os.write(self._fd, line[written:])
            except OSError:
                with suppress(OSError):         # if even this fails, read_rows drops the half row
                    if os.fstat(self._fd).st_size != size:
                        os.ftruncate(self._fd, size)
                raise

    def close(self) -> None:
        os.close(self._fd)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def read_rows(path: str | Path, columns) -> list[dict]:
    """Every complete, well-formed row. A last line cut short (by a kill, or a failed write:
    malformed, or without its line end) is dropped; damage anywhere else is an error naming
    the line."""
    path = Path(path)
    if not path.exists():
        return []
    with open(path, newline="", encoding="utf-8") as f:
        text = f.read()
    lines = list(csv.reader(io.StringIO(text)))
    cut_short = lines.pop() if lines and not text.endswith("\n") else None
    if not lines:
        return []
    if tuple(lines[0]) != tuple(columns):
        missing = [c for c in columns if c not in lines[0]]
        made_before = f" (made by an earlier version: it lacks {', '.join(missing)})" if missing else ""
        raise ValueError(f"{path}: the header is not that of this file type{made_before}; "
                         f"expected {', '.join(columns)}")
    rows = []
    for number, fields in enumerate(lines[1:], 2):
        try:
            if len(fields) != len(columns):
                raise ValueError(f"{len(fields)} fields instead of {len(columns)}")
            rows.append({c: _parse(c, v) for c, v in zip(columns, fields)})
        except ValueError as error:
            if number == len(lines) and cut_short is None:   # the row in flight at a kill
                break
            raise ValueError(f"{path} line {number}: {error}") from None
    return rows


def write_rows(path: str | Path, columns, rows) -> Path:
    """Write the whole file at once, via a temporary file: a reader never sees half of it,
    and a failed write leaves the old file as it was."""
    path = Path(path)
    partial = path.with_name(f".{path.name}.partial")
    try:
        with naming(path), open(partial, "w", newline="", encoding="utf-8") as f:
            writer = csv.writer(f)
            writer.writerow(columns)
            for row in rows:
                writer.writerow([_format(row[c]) for c in columns])
        os.replace(partial, path)
    except OSError:
        with suppress(OSError):
            partial.unlink(missing_ok=True)
        raise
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


# ---- The bests' traces: traces/best_w<w_gf>-<w_rc>_seed<N>.csv and their static equilibria --

def best_tag(weights) -> str:
    """'best_w0.5-0.5': the stem of a weighting's best-design files."""
    return f"best_{weighting_label(*weights)}"


def write_best_trace(traces_dir: Path, weights, seed: int, trace, static: dict | None) -> None:
    """The trace of a weighting's best on one seed, and (beside it, one row) its static
    equilibrium outputs, from which the reports read its sag."""
    traces_dir.mkdir(exist_ok=True)
    tag = best_tag(weights)
    with naming(traces_dir):
        trace.to_csv(traces_dir / f"{tag}_seed{seed}.csv", index=False)
        if static is not None:
            write_rows(traces_dir / f"{tag}_static.csv", tuple(static), [static])


def read_best_static(traces_dir: Path, weights) -> dict[str, float] | None:
    """The static equilibrium recorded beside a best's trace; None if there is none."""
    path = Path(traces_dir) / f"{best_tag(weights)}_static.csv"
    if not path.is_file():
        return None
    with open(path, newline="", encoding="utf-8") as f:
        header, values = list(csv.reader(f))[:2]
    return {name: float(value) for name, value in zip(header, values)}
