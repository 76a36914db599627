"""What evaluation workers do, and how their results come back.

A worker process (of the local guarded pool, or a Dask worker) loads the FMU and one
instance per terrain table once (`start_worker`), then runs the tasks below against that
evaluator. A task whose worker crashed or hung on every attempt fails with WorkerLost:
`result_or` is the one place that becomes a result. Asked to (`note_rides`), a task notes
the rides it has done so far as it goes (workers.note), so that a caller can count them
(`submit_counting_rides`).
"""
from __future__ import annotations

import itertools
from pathlib import Path

import pandas as pd

from .. import design
from ..problem import EvaluationSettings
from .evaluator import Evaluator, ensure_tables
from .fmu import locate_fmu
from .outcomes import PointResult, failed_point
from .workers import GuardedPool, WorkerLost, note

_worker_evaluator: Evaluator | None = None


def start_worker(settings: EvaluationSettings, terrain_dir: str | Path, fmu_path=None) -> None:
    """Pool initializer: each worker process loads the FMU and its instances once."""
    global _worker_evaluator
    _worker_evaluator = Evaluator(settings, terrain_dir, fmu_path)


def worker_evaluator() -> Evaluator:
    """This worker process's evaluator (made by start_worker)."""
    if _worker_evaluator is None:
        raise RuntimeError("this process is not an evaluation worker: start_worker was not run")
    return _worker_evaluator


def stop_worker() -> None:
    global _worker_evaluator
    if _worker_evaluator is not None:
        _worker_evaluator.close()
        _worker_evaluator = None


# ---- Tasks ----------------------------------------------------------------------------------

def ride_notes():
    """A callback for after each ride of a task: notes the rides done so far."""
    done = itertools.count(1)
    return lambda *_: note(next(done))


def evaluate_in_worker(x, note_rides: bool = False, seeds=None) -> PointResult:
    """Design x scored over every ride of the worker's settings (on other terrain seeds if given)."""
    return worker_evaluator().evaluate(x, on_ride=ride_notes() if note_rides else None, seeds=seeds)


def static_in_worker(x) -> dict[str, float] | None:
    """The FMU's outputs at the static equilibrium of design x (the FMU is only initialized,
    nothing is simulated); None if x is unphysical or has no static equilibrium."""
    if design.unphysical_reason(x):
        return None
    try:
        return worker_evaluator().static_outputs(x)
    except RuntimeError:
        return None


def trace_in_worker(x, seed: int, interval: float) -> pd.DataFrame:
    """The trace of x on one terrain seed (at the terrain's speed) sampled every interval; a
    failed ride's trace stops where it failed."""
    return worker_evaluator().ride(x, seed, interval).trace


def traces_in_worker(x, seeds, interval: float) -> list[pd.DataFrame]:
    """The traces of x on terrain seeds, the failed rides left out; [] if x is unphysical."""
    if design.unphysical_reason(x):
        return []
    rides = [worker_evaluator().ride(x, seed, interval) for seed in seeds]
    return [ride.trace for ride in rides if not ride.failed]


def inspect_in_worker(x, trace_seeds, interval: float, note_rides: bool = False):
    """A design looked at whole: its score, static equilibrium and traced rides on trace_seeds
    (seed -> RideOutcome with its trace; a failed ride's trace stops where it failed, and the
    outcome says when and why)."""
    evaluator = worker_evaluator()
    ride_done = ride_notes() if note_rides else None
    point = evaluator.evaluate(x, on_ride=ride_done)
    static = evaluator.static_outputs(x)
    traced = {}
    for seed in trace_seeds:
        traced[seed] = evaluator.ride(x, seed, interval)
        if ride_done:
            ride_done()
    return point, static, traced


# ---- The pool and its results ---------------------------------------------------------------

def result_or(future, on_lost):
    """The task's result, or on_lost(error) when its worker was lost on every attempt."""
    try:
        return future.result()
    except WorkerLost as lost:
        return on_lost(lost)


def make_pool(settings: EvaluationSettings, terrain_dir: str | Path, fmu_path=None, workers=None) -> GuardedPool:
    """A guarded pool of evaluators; a point may take run_time_limit per ride."""
    fmu_path = str(locate_fmu(fmu_path))        # built here if missing, once, not by every worker
    ensure_tables(settings, terrain_dir)        # once, before the workers
    return GuardedPool(workers, start_worker, (settings, str(terrain_dir), fmu_path),
                       task_timeout=settings.solver.run_time_limit * settings.rides_per_point)


def submit_counting_rides(pool: GuardedPool, on_rides, rides: int, fn, /, *args, **kwargs):
    """pool.submit(fn, *args, note_rides=True), on_rides(n) called (in the pool's dispatcher
    thread) whenever n more of the task's rides are done, and for the rest of its rides when
    it ends (a failed ride ends a point early). A task run again after a lost worker counts
    only the rides past those its first attempt did, so the count never goes back."""
    counted = 0

    def count_up_to(done: int) -> None:
        nonlocal counted
        if done > counted:
            on_rides(done - counted)
            counted = done

    future = pool.submit_noted(count_up_to, fn, *args, note_rides=True, **kwargs)
    future.add_done_callback(lambda _: count_up_to(rides))
    return future


def evaluate_points(pool, points, on_rides=None, rides_per_point: int = 0, seeds=None,
                    on_point=None) -> list[PointResult]:
    """Score points on the pool (on other terrain seeds than the pool's settings if given); a
    point that hung, or killed its worker on every attempt, becomes a recorded failure.
    on_rides: counts their rides_per_point rides each as they finish (submit_counting_rides);
    on_point(1) follows each point as it comes back (any executor's futures can say so)."""
    other_seeds = {} if seeds is None else {"seeds": tuple(seeds)}    # the pool's own seeds need no argument
    if on_rides is None:
        futures = [pool.submit(evaluate_in_worker, design.as_vector(x), **other_seeds) for x in points]
    else:
        futures = [submit_counting_rides(pool, on_rides, rides_per_point, evaluate_in_worker, design.as_vector(x),
                                         **other_seeds)
                   for x in points]
    if on_point is not None:
        for future in futures:
            future.add_done_callback(lambda _: on_point(1))
    return [result_or(future, lambda lost, x=x: failed_point(x, str(lost))) for x, future in zip(points, futures)]
