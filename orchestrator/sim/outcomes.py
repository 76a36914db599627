"""What simulating gives: one ride's outcome, and a design point's result over all its rides.

A *ride* is one simulation of a design on one terrain seed in one ride condition (a terrain
at a speed; 10 s by default);
a *point* is a design scored over every ride its problem asks for. These are the only two
shapes a simulated design takes between the FMU and the CSV files (study/results.py maps a
`PointResult` to and from its evaluations.csv columns). This module loads without fmpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from .. import design, limits
from ..problem import weighted_score


@dataclass
class RideOutcome:
    """One ride: objectives from the FMU's accumulators, or the reason it failed.

    The ride events cover the ride up to time_reached (also of a failed ride); NaN and 0
    when the FMU had none to give (the ride never started)."""
    ground_following: float
    ride_comfort: float
    failed: bool
    reason: str
    steps: int
    rejected: int
    wall_time: float
    time_reached: float
    trace: pd.DataFrame | None = None
    rim_time: float = math.nan         # s with x2 <= 0 (on the rim)
    rim_strikes: int = 0               # entries into x2 <= 0
    bottom_time: float = math.nan      # s with x1 <= -1 (past full compression)
    bottom_outs: int = 0               # entries into x1 <= -1
    top_outs: int = 0                  # entries into x1 >= 0 (past full extension)
    airborne_time: float = math.nan    # s with x2 > 1
    min_x1: float = math.nan           # smallest x1 and x2 of the ride (solver 1: at the integrator's points)
    min_x2: float = math.nan
    seed: int = 0                      # the terrain seed, speed and condition ridden (set by the evaluator)
    speed: float = 0.0
    condition: str = ""                # its RideCondition's tag


def objectives(int_gap: float, int_a1_sq: float, duration: float) -> tuple[float, float]:
    """Ground following and ride comfort from a ride's integrals."""
    return int_gap / duration, math.sqrt(int_a1_sq / duration) if int_a1_sq >= 0 else math.nan


def mean_objectives(rides: list[RideOutcome]) -> tuple[float, float]:
    """The mean GF and RC of rides."""
    return float(np.mean([r.ground_following for r in rides])), float(np.mean([r.ride_comfort for r in rides]))


@dataclass
class PointResult:
    """A design point scored over its rides (terrain seeds x conditions). GF, RC and the penalty do
    not depend on the weighting, so one result serves every weighting's score."""
    x: np.ndarray
    ground_following: float        # mean over the rides; inf when failed or unphysical
    ride_comfort: float
    penalty: float
    failed: bool
    reason: str
    rides: list[RideOutcome] = field(default_factory=list)   # empty when read back from a CSV
    wall_time: float = 0.0
    facts: limits.RideFacts = limits.RideFacts.unknown()
    plausible: bool = False
    implausible_reasons: str = ""
    by_condition: dict[str, tuple[float, float]] = field(default_factory=dict)   # tag -> mean GF, RC
    failed_seeds: tuple[int, ...] = ()    # the terrain seed(s) whose ride failed

    @property
    def steps(self) -> int:
        return sum(r.steps for r in self.rides)

    def score(self, weights) -> float:
        return weighted_score(self.ground_following, self.ride_comfort, self.penalty, self.failed, weights)


def failed_point(x, reason: str, wall_time: float = 0.0) -> PointResult:
    """A point that scores +inf: unphysical (not simulated), or a ride of it failed."""
    implausible = "unphysical" if reason.startswith("unphysical") else "the run failed"
    return PointResult(design.as_vector(x), math.inf, math.inf, math.inf, True, reason, wall_time=wall_time,
                       implausible_reasons=implausible)


def unphysical_point(x) -> PointResult | None:
    """The +inf result of a design that breaks a sign constraint (it is not simulated), or None:
    the one place the check is made before a point is scored."""
    reason = design.unphysical_reason(x)
    return failed_point(x, f"unphysical: {reason}") if reason else None
