"""`simulate`: one design looked at whole, on its problem's terrain seeds (in each of its
ride conditions: its speeds, or the terrains of its mix): its score under each weighting, its
plausibility verdict and the limits it sits on, its traces on chosen seeds, the rider's
summary (its ride events over every scored ride) and the telemetry over the traced seeds
(optionally against a measured record).
Traces ride the problem's terrain at its own speed (a mix's first terrain). The point is
scored in a guarded worker process, like a study's, so it scores exactly as the study that
posed the problem did; its rides are counted as they finish, for the progress
(study/progress.py).

reports/simulation.py writes what this computes.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from .. import design, limits
from ..problem import TuningProblem, format_seed_list
from ..sim.outcomes import PointResult, failed_point
from ..study.progress import Progress
from . import failed_ride, rider, telemetry
from .failed_ride import RideFailure
from .telemetry import Telemetry


@dataclass
class SimulationReport:
    point: PointResult
    problem: TuningProblem               # what the point was scored on and judged by
    static: dict[str, float]             # outputs at static equilibrium
    traces: dict[int, pd.DataFrame]      # terrain seed -> trace
    summary: dict[str, float]            # the rider's numbers
    active_limits: str = ""              # the [constraints] limits the design sits on or beyond
    telemetry: Telemetry | None = None   # over the traced seeds; None without traces
    measured: Telemetry | None = None    # the user's measured record, if given
    trace_failures: dict[int, RideFailure] = field(default_factory=dict)   # traced rides that failed

    @property
    def trace_failure(self) -> RideFailure | None:
        """The first traced ride that failed: its figures, the telemetry over the traces and
        the printed traced numbers say so instead of showing statistics of it."""
        return next(iter(self.trace_failures.values()), None)

    @property
    def tags(self) -> tuple[str, ...]:
        """The problem's ride conditions with columns of their own (speeds, or a mix's terrains):
        then each ride's condition is shown."""
        return self.problem.settings.condition_tags


def _write_tables(problem: TuningProblem, terrain_dir, progress: bool | None) -> None:
    """The terrain tables the rides need that are not written yet, counted as they are (with
    many seeds, most of simulate's start-up)."""
    from ..sim.evaluator import ensure_tables, missing_tables
    with Progress(missing_tables(problem.settings, terrain_dir), "table", "terrain", enabled=progress,
                  phase=True) as written:
        ensure_tables(problem.settings, terrain_dir, on_table=written.count)


def simulate_design(x, problem: TuningProblem, terrain_dir: str | Path, trace_seeds, trace_interval: float,
                    fmu_path=None, measured: Telemetry | None = None, progress: bool | None = None
                    ) -> SimulationReport:
    """Score x on the problem's rides and trace trace_seeds; a design violating a sign
    constraint is a ValueError: there is nothing to simulate. progress: None to show the
    rides done as fits the terminal, False for none."""
    from ..sim import tasks     # here, not above: the reports import this module without fmpy
    unphysical = design.unphysical_reason(x)
    if unphysical:
        raise ValueError(f"unphysical design, not simulated: {unphysical}")
    trace_seeds = list(trace_seeds)
    rides = problem.settings.rides_per_point + len(trace_seeds)      # scored, then traced
    _write_tables(problem, terrain_dir, progress)
    # The rides' progress starts once the worker is ready, so that the time left is the rides'.
    with tasks.make_pool(problem.settings, terrain_dir, fmu_path, workers=1) as pool, \
            Progress(rides, "ride", "simulate", enabled=progress) as rides_done:
        future = tasks.submit_counting_rides(pool, rides_done.count, rides, tasks.inspect_in_worker, x,
                                             trace_seeds, trace_interval)
        point, static, traced = tasks.result_or(future, lambda lost: (failed_point(x, str(lost)), {}, {}))
    traces = {seed: ride.trace for seed, ride in traced.items()}
    failures = {seed: failed_ride.of_outcome(ride, seed) for seed, ride in traced.items() if ride.failed}
    summary = {}
    if static:
        summary = {**rider.static_summary(x, static, problem.settings.model.m1),
                   **rider.event_summary(point.rides), **rider.traced_summary(list(traces.values()))}
    active = "" if point.failed else problem.active_limits(x, point.facts)
    report = SimulationReport(point, problem, static, traces, summary, active, measured=measured,
                              trace_failures=failures)
    report.telemetry = design_telemetry(report)
    return report


def design_telemetry(report: SimulationReport) -> Telemetry | None:
    """The telemetry of the traced seeds, with the sag of the static equilibrium."""
    if not report.traces:
        return None
    seeds = format_seed_list(report.traces)
    return telemetry.analyse(list(report.traces.values()), report.point.x, report.problem.settings.model,
                             f"simulated, seed{'s' if len(report.traces) > 1 else ''} {seeds}",
                             sag_percent=limits.sag_percent(report.static), failure=report.trace_failure)
