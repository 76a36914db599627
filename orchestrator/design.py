"""The design space: eight tuning parameters in the paper's scaled units, their
conversion to the FMU's SI parameters, and the constraints (design brief section 3,
items 6-7).

Sign constraints make a point unphysical: it is not simulated and scores +inf.
Damping-ratio constraints 0.2 < zeta_i < 1.0 add a penalty
100 * (sum of squared violations + number of violated constraints).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Parameter:
    name: str          # also the FMU variable name
    unit: str          # scaled unit of the design vector
    default: float
    to_si: float       # SI value = scaled value * to_si
    sign: int          # +1: must be > 0, -1: must be < 0
    description: str


PARAMETERS = (
    Parameter("k1", "kN/m", 6.0, 1e3, +1, "suspension spring rate"),
    Parameter("k2", "kN/m", 20.0, 1e3, +1, "tire spring rate"),
    Parameter("b_RH", "kN.s/m", 1.0, 1e3, +1, "high-speed rebound damping"),
    Parameter("b_RL", "kN.s/m", 1.0, 1e3, +1, "low-speed rebound damping"),
    Parameter("b_CL", "kN.s/m", 1.0, 1e3, +1, "low-speed compression damping"),
    Parameter("b_CH", "kN.s/m", 1.0, 1e3, +1, "high-speed compression damping"),
    Parameter("v_cross_R", "m/s", 2.0, 1.0, +1, "rebound low/high-speed crossover"),
    Parameter("v_cross_C", "m/s", -2.0, 1.0, -1, "compression low/high-speed crossover"),
)
NAMES = tuple(p.name for p in PARAMETERS)
DAMPING_NAMES = ("b_RH", "b_RL", "b_CL", "b_CH")
DEFAULT = np.array([p.default for p in PARAMETERS])
DIMENSION = len(PARAMETERS)

# The paper's per-parameter step sizes (GPS steps, and the scale of random start points).
PAPER_STEP = np.array([2.0, 2.0, 0.5, 0.5, 0.5, 0.5, 1.0, 1.0])


@dataclass(frozen=True)
class Constraints:
    zeta_min: float = 0.2
    zeta_max: float = 1.0
    penalty_weight: float = 100.0


def as_vector(values) -> np.ndarray:
    """A design vector of 8 floats, or a ValueError that says what is wrong."""
    x = np.asarray(values, dtype=float).reshape(-1)
    if x.size != DIMENSION:
        raise ValueError(f"a design has {DIMENSION} values ({', '.join(NAMES)}), got {x.size}")
    return x


def parse(text: str | None) -> np.ndarray:
    """A design from the command line: 'k1=4.4,b_RL=0.24' (others default) or 8 numbers.

    Values are in the scaled units of the design vector (kN/m, kN.s/m, m/s)."""
    if text is None or not text.strip():
        return DEFAULT.copy()
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if all("=" not in p for p in parts):
        try:
            return as_vector([float(p) for p in parts])
        except ValueError as error:
            raise ValueError(f"design '{text}': {error}") from None
    x = DEFAULT.copy()
    for part in parts:
        name, _, value = part.partition("=")
        name = name.strip()
        if name not in NAMES:
            raise ValueError(f"design '{text}': unknown parameter '{name}'; "
                             f"the parameters are {', '.join(NAMES)}")
        try:
            x[NAMES.index(name)] = float(value)
        except ValueError:
            raise ValueError(f"design '{text}': '{value.strip()}' is not a number for {name}") from None
    return x


def describe(x) -> str:
    """'k1=6 kN/m, k2=20 kN/m, ...' for messages and tables."""
    return ", ".join(f"{p.name}={v:.6g} {p.unit}" for p, v in zip(PARAMETERS, as_vector(x)))


def to_fmu_parameters(x) -> dict[str, float]:
    """The FMU's SI parameter values for design x."""
    return {p.name: float(v) * p.to_si for p, v in zip(PARAMETERS, as_vector(x))}


def unphysical_reason(x) -> str | None:
    """Why x violates a sign constraint (or is not finite), or None if it does not."""
    problems = []
    for p, v in zip(PARAMETERS, as_vector(x)):
        if not math.isfinite(v):
            problems.append(f"{p.name} = {v} is not finite")
        elif v * p.sign <= 0:
            problems.append(f"{p.name} = {v:.6g} must be {'> 0' if p.sign > 0 else '< 0'}")
    return "; ".join(problems) or None


def damping_ratios(x, m1: float = 50.0) -> dict[str, float]:
    """zeta_i = b_i / (2 sqrt(m1 k1)) in SI units, for the four damping coefficients."""
    si = to_fmu_parameters(x)
    critical = 2.0 * math.sqrt(m1 * si["k1"]) if si["k1"] > 0 else math.nan
    return {name: si[name] / critical for name in DAMPING_NAMES}


def penalty(x, m1: float = 50.0, constraints: Constraints = Constraints()) -> float:
    """The damping-ratio penalty of a physical point (0 when every ratio is in range)."""
    squared, count = 0.0, 0
    for zeta in damping_ratios(x, m1).values():
        if not constraints.zeta_min < zeta < constraints.zeta_max:
            violation = max(constraints.zeta_min - zeta, zeta - constraints.zeta_max, 0.0)
            squared += violation * violation
            count += 1
    return constraints.penalty_weight * (squared + count)
