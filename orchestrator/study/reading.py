"""A study directory read from its files alone: the config, the cleaned evaluations.csv, the
best of every run, and notes on anything odd found on the way (rows cut short, runs.csv
disagreeing with evaluations.csv, a missing config)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from .. import design, limits
from ..files import read_csv_exact
from ..problem import TuningProblem
from ..study import config as study_config
from ..study import holdout
from ..study.folder import StudyFolder
from ..study.planning import PAPER_ORDER
from ..study.results import EVALUATION_COLUMNS, RIDE_FACT_COLUMNS

OPTIMIZER_ORDER = PAPER_ORDER

# Columns without which nothing can be reported.
_ESSENTIAL = ("run_id", "optimizer", "w_gf", "w_rc", "trial", "call", "score", *design.NAMES)
_NUMERIC = ("w_gf", "w_rc", "trial", "seed", "call", "batch", *design.NAMES,
            "ground_following", "ride_comfort", "penalty", "score", "wall_time", *RIDE_FACT_COLUMNS)
_REQUIRED = ["run_id", "optimizer", "w_gf", "w_rc", "trial", "call", "score"]
_BEST_COLUMNS = ["run_id", "optimizer", "w_gf", "w_rc", "trial", "seed", "best_score", "best_call",
                 *design.NAMES, "ground_following", "ride_comfort", "penalty", *RIDE_FACT_COLUMNS,
                 "plausible", "implausible_reasons", "active_limits", "calls", "last_call", "distinct_points",
                 "best_in_first_batch", "best_start_point", "complete"]


class NotAStudyError(FileNotFoundError):
    """The directory holds no study (no evaluations.csv)."""


@dataclass
class StudyResults:
    """A study directory read from its files."""
    directory: Path
    name: str
    config: dict
    evaluations: pd.DataFrame
    runs: pd.DataFrame | None          # runs.csv, None when it does not exist yet
    budget: int | None                 # calls per run, from the config (None if not given)
    bests: pd.DataFrame                # one row per run, from evaluations.csv (see run_bests)
    notes: list[str] = field(default_factory=list)
    problem: TuningProblem = TuningProblem()     # as config.toml poses it (the defaults without one)
    holdout: list[dict] = field(default_factory=list)   # holdout.csv: the bests on seeds no run rode

    @property
    def constraint_limits(self) -> limits.Limits:
        """The config's [constraints] limits."""
        return self.problem.settings.constraint_limits

    @property
    def judged(self) -> bool:
        """Whether evaluations.csv says which points are plausible (a study made before
        plausibility existed does not)."""
        return "plausible" in self.evaluations.columns

    @property
    def weightings(self) -> list[tuple[float, float]]:
        """The weightings present, in the paper's order (from [1, 0] to [0, 1])."""
        return weightings_of(self.bests)

    @property
    def optimizers(self) -> list[str]:
        return ordered_optimizers(self.bests["optimizer"])

    @property
    def incomplete(self) -> pd.DataFrame:
        return self.bests[~self.bests["complete"]]


# --------------------------------------------------------------------------- the runs' bests

def ordered_optimizers(names) -> list[str]:
    """The optimizers named, in the paper's order; unknown ones after, alphabetically."""
    present = set(map(str, names))
    known = [o for o in OPTIMIZER_ORDER if o in present]
    return known + sorted(present - set(known))


def weightings_of(bests: pd.DataFrame) -> list[tuple[float, float]]:
    """The weightings of the runs, in the paper's order (from [1, 0] to [0, 1])."""
    pairs = {(float(a), float(b)) for a, b in zip(bests["w_gf"], bests["w_rc"])}
    return sorted(pairs, key=lambda w: (-w[0], w[1]))


def bests_of(study_or_bests) -> pd.DataFrame:
    """The runs' bests of a study, or the table itself when given one."""
    return study_or_bests.bests if isinstance(study_or_bests, StudyResults) else study_or_bests


def cell_runs(bests: pd.DataFrame, optimizer: str, weighting) -> pd.DataFrame:
    """The runs of one optimizer for one weighting (one per trial)."""
    w_gf, w_rc = weighting
    return bests[(bests["optimizer"] == optimizer) & (bests["w_gf"] == w_gf) & (bests["w_rc"] == w_rc)]


def _first_batch(group: pd.DataFrame) -> pd.DataFrame:
    """A run's first batch (its start population, or its first call), from its rows in call
    order; without a batch column (an old study) its first call."""
    if "batch" not in group:
        return group.iloc[:1]
    return group[group["batch"] == group["batch"].iloc[0]]


def _design_key(row) -> tuple[float, ...]:
    """A design bit for bit: two rows are the same point exactly when their keys are equal."""
    return tuple(float(row[name]) for name in design.NAMES)


def start_points(evaluations: pd.DataFrame) -> dict[tuple[float, ...], list[tuple[str, tuple, int]]]:
    """Every point of every run's first batch (design key, as _design_key) -> the runs that
    asked it there, in the file's order: (run_id, (w_gf, w_rc), call)."""
    points: dict[tuple[float, ...], list[tuple[str, tuple, int]]] = {}
    for run_id, group in evaluations.groupby("run_id", sort=False):
        for _, row in _first_batch(group.sort_values("call", kind="stable")).iterrows():
            points.setdefault(_design_key(row), []).append(
                (str(run_id), (float(row["w_gf"]), float(row["w_rc"])), int(row["call"])))
    return points


def _start_point_of(key, weights: tuple, starts) -> str:
    """Whose start point a run's best (its design key) is, in words: 'a start point of RUN
    (call N) and ...', naming the runs of its weighting that have it (or, if none, the first
    in the file); '' if it is no start point. (A best in its own run's first batch is told
    apart before this is read: see unmoved_reasons.)"""
    owners = starts.get(key, [])
    named = [o for o in owners if o[1] == weights] or owners[:1]
    if not named:
        return ""
    return "a start point of " + " and ".join(f"{owner} (call {call})" for owner, _, call in named)


def _run_best(run_id: str, group: pd.DataFrame, finished: set[str], budget: int | None,
              starts: dict) -> dict:
    group = group.sort_values("call", kind="stable")
    scores = group["score"].to_numpy(dtype=float)
    best = group.iloc[int(np.argmin(scores))]        # first minimum; all inf: the first call
    first = group.iloc[0]
    last_call = int(group["call"].max())
    return {
        "run_id": run_id, "optimizer": first["optimizer"], "w_gf": float(first["w_gf"]),
        "w_rc": float(first["w_rc"]), "trial": int(first["trial"]),
        "seed": first["seed"] if "seed" in group else math.nan,
        "best_score": float(best["score"]), "best_call": int(best["call"]),
        **{name: float(best[name]) for name in design.NAMES},
        "ground_following": float(best.get("ground_following", math.nan)),
        "ride_comfort": float(best.get("ride_comfort", math.nan)),
        "penalty": float(best.get("penalty", math.nan)),
        **{name: float(best.get(name, math.nan)) for name in RIDE_FACT_COLUMNS},
        "plausible": bool(best["plausible"]) if "plausible" in group else None,
        "implausible_reasons": str(best.get("implausible_reasons", "")),
        "active_limits": "",
        "calls": int(len(group)), "last_call": last_call,
        "distinct_points": int(len(group.drop_duplicates(list(design.NAMES)))),
        "best_in_first_batch": "batch" in group and best["batch"] == first["batch"],
        "best_start_point": _start_point_of(_design_key(best), (float(first["w_gf"]), float(first["w_rc"])),
                                            starts),
        "complete": run_id in finished or (budget is not None and last_call >= budget),
    }


UNMOVED_SHARE = 0.25      # a run whose distinct points are fewer than this share of its calls


def unmoved_reasons(run) -> list[str]:
    """Why a run (a row of run_bests) never moved, if it did not: its best is a start point
    (a point of its own first batch, its start population or first call, or of any run's
    first batch, evaluated again), or its distinct points are under a quarter of its calls.

    A start point evaluated again is caught whichever run asked it first: Firefly asks its
    start population two points at a time, so its start points lie outside its first batch,
    and runs that share a random seed share their start points."""
    reasons = []
    if (run["best_in_first_batch"] or run["best_start_point"]) and run["calls"] > 1:
        reasons.append(_start_point_reason(run))
    if run["distinct_points"] < UNMOVED_SHARE * run["calls"]:
        why = " (in a short budget its swarm's sweeps repeat the same points)" if run["optimizer"] == "pso" else ""
        reasons.append(f"only {run['distinct_points']} distinct points in {run['calls']} calls{why}")
    return reasons


def _start_point_reason(run) -> str:
    if run["best_call"] == 1:
        return "its best is its first call"
    if run["best_in_first_batch"]:
        return "its best is a point of its start population"
    return f"its best (call {run['best_call']}) is {run['best_start_point']}, evaluated again"


def unmoved_runs(bests: pd.DataFrame) -> list[str]:
    """'<run_id>: <why>' for every run that never moved."""
    lines = []
    for _, run in bests.iterrows():
        reasons = unmoved_reasons(run)
        if reasons:
            lines.append(f"{run['run_id']}: {'; '.join(reasons)}")
    return lines


def run_bests(evaluations: pd.DataFrame, runs: pd.DataFrame | None = None,
              budget: int | None = None) -> pd.DataFrame:
    """One row per run from evaluations.csv: its best score and design (the first call that
    reached the lowest score), its calls so far, and whether the run is complete (listed in
    runs.csv, or it has reached the budget)."""
    if evaluations.empty:
        return pd.DataFrame(columns=_BEST_COLUMNS)
    finished = set(runs["run_id"].astype(str)) if runs is not None and "run_id" in runs else set()
    starts = start_points(evaluations)
    rows = [_run_best(run_id, group, finished, budget, starts)
            for run_id, group in evaluations.groupby("run_id", sort=False)]
    table = pd.DataFrame(rows, columns=_BEST_COLUMNS)
    order = {name: i for i, name in enumerate(ordered_optimizers(table["optimizer"]))}
    table["_order"] = table["optimizer"].map(order)
    table = table.sort_values(["_order", "w_gf", "w_rc", "trial"], ascending=[True, False, True, True],
                              kind="stable")
    return table.drop(columns="_order").reset_index(drop=True)


# --------------------------------------------------------------------------- reading the files

def config_value(config: dict, key: str, sections=("study", "optimizers", "optimizer", "run")):
    """A key of the study's config: from the first of the sections that has it, else top-level."""
    for section in sections:
        table = config.get(section)
        if isinstance(table, dict) and key in table:
            return table[key]
    return config.get(key)


def _read_csv(path: Path) -> pd.DataFrame:
    try:
        return read_csv_exact(path, on_bad_lines="skip", keep_default_na=True,
                           dtype={"failed_seeds": str, "reason": str, "implausible_reasons": str})
    except pd.errors.EmptyDataError:
        return pd.DataFrame()
    except (OSError, pd.errors.ParserError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read {path.name}: {error}") from None


def _as_bool(series: pd.Series) -> pd.Series:
    if series.dtype == bool:
        return series
    text = series.astype(str).str.strip().str.lower()
    return text.isin(("true", "1", "yes"))


def _clean_evaluations(table: pd.DataFrame, notes: list[str]) -> pd.DataFrame:
    missing = [c for c in _ESSENTIAL if c not in table.columns]
    if missing:
        raise ValueError(f"evaluations.csv lacks the column(s) {', '.join(missing)}; "
                         f"its columns are {', '.join(map(str, table.columns)) or 'none'}")
    table = table.copy()
    for column in _NUMERIC:
        if column in table.columns:
            table[column] = pd.to_numeric(table[column], errors="coerce")
    broken = table[_REQUIRED].isna().any(axis=1)
    if broken.any():
        notes.append(f"{int(broken.sum())} unreadable row(s) of evaluations.csv were skipped "
                     "(a row cut short while the study was writing it?)")
        table = table[~broken]
    table["run_id"] = table["run_id"].astype(str)
    table["optimizer"] = table["optimizer"].astype(str)
    table["trial"] = table["trial"].astype(int)
    table["call"] = table["call"].astype(int)
    for column in ("failed", "cached", "plausible"):
        if column in table.columns:
            table[column] = _as_bool(table[column])
    if "implausible_reasons" in table.columns:
        table["implausible_reasons"] = table["implausible_reasons"].fillna("")
    table["score"] = table["score"].fillna(math.inf)
    duplicated = table.duplicated(["run_id", "call"], keep="last")
    if duplicated.any():
        notes.append(f"{int(duplicated.sum())} repeated (run_id, call) row(s) of evaluations.csv "
                     "were ignored (the last copy is kept)")
        table = table[~duplicated]
    return table.sort_values(["run_id", "call"], kind="stable").reset_index(drop=True)


def _read_evaluations(path: Path, notes: list[str]) -> pd.DataFrame:
    raw = _read_csv(path)
    if not len(raw.columns):
        return pd.DataFrame(columns=list(EVALUATION_COLUMNS))
    return _clean_evaluations(raw, notes)


def _read_runs(path: Path) -> pd.DataFrame | None:
    if not path.is_file():
        return None
    runs = _read_csv(path)
    if "run_id" in runs.columns:
        runs["run_id"] = runs["run_id"].astype(str)
    return runs


def _check_runs(runs: pd.DataFrame, bests: pd.DataFrame, notes: list[str]) -> None:
    """Cross-check runs.csv against what evaluations.csv holds."""
    if "run_id" not in runs.columns:
        notes.append("runs.csv has no run_id column: it was ignored")
        return
    runs = runs.copy()
    runs["run_id"] = runs["run_id"].astype(str)
    by_id = bests.set_index("run_id")
    orphans = sorted(set(runs["run_id"]) - set(by_id.index))
    if orphans:
        notes.append(f"runs.csv lists {len(orphans)} run(s) with no row in evaluations.csv: "
                     + ", ".join(orphans))
    for _, run in runs.iterrows():
        if run["run_id"] in by_id.index:
            _check_run(run, by_id.loc[run["run_id"]], notes)


def _check_run(run: pd.Series, mine: pd.Series, notes: list[str]) -> None:
    """One row of runs.csv against the run's best from evaluations.csv."""
    saved = pd.to_numeric(pd.Series([run.get("best_score")]), errors="coerce").iloc[0]
    if pd.notna(saved) and not (saved == mine["best_score"]
                                or math.isclose(saved, mine["best_score"], rel_tol=1e-9)):
        notes.append(f"{run['run_id']}: runs.csv gives best_score {saved:.6g}, "
                     f"evaluations.csv {mine['best_score']:.6g}; the tables use evaluations.csv")
    calls = pd.to_numeric(pd.Series([run.get("calls")]), errors="coerce").iloc[0]
    if pd.notna(calls) and int(calls) != mine["calls"]:
        notes.append(f"{run['run_id']}: runs.csv counts {int(calls)} calls, "
                     f"evaluations.csv holds {mine['calls']}")


def _check_directory(directory: Path) -> None:
    if not directory.is_dir():
        raise NotAStudyError(f"'{directory}' is not a directory; a study directory is made by "
                             "'python -m orchestrator run' (under results/<study name>/)")
    if not (directory / "evaluations.csv").is_file():
        raise NotAStudyError(f"'{directory}' is not a study directory: it has no evaluations.csv. "
                             "A study writes evaluations.csv (and runs.csv, config.toml) as it runs: "
                             "produce one with `python -m orchestrator run [--config F]`, which "
                             "writes to results/<study name>/")


def load_study(study_dir) -> StudyResults:
    """Read a study directory; NotAStudyError if it has no evaluations.csv."""
    directory = Path(study_dir)
    _check_directory(directory)
    notes: list[str] = []
    config = StudyFolder(directory).config_or_none(notes)
    name = config["study"]["name"] if config else directory.resolve().name
    budget = config["study"]["budget"] if config else None
    problem = study_config.problem_of(config or study_config.load(None))
    evaluations = _read_evaluations(directory / "evaluations.csv", notes)
    runs = _read_runs(directory / "runs.csv")
    bests = run_bests(evaluations, runs, budget)
    bests["active_limits"] = [_active_limits(row, problem) for _, row in bests.iterrows()]
    if "plausible" not in evaluations.columns and len(evaluations):
        notes.append("evaluations.csv has no plausibility columns (a study made before they existed): "
                     "no design is judged; run the study again to judge them")
    if runs is not None:
        _check_runs(runs, bests, notes)
    else:
        notes.append("no runs.csv yet (the study writes it when every run is done): a run is "
                     "counted complete once it has used its budget"
                     + ("" if budget else ", which config.toml does not give"))
    return StudyResults(directory, name, config or {}, evaluations, runs, budget, bests, notes, problem,
                        holdout.read(directory))


def _active_limits(best: pd.Series, problem: TuningProblem) -> str:
    """The [constraints] limits a run's best sits on (within 1 %) or beyond."""
    if not problem.constrained or not math.isfinite(best["best_score"]):
        return ""
    facts = limits.RideFacts(**{name: best[name] for name in RIDE_FACT_COLUMNS}, duration=problem.settings.duration)
    return problem.active_limits([best[n] for n in design.NAMES], facts)
