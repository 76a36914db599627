"""Ride limits: what a tuning must do to be fitted to a real bike, checked against what
its runs did (docs/constraints.md).

One mechanism serves two uses:

- the plausibility rules (``[plausibility]``) judge every evaluated point, and never
  change a score: a tuning that rides on its rims is reported as implausible;
- the constraints (``[constraints]``) add to a point's penalty as the paper's
  damping-ratio constraints do: weight * (sum of squared normalized violations + count).

Each limit compares one quantity of a point with a bound. Its normalized distance is
d = (value - bound) / scale, signed so that d > 0 is a violation, where scale is the
bound's magnitude (1 for a bound of 0). A point violates a limit when d > 0 and sits on
it (the limit is *active*) when d > -ACTIVE_TOLERANCE.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from . import design

ACTIVE_TOLERANCE = 0.01     # within 1 % of the bound's magnitude


@dataclass(frozen=True)
class Limits:
    """A set of limits; an unset limit is an empty range or an infinite maximum."""
    bounds: tuple[tuple[str, float, float], ...] = ()   # (parameter, lo, hi) in design units
    sag_percent: tuple[float, ...] = ()                 # (lo, hi): static sag, % of travel
    max_tire_compression_percent: float = math.inf       # static, % of the tire's height
    max_rim_strikes: float = math.inf                    # mean per run
    max_rim_time_percent: float = math.inf               # mean time on the rim, % of the run
    max_bottom_outs: float = math.inf                    # mean per run

    @property
    def any(self) -> bool:
        return bool(self.bounds or self.sag_percent) or any(
            math.isfinite(getattr(self, f.name)) for f in fields(self) if f.name.startswith("max_"))


@dataclass(frozen=True)
class RideFacts:
    """What a point did: its static equilibrium, and the means over seeds of its runs' events."""
    sag_percent: float
    tire_compression_percent: float
    rim_strikes: float
    rim_time: float            # s per run
    bottom_outs: float
    airborne_time: float       # s per run
    duration: float            # s, the length of a run

    @classmethod
    def unknown(cls, duration: float = math.nan) -> "RideFacts":
        """The facts of a point that was not simulated (unphysical) or failed."""
        return cls(*([math.nan] * 6), duration)

    @property
    def rim_time_percent(self) -> float:
        return 100.0 * self.rim_time / self.duration


def sag_percent(static_outputs) -> float:
    """Static sag, % of travel, from the FMU's outputs at static equilibrium (x1 = -1 is full travel)."""
    return -100.0 * static_outputs["x1"]


def tire_compression_percent(static_outputs) -> float:
    """Static tire compression, % of its unloaded height (x2 = 0 is the rim on the ground)."""
    return 100.0 * (1.0 - static_outputs["x2"])


def ride_facts(static_outputs, rides, duration: float) -> RideFacts:
    """A point's facts: its static sag and tire compression (NaN without a static
    equilibrium) and the means over its rides of their events."""
    def mean(name):
        return float(np.mean([getattr(r, name) for r in rides])) if rides else math.nan
    return RideFacts(
        sag_percent=sag_percent(static_outputs) if static_outputs else math.nan,
        tire_compression_percent=tire_compression_percent(static_outputs) if static_outputs else math.nan,
        rim_strikes=mean("rim_strikes"), rim_time=mean("rim_time"), bottom_outs=mean("bottom_outs"),
        airborne_time=mean("airborne_time"), duration=duration)


# The quantity each limit key bounds: (label, unit, how to read it).
_SAG = ("sag", " %", lambda f: f.sag_percent)
_MAXIMA = {
    "max_tire_compression_percent": ("static tire compression", " %", lambda f: f.tire_compression_percent),
    "max_rim_strikes": ("rim strikes", " per run", lambda f: f.rim_strikes),
    "max_rim_time_percent": ("time on the rim", " % of the run", lambda f: f.rim_time_percent),
    "max_bottom_outs": ("bottom-outs", " per run", lambda f: f.bottom_outs),
}
UNITS = {p.name: " " + p.unit for p in design.PARAMETERS}


@dataclass(frozen=True)
class Check:
    """One bound of one limit, evaluated at one point."""
    key: str          # the config key: 'bounds.k2', 'sag_percent', 'max_rim_strikes', ...
    label: str
    unit: str
    value: float
    bound: float
    upper: bool       # the value must stay <= bound (else >= bound)

    @property
    def distance(self) -> float:
        scale = abs(self.bound) or 1.0
        return (self.value - self.bound) / scale if self.upper else (self.bound - self.value) / scale

    @property
    def violated(self) -> bool:
        return self.distance > 0.0        # False for an unknown (NaN) value

    @property
    def active(self) -> bool:
        return self.distance > -ACTIVE_TOLERANCE

    @property
    def limit_text(self) -> str:
        """'sag <= 35 %'"""
        return f"{self.label} {'<=' if self.upper else '>='} {self.bound:g}{self.unit}"

    @property
    def violation_text(self) -> str:
        """'static tire compression 147 % > 100 %'"""
        return f"{self.label} {self.value:.3g}{self.unit} {'>' if self.upper else '<'} {self.bound:g}{self.unit}"


def checks(limits: Limits, x, facts: RideFacts) -> list[Check]:
    """Every set limit of limits, evaluated at design x with its facts."""
    x = design.as_vector(x)
    found = []
    for name, lo, hi in limits.bounds:
        found += _range(f"bounds.{name}", name, UNITS[name], float(x[design.NAMES.index(name)]), lo, hi)
    if limits.sag_percent:
        label, unit, read = _SAG
        found += _range("sag_percent", label, unit, read(facts), *limits.sag_percent)
    for key, (label, unit, read) in _MAXIMA.items():
        if math.isfinite(getattr(limits, key)):
            found.append(Check(key, label, unit, read(facts), getattr(limits, key), True))
    return found


def _range(key: str, label: str, unit: str, value: float, lo: float, hi: float) -> list[Check]:
    """A range limit: a lower and an upper bound."""
    return [Check(key, label, unit, value, lo, False), Check(key, label, unit, value, hi, True)]


def penalty(found: list[Check], weight: float) -> float:
    """weight * (sum of squared normalized violations + number of violations); 0 if none."""
    violated = [c.distance for c in found if c.violated]
    return weight * (sum(d * d for d in violated) + len(violated)) if violated else 0.0


def violation_reasons(found: list[Check]) -> str:
    """'static tire compression 147 % > 100 %; rim strikes 38 per run > 2 per run'"""
    return "; ".join(c.violation_text for c in found if c.violated)


def active_limits(found: list[Check]) -> str:
    """The limits a point sits on or beyond: 'sag <= 35 %; k2 >= 40 kN/m'."""
    return "; ".join(c.limit_text for c in found if c.active)


# The plausibility rules where [plausibility] sets none: the envelope of parts that exist and
# of a tire that is not riding on its rim (docs/constraints.md gives each source).
PLAUSIBLE = Limits(
    bounds=(("k1", 2.5, 45.0),            # coil springs 200-1000 lb/in at leverage ratios 2-3.5
            ("k2", 15.0, 260.0),          # 27.5 x 2.5" tire between 0.25 and 4 bar
            ("b_RH", 0.01, 5.0), ("b_RL", 0.01, 5.0), ("b_CL", 0.01, 5.0), ("b_CH", 0.01, 5.0),
            ("v_cross_R", 0.05, 5.0), ("v_cross_C", -5.0, -0.05)),
    sag_percent=(10.0, 50.0),             # beyond every maker's setup guide (10-35 %), with room to 50 %
    max_tire_compression_percent=100.0,   # at rest on the rim
    max_rim_strikes=3.0,                  # brief strikes on the biggest hits of a run
    max_rim_time_percent=1.0,             # more is riding on the rim
)


def describe(limits: Limits) -> str:
    """The limits set, as people read them: 'k2 in [46, 131] kN/m, sag in [25, 35] %, ...'."""
    parts = [f"{name} in [{lo:g}, {hi:g}]{UNITS[name]}" for name, lo, hi in limits.bounds]
    if limits.sag_percent:
        parts.append(f"sag in [{limits.sag_percent[0]:g}, {limits.sag_percent[1]:g}] %")
    for key, (label, unit, _) in _MAXIMA.items():
        if math.isfinite(getattr(limits, key)):
            parts.append(f"{label} <= {getattr(limits, key):g}{unit}")
    return ", ".join(parts)
