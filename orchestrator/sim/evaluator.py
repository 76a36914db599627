"""Scoring a design point (design brief section 3, items 3-5).

A point is ridden on every terrain seed with common random numbers (the same seeds for
every point), so its score is deterministic:

    score = w_gf * mean(GF) + w_rc * mean(RC) + penalty

(problem.weighted_score; written per objective so that one evaluation serves every
weighting). Every seed is ridden in every ride condition of the settings (the terrain at
each of `speeds`, or each terrain of a mix): with speeds the means are over all those rides,
in a mix they are the weighted means of each terrain's means. A point that violates a sign
constraint is not simulated; a point whose ride fails on any seed scores +inf, with the
reason recorded.
"""
from __future__ import annotations

import dataclasses
import itertools
import time
from dataclasses import asdict
from pathlib import Path

from .. import design, limits, terrain
from ..problem import START_MODES, EvaluationSettings, RideCondition, ride_name
from .fmu import FmuInstance, QuarterBikeFmu
from .outcomes import PointResult, RideOutcome, failed_point, mean_objectives, unphysical_point


TableKey = tuple[int, terrain.TerrainSpec]     # a terrain seed, and the terrain (at its speed)


def ensure_tables(settings: EvaluationSettings, directory: str | Path, on_table=None) -> dict[TableKey, Path]:
    """The table of every seed in every condition the settings score, written once under
    directory; on_table(1), if given, follows each table written (a caller's progress)."""
    tables = {}
    for condition in settings.conditions:
        for seed in settings.seeds:
            written = on_table is not None and not terrain.table_path(seed, condition.terrain, directory).is_file()
            [path] = terrain.ensure_tables([seed], condition.terrain, directory).values()
            tables[seed, condition.terrain] = path
            if written:
                on_table(1)
    return tables


def missing_tables(settings: EvaluationSettings, directory: str | Path) -> int:
    """How many of the settings' tables ensure_tables would write."""
    return sum(not terrain.table_path(seed, c.terrain, directory).is_file()
               for c in settings.conditions for seed in settings.seeds)


def solver_version_parameter(fmu: QuarterBikeFmu, version: int) -> dict[str, int]:
    """The FMU parameter that selects the solver version. An FMU built before versions existed
    has none and rides version 1."""
    if "solver_version" in fmu.variables:
        return {"solver_version": version}
    if version == 1:
        return {}
    raise RuntimeError(f"the FMU {fmu.path} has no solver_version parameter: it predates solver version 2; "
                       f"rebuild it with `python build_fmu.py`, or ride version 1 with [evaluation] solver = 1")


class Evaluator:
    """Scores design points with one long-lived FMU instance per terrain table (seed, terrain)."""

    def __init__(self, settings: EvaluationSettings, terrain_dir: str | Path, fmu_path=None):
        self.settings = settings
        self.terrain_dir = Path(terrain_dir)
        self.tables = ensure_tables(settings, self.terrain_dir)
        self.fmu = QuarterBikeFmu(fmu_path)
        self._instances: dict[TableKey, FmuInstance] = {}
        s = settings
        self._constants = {**asdict(s.model), "abs_tol": s.solver.abs_tol}
        self._integers = {"start_mode": START_MODES[s.start_mode], "max_steps": s.solver.max_steps,
                          **solver_version_parameter(self.fmu, s.solver.version)}
        self._check_tables()

    def _check_tables(self) -> None:
        """Start every table's instance once, so a table the FMU cannot read stops the
        evaluator here, with the FMU's message, instead of failing every point."""
        for condition in self.settings.conditions:
            for seed in self.settings.seeds:
                try:
                    self.static_outputs(design.DEFAULT, seed, condition.terrain)
                except RuntimeError as error:
                    raise RuntimeError(f"the FMU cannot start on terrain {ride_name(seed, condition)}: "
                                       f"{error}") from None

    def instance(self, seed: int, spec: terrain.TerrainSpec) -> FmuInstance:
        """The instance of one table: the FMU parses a table again whenever it is given
        another, so each table keeps its own instance."""
        if (seed, spec) not in self._instances:
            self._instances[seed, spec] = self.fmu.instance(f"seed{seed}_{spec.source}_{spec.speed:g}mps")
        return self._instances[seed, spec]

    def table(self, seed: int, spec: terrain.TerrainSpec) -> str:
        """The table file of seed on a terrain, written on first use (also outside the settings)."""
        if (seed, spec) not in self.tables:
            [path] = terrain.ensure_tables([seed], spec, self.terrain_dir).values()
            self.tables[seed, spec] = path
        return str(self.tables[seed, spec])

    def _reals(self, x) -> dict[str, float]:
        return {**self._constants, **design.to_fmu_parameters(x)}

    def ride(self, x, seed: int, trace_interval: float | None = None, reals=None,
             condition: RideCondition | None = None) -> RideOutcome:
        """One ride of design x on the terrain of seed in condition (default: the settings'
        terrain at its own speed, where every trace rides)."""
        condition = condition or RideCondition("", self.settings.terrain)
        s, spec = self.settings, condition.terrain
        outcome = self.instance(seed, spec).ride(reals or self._reals(x), self._integers, self.table(seed, spec),
                                                 s.duration, s.solver.rtol, trace_interval)
        return dataclasses.replace(outcome, seed=seed, speed=spec.speed, condition=condition.tag)

    def static_outputs(self, x, seed: int | None = None, spec: terrain.TerrainSpec | None = None) -> dict[str, float]:
        """The FMU's outputs at static equilibrium for design x (whatever the start mode)."""
        seed = self.settings.seeds[0] if seed is None else seed
        spec = self.settings.conditions[0].terrain if spec is None else spec
        return self.instance(seed, spec).initial_outputs(self._reals(x), {**self._integers, "start_mode": 0},
                                                         self.table(seed, spec), self.settings.solver.rtol)

    def evaluate(self, x, on_ride=None, seeds=None) -> PointResult:
        """The point's objectives over every seed in every condition; stops at the first failed
        ride. on_ride(outcome), if given, follows each ride (a caller's progress); it changes nothing.
        seeds: other terrain seeds than the settings' (a holdout), ridden the same way."""
        x = design.as_vector(x)
        seeds = self.settings.seeds if seeds is None else tuple(seeds)
        started = time.perf_counter()
        unphysical = unphysical_point(x)
        if unphysical:
            return unphysical
        static = self._static_or_none(x)
        rides, reals = [], self._reals(x)
        for condition, seed in itertools.product(self.settings.conditions, seeds):
            outcome = self.ride(x, seed, reals=reals, condition=condition)    # no trace: none was asked for
            rides.append(outcome)
            if on_ride is not None:
                on_ride(outcome)
            if outcome.failed:
                break
        wall_time = time.perf_counter() - started
        failure = next((r for r in rides if r.failed), None)
        if failure:
            where = ride_name(failure.seed, self.settings.condition(failure.condition))
            point = failed_point(x, f"{where}: {failure.reason}", wall_time)
            point.rides, point.failed_seeds = rides, (failure.seed,)
            point.facts = limits.ride_facts(static, [], self.settings.duration)
            return point
        facts = limits.ride_facts(static, rides, self.settings.duration)
        implausible = limits.violation_reasons(limits.checks(self.settings.plausibility, x, facts))
        means = {tag: mean_objectives([r for r in rides if r.condition == tag]) for tag in self.settings.condition_tags}
        overall = self.settings.mixed(means) if self.settings.terrains else mean_objectives(rides)
        return PointResult(x, *overall, self._penalty(x, facts), False, "", rides,
                           wall_time, facts, not implausible, implausible, means)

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
