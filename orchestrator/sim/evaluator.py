"""Scoring a design point (design brief section 3, items 3-5).

A point is ridden on every terrain seed with common random numbers (the same seeds for
every point), so its score is deterministic:

    score = w_gf * mean(GF) + w_rc * mean(RC) + penalty

(problem.weighted_score; written per objective so that one evaluation serves every
weighting). With several riding speeds (`speeds`) every seed is ridden at every speed and
the means are over all those rides. A point that violates a sign constraint is not
simulated; a point whose ride fails on any seed scores +inf, with the reason recorded.
"""
from __future__ import annotations

import dataclasses
import itertools
import time
from dataclasses import asdict
from pathlib import Path

from .. import design, limits, terrain
from ..problem import START_MODES, EvaluationSettings, ride_name
from .fmu import FmuInstance, QuarterBikeFmu
from .outcomes import PointResult, RideOutcome, failed_point, mean_objectives, unphysical_point


def ensure_tables(settings: EvaluationSettings, directory: str | Path) -> dict[tuple[int, float], Path]:
    """The table of every (seed, speed) the settings score, written once under directory."""
    tables = {}
    for speed in settings.ridden_speeds:
        paths = terrain.ensure_tables(settings.seeds, settings.terrain_at(speed), directory)
        tables.update({(seed, speed): path for seed, path in paths.items()})
    return tables


class Evaluator:
    """Scores design points with one long-lived FMU instance per terrain table (seed, speed)."""

    def __init__(self, settings: EvaluationSettings, terrain_dir: str | Path, fmu_path=None):
        self.settings = settings
        self.terrain_dir = Path(terrain_dir)
        self.tables = ensure_tables(settings, self.terrain_dir)
        self.fmu = QuarterBikeFmu(fmu_path)
        self._instances: dict[tuple[int, float], FmuInstance] = {}
        s = settings
        self._constants = {**asdict(s.model), "abs_tol": s.solver.abs_tol}
        self._integers = {"start_mode": START_MODES[s.start_mode], "max_steps": s.solver.max_steps}
        self._check_tables()

    def _check_tables(self) -> None:
        """Start every table's instance once, so a table the FMU cannot read stops the
        evaluator here, with the FMU's message, instead of failing every point."""
        for seed, speed in self.tables:
            try:
                self.static_outputs(design.DEFAULT, seed, speed)
            except RuntimeError as error:
                where = ride_name(seed, speed, self.settings.speeds)
                raise RuntimeError(f"the FMU cannot start on terrain {where}: {error}") from None

    def instance(self, seed: int, speed: float) -> FmuInstance:
        """The instance of one table: the FMU parses a table again whenever it is given
        another, so each table keeps its own instance."""
        if (seed, speed) not in self._instances:
            self._instances[seed, speed] = self.fmu.instance(f"seed{seed}_{speed:g}mps")
        return self._instances[seed, speed]

    def table(self, seed: int, speed: float) -> str:
        """The table file of seed at speed, written on first use (also outside the settings)."""
        if (seed, speed) not in self.tables:
            [path] = terrain.ensure_tables([seed], self.settings.terrain_at(speed), self.terrain_dir).values()
            self.tables[seed, speed] = path
        return str(self.tables[seed, speed])

    def _reals(self, x) -> dict[str, float]:
        return {**self._constants, **design.to_fmu_parameters(x)}

    def ride(self, x, seed: int, trace_interval: float | None = None, reals=None,
             speed: float | None = None) -> RideOutcome:
        """One ride of design x on the terrain of seed at speed (default: the terrain's own,
        the speed of every trace)."""
        speed = self.settings.terrain.speed if speed is None else speed
        s = self.settings
        outcome = self.instance(seed, speed).ride(reals or self._reals(x), self._integers, self.table(seed, speed),
                                                  s.duration, s.solver.rtol, trace_interval)
        return dataclasses.replace(outcome, seed=seed, speed=speed)

    def static_outputs(self, x, seed: int | None = None, speed: float | None = None) -> dict[str, float]:
        """The FMU's outputs at static equilibrium for design x (whatever the start mode)."""
        seed = self.settings.seeds[0] if seed is None else seed
        speed = self.settings.ridden_speeds[0] if speed is None else speed
        return self.instance(seed, speed).initial_outputs(self._reals(x), {**self._integers, "start_mode": 0},
                                                          self.table(seed, speed), self.settings.solver.rtol)

    def evaluate(self, x, on_ride=None) -> PointResult:
        """The point's objectives over every seed at every speed; stops at the first failed ride.
        on_ride(outcome), if given, follows each ride (a caller's progress); it changes nothing."""
        x = design.as_vector(x)
        started = time.perf_counter()
        unphysical = unphysical_point(x)
        if unphysical:
            return unphysical
        static = self._static_or_none(x)
        rides, reals = [], self._reals(x)
        for speed, seed in itertools.product(self.settings.ridden_speeds, self.settings.seeds):
            outcome = self.ride(x, seed, reals=reals, speed=speed)       # no trace: none was asked for
            rides.append(outcome)
            if on_ride is not None:
                on_ride(outcome)
            if outcome.failed:
                break
        wall_time = time.perf_counter() - started
        failure = next((r for r in rides if r.failed), None)
        if failure:
            where = ride_name(failure.seed, failure.speed, self.settings.speeds)
            point = failed_point(x, f"{where}: {failure.reason}", wall_time)
            point.rides, point.failed_seeds = rides, (failure.seed,)
            point.facts = limits.ride_facts(static, [], self.settings.duration)
            return point
        facts = limits.ride_facts(static, rides, self.settings.duration)
        implausible = limits.violation_reasons(limits.checks(self.settings.plausibility, x, facts))
        by_speed = {v: mean_objectives([r for r in rides if r.speed == v]) for v in self.settings.ridden_speeds}
        return PointResult(x, *mean_objectives(rides), self._penalty(x, facts), False, "", rides,
                           wall_time, facts, not implausible, implausible, by_speed)

    def _penalty(self, x, facts: limits.RideFacts) -> float:
        """The damping-ratio penalty, plus that of the [constraints] limits when any is violated
        (added only then, so that a study without limits scores exactly as the paper's)."""
        s = self.settings
        penalty = design.penalty(x, s.model.m1, s.constraints)
        extra = limits.penalty(limits.checks(s.constraint_limits, x, facts), s.constraints.penalty_weight)
        return penalty + extra if extra else penalty

    def _static_or_none(self, x) -> dict[str, float] | None:
        try:
            return self.static_outputs(x)
        except RuntimeError:        # no static equilibrium: the rides fail and say why
            return None

    def close(self):
        for inst in self._instances.values():
            inst.free()
        self._instances.clear()
