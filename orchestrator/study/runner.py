"""The study: every (optimizer, weighting, trial) run at once, their points scored by a
pool of workers, results written as they happen.

The optimizers are ask/tell searches that know nothing of this. The study asks every
run for its next batch, serves points it has already scored from a cache (a point's
GF, RC and penalty do not depend on the weighting, so runs share it), sends the rest to
an Executor, and tells a run its scores once its whole batch is back. Points that
several runs ask for at once are simulated once.

A killed study resumes from its folder: the saved scores are replayed into fresh
searches (they are deterministic given their seed), which then carry on. Resuming first
checks that the folder's config.toml is still the one the rows were made with (its
fingerprint, recorded at creation) and that the rows fit it, so results are never mixed.
One process at a time runs a study: it holds DIR/.lock (flock) while it runs.

When the runs are done the study traces each weighting's best, scores it on holdout seeds
(study/holdout.py, holdout.csv) and sweeps each parameter around it (study/sensitivity.py,
reports/sensitivity_<weighting>.csv): those points are scored on the same pool but are no
objective calls, and never rows of the CSVs above.
"""
from __future__ import annotations

import fcntl
import json
import math
import os
from concurrent.futures import FIRST_COMPLETED, Executor, Future, wait
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import design
from ..optimizers import BudgetedSearch
from ..sim import tasks
from ..sim.outcomes import PointResult, failed_point, unphysical_point
from . import config as study_config
from . import holdout, results, sensitivity
from .folder import StudyFolder
from .planning import RunSpec, runs_of, search_of
from .progress import Progress, StudyProgress

TRACE_INTERVAL = 1e-3     # s: the bests' traces, which the reports draw


FINGERPRINT_FILE = "fingerprint.json"
LOCK_FILE = ".lock"


class StudyExists(RuntimeError):
    pass


class StudyBusy(RuntimeError):
    """Another process holds the study's lock."""


class StudyLock:
    """DIR/.lock held with flock: the OS releases it when the process ends, however it
    ends, so a killed study never leaves a stale lock. The file holds the holder's pid."""

    def __init__(self, directory: Path):
        self._file = open(directory / LOCK_FILE, "a+")
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._file.seek(0)
            holder = self._file.read().strip() or "unknown"
            self._file.close()
            raise StudyBusy(f"study {directory} is being run by another process (pid {holder}); "
                            f"wait for it to finish") from None
        self._file.truncate(0)
        self._file.write(f"{os.getpid()}\n")
        self._file.flush()

    def release(self) -> None:
        self._file.close()


def point_key(x) -> tuple[float, ...]:
    """Cache key: the exact design vector (the study's settings are fixed)."""
    return tuple(float(v) for v in x)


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
        self.folder = StudyFolder(directory)
        self.directory = self.folder.directory
        self.problem = study_config.problem_of(resolved_config)
        self.settings = self.problem.settings
        self.budget = resolved_config["study"]["budget"]
        self.specs = runs_of(resolved_config)
        self.columns = results.evaluation_columns(self.settings.condition_tags)     # of evaluations.csv
        self.cache: dict[tuple, PointResult] = {}      # every point scored, by its exact design
        self._lock: StudyLock | None = None
        self._restored: dict[str, Run] | None = None     # the resumed runs, checked by open()

    def close(self) -> None:
        """Let another process run the study."""
        if self._lock is not None:
            self._lock.release()
            self._lock = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    # ---- files ---------------------------------------------------------------------------

    @property
    def evaluations_path(self) -> Path:
        return self.folder.evaluations_path

    @property
    def terrain_dir(self) -> Path:
        return self.folder.terrain_dir

    @property
    def fingerprint_path(self) -> Path:
        return self.directory / FINGERPRINT_FILE

    @classmethod
    def create(cls, resolved_config: dict, directory: str | Path) -> "Study":
        """A new study in directory, locked by this process until close()."""
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        lock = StudyLock(directory)
        if (directory / "evaluations.csv").exists():
            lock.release()
            raise StudyExists(f"{directory} already holds a study: continue that one with "
                              f"`run --resume {directory}`, or give this one another folder with "
                              f"`--name NEW` (results go to {directory.parent}/NEW)")
        saved = study_config.load_saved(study_config.save(resolved_config, directory / "config.toml"))
        study = cls(resolved_config, directory)
        study._record_fingerprint(saved)        # as a resume will read it back
        study._lock = lock
        return study

    @classmethod
    def open(cls, directory: str | Path) -> "Study":
        """The study in directory, checked for resuming and locked by this process until close()."""
        folder = StudyFolder(directory).require()
        lock = StudyLock(folder.directory)
        try:
            study = cls(folder.config, folder.directory)
            recorded = study._check_fingerprint()
            study._restored = study._restore()
            if not recorded:
                study._record_fingerprint(study.config)
        except BaseException:
            lock.release()
            raise
        study._lock = lock
        return study

    # ---- running -------------------------------------------------------------------------

    def execute(self, executor: Executor, progress: bool | None = None, run_bars: bool = False) -> list[dict]:
        """Carry out (or finish) every run; returns the runs.csv rows. progress: None to show it
        as fits the terminal, False for none (study/progress.py); run_bars adds one bar per run."""
        runs = self._restored if self._restored is not None else self._restore()
        self._restored = None
        self._rewrite(runs)
        bar = StudyProgress(runs, self.budget, enabled=progress, run_bars=run_bars)
        in_flight: dict[tuple, Future] = {}
        try:
            with results.CsvLog(self.evaluations_path, self.columns) as log:
                waiting = [r for r in runs.values() if not r.search.done]
                while waiting or in_flight:
                    for run in waiting:
                        if run.batch is None:
                            self._ask(run, executor, in_flight)
                    for run in [r for r in waiting if r.batch is not None and self._answered(r)]:
                        told = len(run.batch)
                        self._tell(run, log)
                        bar.update(run)
                        bar.count(told)
                    waiting = [r for r in waiting if not r.search.done]
                    if in_flight and not any(r.batch is not None and self._answered(r) for r in waiting):
                        self._collect(in_flight, bar)
        finally:
            bar.close()
        return self._finish(runs, executor, progress)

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
            unphysical = unphysical_point(x)
            if unphysical:                                     # no simulation needed
                self.cache[key] = unphysical
            else:
                in_flight[key] = executor.submit(tasks.evaluate_in_worker, np.array(key))
                run.submitted.add(key)

    def _answered(self, run: Run) -> bool:
        return all(point_key(x) in self.cache for x in run.batch)

    def _collect(self, in_flight: dict, bar: StudyProgress) -> None:
        """Wait for at least one point and cache every finished one."""
        done, _ = wait(list(in_flight.values()), return_when=FIRST_COMPLETED)
        for key in [k for k, f in in_flight.items() if f in done]:
            point = tasks.result_or(in_flight.pop(key), lambda lost, key=key: failed_point(np.array(key), str(lost)))
            point.rides = []           # the cache keeps what the CSV keeps
            self.cache[key] = point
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
                "w_rc": spec.weights[1], "trial": spec.trial, "seed": spec.random_seed, "call": call,
                "batch": batch, **dict(zip(design.NAMES, point_key(x))), "score": score,
                **results.point_columns(point, self.settings.condition_tags), "cached": cached,
                "wall_time": 0.0 if cached else point.wall_time}

    # ---- resuming ------------------------------------------------------------------------

    def _new_search(self, spec: RunSpec) -> BudgetedSearch:
        return search_of(self.config, spec)

    def _restore(self) -> dict[str, Run]:
        """Fresh searches, fed the scores already saved; the cache refilled from the rows.
        Rows that do not fit the config are an error: nothing is dropped but a cut batch."""
        saved = results.read_rows(self.evaluations_path, self.columns)
        by_run: dict[str, list[dict]] = {}
        for row in saved:
            by_run.setdefault(row["run_id"], []).append(row)
            key = tuple(row[n] for n in design.NAMES)
            if key not in self.cache:
                self.cache[key] = results.point_of_row(row, self.settings.condition_tags, self.settings.duration)
        unknown = set(by_run) - {s.run_id for s in self.specs}
        if unknown:
            self._refuse_rows(f"there are rows of run {sorted(unknown)[0]}, which config.toml does not define")
        runs = {}
        for spec in self.specs:
            rows = sorted(by_run.get(spec.run_id, []), key=lambda r: r["call"])
            self._check_rows(spec, rows)
            search = self._new_search(spec)
            points = np.array([[r[n] for n in design.NAMES] for r in rows]).reshape(-1, design.DIMENSION)
            try:
                used = search.replay([r["score"] for r in rows], points)
            except ValueError as error:
                self._refuse_rows(f"run {spec.run_id} does not replay under config.toml ({error})")
            kept = rows[:used]                  # a batch cut short by the kill is asked again
            cut = rows[used:]
            if cut and (search.done or any(r["batch"] != cut[0]["batch"] for r in cut)
                        or (kept and kept[-1]["batch"] == cut[0]["batch"])):
                self._refuse_rows(f"run {spec.run_id} has {len(cut)} saved calls that its optimizer "
                                  f"does not ask under config.toml")
            runs[spec.run_id] = Run(spec, search, kept, batch_index=kept[-1]["batch"] if kept else 0)
        return runs

    def _check_rows(self, spec: RunSpec, rows: list[dict]) -> None:
        """The saved calls of a run fit its spec and the budget, numbered 1, 2, ... once each."""
        budget = self.budget
        calls = [r["call"] for r in rows]
        misplaced = next((i for i, call in enumerate(calls, 1) if call != i), None)
        if misplaced is not None:
            self._refuse_rows(f"run {spec.run_id} has call {calls[misplaced - 1]} where call {misplaced} "
                              f"belongs (two processes wrote the file, or it was edited)")
        if len(rows) > budget:
            self._refuse_rows(f"run {spec.run_id} has {len(rows)} calls, more than study.budget = "
                              f"{budget} of config.toml")
        expected = {"optimizer": spec.optimizer, "w_gf": spec.weights[0], "w_rc": spec.weights[1],
                    "trial": spec.trial, "seed": spec.random_seed}
        for column, value in expected.items():
            wrong = next((r[column] for r in rows if r[column] != value), None)
            if wrong is not None:
                self._refuse_rows(f"run {spec.run_id} has rows with {column} = {wrong}, but "
                                  f"config.toml gives {value}")

    def _refuse_rows(self, problem: str) -> None:
        raise ValueError(f"cannot resume: in {self.evaluations_path}, {problem}; restore the config.toml "
                         f"the rows were made with, or start a new study with "
                         f"`run --config {self.directory / 'config.toml'} --name NEW`")

    def _record_fingerprint(self, saved_config: dict) -> None:
        record = {"fingerprint": study_config.fingerprint(saved_config), "config": saved_config}
        self.fingerprint_path.write_text(json.dumps(record, indent=1) + "\n")

    def _check_fingerprint(self) -> bool:
        """Refuse a config.toml changed since the study began; False if none was recorded
        (a study made before fingerprints: its rows are then the only reference)."""
        if not self.fingerprint_path.exists():
            return False
        try:
            recorded = json.loads(self.fingerprint_path.read_text())
            original, fingerprint = recorded["config"], recorded["fingerprint"]
        except (ValueError, KeyError, TypeError) as error:
            raise ValueError(f"{self.fingerprint_path} is damaged ({error}); delete it to check the "
                             f"study against its rows only") from None
        if fingerprint != study_config.fingerprint(self.config) and not self._same_with_new_defaults(original):
            changes = study_config.differences(original, self.config) or ["the fingerprint"]
            raise ValueError(f"cannot resume: {self.directory / 'config.toml'} was changed since the study "
                             f"began ({', '.join(changes)}); put the old values back to resume, or start "
                             f"a new study with `run --config {self.directory / 'config.toml'} --name NEW`")
        return True

    def _same_with_new_defaults(self, original: dict) -> bool:
        """Whether the recorded config is this one once the keys added to the program since the
        study began take their defaults (which keep every earlier result as it was)."""
        try:
            refilled = study_config.resolve_saved(original)
        except (study_config.ConfigError, TypeError, AttributeError):
            return False
        return study_config.fingerprint(refilled) == study_config.fingerprint(self.config)

    # ---- finishing -----------------------------------------------------------------------

    def _rewrite(self, runs: dict[str, Run]) -> None:
        rows = [row for run in runs.values() for row in run.rows]
        ordered = results.canonical_evaluations(rows, [s.run_id for s in self.specs])
        results.write_rows(self.evaluations_path, self.columns, ordered)

    def _finish(self, runs: dict[str, Run], executor: Executor, progress: bool | None = None) -> list[dict]:
        """runs.csv, then the study's end, counted as a phase of its own: each weighting's best
        traced, scored on the holdout seeds, and swept."""
        self._rewrite(runs)
        summary = [self._run_row(run) for run in runs.values()]
        results.write_rows(self.directory / "runs.csv", results.RUN_COLUMNS, summary)
        bests = self._weighting_bests(summary)
        lacking = self._lacking_sweeps(bests)
        total = len(bests) * (1 + bool(self.problem.holdout_seeds)) + \
            sensitivity.points_to_score(lacking, self.problem, self.cache)
        with Progress(total, "point", "finishing", enabled=progress, phase=True) as finishing:
            self._trace_best(bests, executor, finishing)
            self._score_holdout(bests, executor, finishing)
            self._sweep_bests(lacking, executor, finishing)
            finishing.complete()
        return summary

    def _run_row(self, run: Run) -> dict:
        spec, rows = run.spec, run.rows
        scores = np.array([r["score"] for r in rows])
        best = int(np.argmin(scores)) if rows else 0
        best_row = rows[best] if rows else None
        return {"run_id": spec.run_id, "optimizer": spec.optimizer, "w_gf": spec.weights[0],
                "w_rc": spec.weights[1], "trial": spec.trial, "seed": spec.random_seed,
                "best_score": float(scores[best]) if rows else math.inf,
                "best_call": best_row["call"] if rows else 0,
                **{n: (best_row[n] if rows else math.nan) for n in design.NAMES},
                "best_ground_following": best_row["ground_following"] if rows else math.inf,
                "best_ride_comfort": best_row["ride_comfort"] if rows else math.inf,
                "calls": len(rows), "distinct_points": run.search.n_distinct,
                "simulated_points": sum(1 for r in rows if not r["cached"] and not r["reason"].startswith("unphysical")),
                "failed_calls": sum(1 for r in rows if r["failed"]),
                "wall_time": sum(r["wall_time"] for r in rows)}

    def _weighting_bests(self, summary: list[dict]) -> dict[tuple, np.ndarray]:
        """weights -> the design of the weighting's best run (the lowest finite best score)."""
        bests = {}
        for weights in self.problem.weightings:
            candidates = [r for r in summary if (r["w_gf"], r["w_rc"]) == weights and math.isfinite(r["best_score"])]
            if candidates:
                best = min(candidates, key=lambda r: r["best_score"])
                bests[weights] = np.array([best[n] for n in design.NAMES])
        return bests

    def _trace_best(self, bests: dict, executor: Executor, progress: Progress) -> None:
        """Record the trace of each weighting's best design on the trace seed, and its static
        equilibrium, for the reports (which draw its figures and telemetry sheet from them)."""
        seed = self.problem.trace_seed
        for weights, x in bests.items():
            traced = executor.submit(tasks.trace_in_worker, x, seed, TRACE_INTERVAL)
            static = executor.submit(tasks.static_in_worker, x)
            results.write_best_trace(self.folder.traces_dir, weights, seed, traced.result(), static.result())
            progress.count(1)

    def _score_holdout(self, bests: dict, executor: Executor, progress: Progress) -> None:
        """holdout.csv: each weighting's best ridden on the holdout seeds (study/holdout.py)."""
        seeds = self.problem.holdout_seeds
        holdout.score_bests(self.directory, bests, self.problem,
                            lambda points: self._score(points, executor, progress, seeds))

    def _lacking_sweeps(self, bests: dict) -> dict:
        """The bests with no reports/sensitivity_<weighting>.csv yet (none without [study] sensitivity):
        a finished study is not swept again; its resume writes the ones it lacks."""
        if not self.config["study"].get("sensitivity", True):
            return {}
        return {w: x for w, x in bests.items() if not sensitivity.csv_path(self.folder.reports_dir, w).exists()}

    def _sweep_bests(self, lacking: dict, executor: Executor, progress: Progress) -> None:
        """reports/sensitivity_<weighting>.csv around each lacking best. The sweep points are not
        calls: they go to no optimizer and to neither evaluations.csv nor runs.csv."""
        if not lacking:
            return
        tables = sensitivity.sweep_around(lacking, self.problem, lambda points: self._score(points, executor, progress),
                                          known=self.cache)
        for weights, rows in tables.items():
            sensitivity.write_table(sensitivity.csv_path(self.folder.reports_dir, weights), rows)

    def _score(self, points: list[np.ndarray], executor: Executor, progress: Progress, seeds=None) -> list[PointResult]:
        """Points scored on the study's executor (on other seeds if given), all submitted at once,
        each counted on progress as it comes back; a lost one is a failure."""
        progress.expect(len(points))
        scored = tasks.evaluate_points(executor, points, seeds=seeds, on_point=progress.count)
        for point in scored:
            point.rides = []           # as the cache keeps them: the table needs none
        return scored
