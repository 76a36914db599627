"""The study: every (optimizer, weighting, trial) run at once, their points scored by a
pool of workers, results written as they happen.

The optimizers are ask/tell searches that know nothing of this. The study asks every
run for its next batch, serves points it has already scored from a cache (a point's
GF, RC and penalty do not depend on the weighting, so runs share it), sends the rest to
an Executor, and tells a run its scores once its whole batch is back. Points that
several runs ask for at once are simulated once.

A killed study resumes from its folder: the saved scores are replayed into fresh
searches (they are deterministic given their seed), which then carry on.
"""
from __future__ import annotations

import math
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import config as study_config
from . import design, evaluation, results
from .config import RunSpec
from .evaluation import PointResult
from .optimizers import BudgetedSearch
from .progress import StudyProgress

TRACE_INTERVAL = 1e-3


class StudyExists(RuntimeError):
    pass


def point_key(x) -> tuple[float, ...]:
    """Cache key: the exact design vector (the study's settings are fixed)."""
    return tuple(float(v) for v in x)


@dataclass
class CachedPoint:
    ground_following: float
    ride_comfort: float
    penalty: float
    failed: bool
    failed_seeds: str
    reason: str
    wall_time: float

    @classmethod
    def of(cls, point: PointResult) -> "CachedPoint":
        return cls(point.ground_following, point.ride_comfort, point.penalty, point.failed,
                   " ".join(map(str, point.failed_seeds)), point.reason, point.wall_time)

    def score(self, weights) -> float:
        if self.failed:
            return math.inf
        return weights[0] * self.ground_following + weights[1] * self.ride_comfort + self.penalty


@dataclass
class Run:
    spec: RunSpec
    search: BudgetedSearch
    rows: list[dict] = field(default_factory=list)
    batch: np.ndarray | None = None      # asked, not yet told
    batch_index: int = 0
    submitted: set = field(default_factory=set)   # keys this run sent to be simulated


class Study:
    """A study folder and the machinery to fill it."""

    def __init__(self, resolved_config: dict, directory: str | Path):
        self.config = resolved_config
        self.directory = Path(directory)
        self.settings = study_config.settings_of(resolved_config)
        self.specs = study_config.runs_of(resolved_config)
        self.cache: dict[tuple, CachedPoint] = {}

    # ---- files ---------------------------------------------------------------------------

    @property
    def evaluations_path(self) -> Path:
        return self.directory / "evaluations.csv"

    @property
    def terrain_dir(self) -> Path:
        return self.directory / "terrain"

    @classmethod
    def create(cls, resolved_config: dict, directory: str | Path) -> "Study":
        directory = Path(directory)
        if (directory / "evaluations.csv").exists():
            raise StudyExists(f"{directory} already holds a study: resume it with "
                              f"`run --resume {directory}`, or choose another study name")
        directory.mkdir(parents=True, exist_ok=True)
        study_config.save(resolved_config, directory / "config.toml")
        return cls(resolved_config, directory)

    @classmethod
    def open(cls, directory: str | Path) -> "Study":
        directory = Path(directory)
        if not (directory / "config.toml").is_file():
            raise FileNotFoundError(f"{directory} is not a study folder: it has no config.toml "
                                    f"(start a study with `python -m orchestrator run`)")
        return cls(study_config.load(directory / "config.toml"), directory)

    # ---- running -------------------------------------------------------------------------

    def run(self, executor: Executor, progress: bool | None = None) -> list[dict]:
        """Run (or finish) every run; returns the runs.csv rows."""
        runs = self._restore()
        bar = StudyProgress(runs, self.config["study"]["budget"], enabled=progress)
        in_flight: dict[tuple, Future] = {}
        with results.CsvLog(self.evaluations_path, results.EVALUATION_COLUMNS) as log:
            waiting = [r for r in runs.values() if not r.search.done]
            while waiting or in_flight:
                for run in waiting:
                    if run.batch is None:
                        self._ask(run, executor, in_flight)
                for run in [r for r in waiting if r.batch is not None and self._answered(r)]:
                    self._tell(run, log)
                    bar.update(run)
                waiting = [r for r in waiting if not r.search.done]
                if in_flight and not any(r.batch is not None and self._answered(r) for r in waiting):
                    self._collect(in_flight, bar)
        bar.close()
        return self._finish(runs, executor)

    def _ask(self, run: Run, executor: Executor, in_flight: dict) -> None:
        batch = run.search.ask()
        if batch is None:
            return
        run.batch = batch
        run.batch_index += 1
        for x in batch:
            key = point_key(x)
            if key in self.cache or key in in_flight:
                continue
            unphysical = design.unphysical_reason(x)
            if unphysical:                                     # no simulation needed
                self.cache[key] = CachedPoint.of(evaluation.failed_point(x, f"unphysical: {unphysical}"))
            else:
                in_flight[key] = executor.submit(evaluation.evaluate_in_worker, np.array(key))
                run.submitted.add(key)

    def _answered(self, run: Run) -> bool:
        return all(point_key(x) in self.cache for x in run.batch)

    def _collect(self, in_flight: dict, bar: StudyProgress) -> None:
        """Wait for at least one point and cache every finished one."""
        from .workers import WorkerLost
        done, _ = wait(list(in_flight.values()), return_when=FIRST_COMPLETED)
        for key in [k for k, f in in_flight.items() if f in done]:
            future = in_flight.pop(key)
            try:
                point = future.result()
            except WorkerLost as lost:
                point = evaluation.failed_point(np.array(key), str(lost))
            self.cache[key] = CachedPoint.of(point)
            bar.simulated(point.wall_time)

    def _tell(self, run: Run, log: results.CsvLog) -> None:
        spec, batch = run.spec, run.batch
        scores = [self.cache[point_key(x)].score(spec.weights) for x in batch]
        first_call = run.search.calls + 1
        run.search.tell(scores)
        for offset, (x, score) in enumerate(zip(batch, scores)):
            # Simulated for this call, or served from the cache? (Made canonical at the end.)
            key = point_key(x)
            cached = key not in run.submitted
            run.submitted.discard(key)
            row = self._row(spec, first_call + offset, run.batch_index, x, score, cached)
            run.rows.append(row)
            log.write(row)
        run.batch = None

    def _row(self, spec: RunSpec, call: int, batch: int, x, score: float, cached: bool) -> dict:
        point = self.cache[point_key(x)]
        return {"run_id": spec.run_id, "optimizer": spec.optimizer, "w_gf": spec.weights[0],
                "w_rc": spec.weights[1], "trial": spec.trial, "seed": spec.seed, "call": call,
                "batch": batch, **dict(zip(design.NAMES, point_key(x))),
                "ground_following": point.ground_following, "ride_comfort": point.ride_comfort,
                "penalty": point.penalty, "score": score, "failed": point.failed,
                "failed_seeds": point.failed_seeds, "reason": point.reason, "cached": cached,
                "wall_time": 0.0 if cached else point.wall_time}

    # ---- resuming ------------------------------------------------------------------------

    def _new_search(self, spec: RunSpec) -> BudgetedSearch:
        return BudgetedSearch(spec.optimizer, np.array(self.config["study"]["start"]),
                              budget=self.config["study"]["budget"], seed=spec.seed,
                              **spec.hyperparameters)

    def _restore(self) -> dict[str, Run]:
        """Fresh searches, fed the scores already saved; the cache refilled from the rows."""
        saved = results.read_rows(self.evaluations_path, results.EVALUATION_COLUMNS)
        by_run: dict[str, list[dict]] = {}
        for row in saved:
            by_run.setdefault(row["run_id"], []).append(row)
            self.cache.setdefault(tuple(row[n] for n in design.NAMES), CachedPoint(
                row["ground_following"], row["ride_comfort"], row["penalty"], row["failed"],
                row["failed_seeds"], row["reason"], row["wall_time"]))
        unknown = set(by_run) - {s.run_id for s in self.specs}
        if unknown:
            raise ValueError(f"{self.evaluations_path} has rows of run {sorted(unknown)[0]}, "
                             f"which the study's config.toml does not define")
        runs = {}
        for spec in self.specs:
            rows = sorted(by_run.get(spec.run_id, []), key=lambda r: r["call"])
            search = self._new_search(spec)
            points = np.array([[r[n] for n in design.NAMES] for r in rows]).reshape(-1, design.DIMENSION)
            used = search.replay([r["score"] for r in rows], points)
            kept = rows[:used]                  # a batch cut short by the kill is asked again
            runs[spec.run_id] = Run(spec, search, kept, batch_index=kept[-1]["batch"] if kept else 0)
        self._rewrite(runs)
        return runs

    # ---- finishing -----------------------------------------------------------------------

    def _rewrite(self, runs: dict[str, Run]) -> None:
        rows = [row for run in runs.values() for row in run.rows]
        ordered = results.canonical_evaluations(rows, [s.run_id for s in self.specs])
        results.write_rows(self.evaluations_path, results.EVALUATION_COLUMNS, ordered)

    def _finish(self, runs: dict[str, Run], executor: Executor) -> list[dict]:
        self._rewrite(runs)
        summary = [self._run_row(run) for run in runs.values()]
        results.write_rows(self.directory / "runs.csv", results.RUN_COLUMNS, summary)
        self._trace_best(summary, executor)
        return summary

    def _run_row(self, run: Run) -> dict:
        spec, rows = run.spec, run.rows
        scores = np.array([r["score"] for r in rows])
        best = int(np.argmin(scores)) if rows else 0
        best_row = rows[best] if rows else None
        return {"run_id": spec.run_id, "optimizer": spec.optimizer, "w_gf": spec.weights[0],
                "w_rc": spec.weights[1], "trial": spec.trial, "seed": spec.seed,
                "best_score": float(scores[best]) if rows else math.inf,
                "best_call": best_row["call"] if rows else 0,
                **{n: (best_row[n] if rows else math.nan) for n in design.NAMES},
                "best_ground_following": best_row["ground_following"] if rows else math.inf,
                "best_ride_comfort": best_row["ride_comfort"] if rows else math.inf,
                "calls": len(rows), "distinct_points": run.search.n_distinct,
                "simulated_points": sum(1 for r in rows if not r["cached"] and not r["reason"].startswith("unphysical")),
                "failed_calls": sum(1 for r in rows if r["failed"]),
                "wall_time": sum(r["wall_time"] for r in rows)}

    def _trace_best(self, summary: list[dict], executor: Executor) -> None:
        """Record the trace of the best design of each weighting, for the report's figures."""
        seed = self.config["study"]["trace_seed"]
        for w_gf, w_rc in self.config["study"]["weightings"]:
            candidates = [r for r in summary if (r["w_gf"], r["w_rc"]) == (w_gf, w_rc)
                          and math.isfinite(r["best_score"])]
            if not candidates:
                continue
            best = min(candidates, key=lambda r: r["best_score"])
            x = np.array([best[n] for n in design.NAMES])
            trace = executor.submit(evaluation.trace_in_worker, x, seed, TRACE_INTERVAL).result()
            (self.directory / "traces").mkdir(exist_ok=True)
            trace.to_csv(self.directory / "traces" / f"best_w{w_gf:g}-{w_rc:g}_seed{seed}.csv", index=False)
