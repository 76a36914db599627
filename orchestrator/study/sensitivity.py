"""Sensitivity around a design: which knob matters, and how much room there is.

Each of the eight parameters is swept alone around the design, the others held
(docs/reading_results.md, Sensitivity). The sweep of a parameter always holds the design's
own value and exactly value * 0.9 and value * 1.1 (the summary's +-10 % moves), and spreads
over a range a tuner can set:

- k1 over the spring rates that give a static sag from the design's - 10 to + 10
  percentage points (within SAG_LIMITS), computed from the frame's static balance
  (physics.k1_for_sag; each row also records the sag the FMU found, `sag_percent`);
- a parameter that [constraints] bounds (k2 on a tire's pressure range) over its bounds,
  widened to hold the design's value;
- every other one over MULTIPLIERS times its value (0.5x to 1.5x).

A point breaking a sign constraint is never part of a sweep. The points come back scored
from a scorer (the study's pool, simulate's, or a test's function): each distinct design is
scored once, and the ones already known (the study's cache) not at all.

One table per weighting, `sensitivity_<w_gf>-<w_rc>.csv`: a row per sweep point with its
score, GF, RC, penalty, verdict and the limits it breaks (damping ratios and [constraints]), and on every row of a parameter its
summary (the score's change for the +-10 % moves, and the window of values over which the
score stays within 1 % of the design's). This module loads without fmpy.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .. import design, limits, physics
from ..problem import TuningProblem, weighting_label
from ..sim.outcomes import PointResult, unphysical_point
from . import results

STEP = 0.1                 # the summary's move: value * (1 - STEP) and value * (1 + STEP)
WINDOW = 0.01              # the window: score <= design's score + WINDOW * |design's score|
MULTIPLIERS = (0.5, 0.6, 0.7, 0.8, 0.95, 1.05, 1.2, 1.3, 1.4, 1.5)   # beside the anchors 0.9, 1, 1.1
RANGE_POINTS = 11          # points spread over k1's sag range or a bounded parameter's bounds
SAG_SPAN = 10.0            # percentage points of sag either side of the design's
SAG_LIMITS = (5.0, 80.0)   # % of travel: the sags a rear shock is set to, with room either side
SAME = 1e-3                # relative: a spread point this close to an anchor is left out

POINT_COLUMNS = ("w_gf", "w_rc", "parameter", "value", "change_percent", "is_design", *design.NAMES,
                 "score", "ground_following", "ride_comfort", "penalty", "failed", "reason", "plausible",
                 "implausible_reasons", "broken_limits", "active_limits", "sag_percent")
SUMMARY_COLUMNS = ("design_value", "design_score", "change_minus_10", "change_plus_10",
                   "change_minus_10_percent", "change_plus_10_percent", "window_low", "window_high",
                   "window_low_open", "window_high_open", "lowest_value", "lowest_score")
COLUMNS = (*POINT_COLUMNS, *SUMMARY_COLUMNS)


def design_key(x) -> tuple[float, ...]:
    """A design's exact key, as the study's cache has it (runner.point_key)."""
    return tuple(float(v) for v in x)


def csv_path(directory: str | Path, weights) -> Path:
    """directory/sensitivity_w<w_gf>-<w_rc>.csv"""
    return Path(directory) / f"sensitivity_{weighting_label(*weights)}.csv"


# ---- The sweeps ------------------------------------------------------------------------------

@dataclass(frozen=True)
class Sweep:
    """One parameter's values, ascending, the design's own among them."""
    parameter: str
    values: tuple[float, ...]

    @property
    def index(self) -> int:
        return design.NAMES.index(self.parameter)

    def designs(self, x) -> list[np.ndarray]:
        """x with this parameter set to each of the values."""
        points = []
        for value in self.values:
            point = design.as_vector(x).copy()
            point[self.index] = value
            points.append(point)
        return points


def sweeps(x, problem: TuningProblem) -> list[Sweep]:
    """The eight sweeps around design x under the problem's model and [constraints] bounds."""
    x = design.as_vector(x)
    bounds = {name: (lo, hi) for name, lo, hi in problem.settings.constraint_limits.bounds}
    found = []
    for i, name in enumerate(design.NAMES):
        value = float(x[i])
        if name == "k1":
            spread = _k1_spread(value, problem)
        elif name in bounds:
            lo, hi = bounds[name]
            spread = np.linspace(min(lo, value), max(hi, value), RANGE_POINTS)
        else:
            spread = value * np.array(MULTIPLIERS)
        found.append(_physical(x, Sweep(name, _with_anchors(value, spread))))
    return found


def _k1_spread(k1: float, problem: TuningProblem) -> np.ndarray:
    """k1 values (kN/m) for the sags from the design's - SAG_SPAN to + SAG_SPAN points, held in
    SAG_LIMITS but always reaching the design's own sag."""
    model, to_si = problem.settings.model, design.PARAMETERS[0].to_si
    sag = physics.sag_for_k1(k1 * to_si, model)
    low = min(max(sag - SAG_SPAN, SAG_LIMITS[0]), sag)
    high = max(min(sag + SAG_SPAN, SAG_LIMITS[1]), sag)
    return np.array([physics.k1_for_sag(s, model) / to_si for s in np.linspace(low, high, RANGE_POINTS)])


def _with_anchors(value: float, spread) -> tuple[float, ...]:
    """The spread with the design's value and exactly value * (1 -+ STEP) in it; spread points
    within SAME of an anchor are dropped so that no two points nearly coincide."""
    anchors = (value * (1 - STEP), value, value * (1 + STEP))
    scale = abs(value) or 1.0
    kept = [float(v) for v in spread if all(abs(v - a) > SAME * scale for a in anchors)]
    return tuple(sorted(set(kept) | set(anchors)))


def _physical(x, sweep: Sweep) -> Sweep:
    """The sweep without the values that break a sign constraint (a bound may reach past 0)."""
    values = [v for v, point in zip(sweep.values, sweep.designs(x)) if not design.unphysical_reason(point)]
    return Sweep(sweep.parameter, tuple(values))


def sweep_designs(x, found: list[Sweep]) -> list[np.ndarray]:
    """Every design of the sweeps, each once (the design itself is in all eight)."""
    distinct = {}
    for sweep in found:
        for point in sweep.designs(x):
            distinct.setdefault(design_key(point), point)
    return list(distinct.values())


# ---- Scoring -----------------------------------------------------------------------------------

def score_designs(points, scorer, known=None) -> dict[tuple, PointResult]:
    """Each distinct design scored once: taken from known (a study's cache) when there, +inf
    without simulating when unphysical, else from one call scorer(designs) -> results."""
    known = known or {}
    scored, to_score = {}, {}
    for point in points:
        key = design_key(point)
        if key in scored or key in to_score:
            continue
        unphysical = None if key in known else unphysical_point(point)
        if key in known or unphysical:
            scored[key] = known.get(key, unphysical)
        else:
            to_score[key] = design.as_vector(point)
    if to_score:
        scored.update(zip(to_score, scorer(list(to_score.values()))))
    return scored


# ---- The table ---------------------------------------------------------------------------------

def sweep_table(x, weights, found: list[Sweep], scored: dict, problem: TuningProblem) -> list[dict]:
    """The rows of sensitivity_<weighting>.csv: every sweep point, then its parameter's summary."""
    x = design.as_vector(x)
    rows = []
    for sweep in found:
        points = [_point_row(x, weights, sweep, value, scored[design_key(p)], problem)
                  for value, p in zip(sweep.values, sweep.designs(x))]
        summary = summarize(np.array(sweep.values), np.array([r["score"] for r in points]),
                            float(x[sweep.index]))
        rows += [{**row, **summary} for row in points]
    return rows


def _point_row(x, weights, sweep: Sweep, value: float, point: PointResult, problem: TuningProblem) -> dict:
    original = float(x[sweep.index])
    found = limits.checks(problem.settings.constraint_limits, point.x, point.facts)
    broken = "; ".join(filter(None, [damping_violations(point.x, problem), limits.violation_reasons(found)]))
    return {"w_gf": weights[0], "w_rc": weights[1], "parameter": sweep.parameter, "value": value,
            "change_percent": 100.0 * (value / original - 1.0) if original else math.nan,
            "is_design": value == original, **dict(zip(design.NAMES, design_key(point.x))),
            "score": point.score(weights), "ground_following": point.ground_following,
            "ride_comfort": point.ride_comfort, "penalty": point.penalty, "failed": point.failed,
            "reason": point.reason, "plausible": point.plausible,
            "implausible_reasons": point.implausible_reasons, "broken_limits": broken,
            "active_limits": limits.active_limits(found), "sag_percent": point.facts.sag_percent}


def damping_violations(x, problem: TuningProblem) -> str:
    """The damping-ratio constraints x breaks (they add to the penalty too): 'zeta_RH 1.03 > 1'."""
    s = problem.settings
    if design.unphysical_reason(x):
        return ""
    broken = []
    for name, zeta in design.damping_ratios(x, s.model.m1).items():
        label = f"zeta_{name.removeprefix('b_')} {zeta:.4g}"
        if zeta <= s.constraints.zeta_min:
            broken.append(f"{label} <= {s.constraints.zeta_min:g}")
        elif zeta >= s.constraints.zeta_max:
            broken.append(f"{label} >= {s.constraints.zeta_max:g}")
    return "; ".join(broken)


def summarize(values: np.ndarray, scores: np.ndarray, design_value: float) -> dict:
    """One parameter's summary: the score's change at value * (1 -+ STEP) (absolute, and in % of
    the design's score), the window, and the lowest score of the sweep and where it is."""
    at = {float(v): float(s) for v, s in zip(values, scores)}
    best = at[design_value]
    minus, plus = (at.get(design_value * (1 + sign * STEP), math.nan) - best for sign in (-1, 1))
    low, high, low_open, high_open = window(values, scores, design_value)
    lowest = int(np.argmin(scores))
    percent = (lambda change: 100.0 * change / abs(best)) if math.isfinite(best) and best else (lambda _: math.nan)
    return {"design_value": design_value, "design_score": best,
            "change_minus_10": minus, "change_plus_10": plus,
            "change_minus_10_percent": percent(minus), "change_plus_10_percent": percent(plus),
            "window_low": low, "window_high": high, "window_low_open": low_open, "window_high_open": high_open,
            "lowest_value": float(values[lowest]), "lowest_score": float(scores[lowest])}


def window(values: np.ndarray, scores: np.ndarray, design_value: float,
           tolerance: float = WINDOW) -> tuple[float, float, bool, bool]:
    """The interval around design_value over which the score stays <= its score + tolerance *
    |its score|: (low, high, low_open, high_open). Each end is where the straight line between
    the last sweep point inside and the first outside crosses that level (the last point inside
    when the first outside failed); an end is open when the sweep ends inside. NaNs when the
    design's own score is not finite."""
    order = np.argsort(values)
    values, scores = np.asarray(values, float)[order], np.asarray(scores, float)[order]
    centre = int(np.flatnonzero(values == design_value)[0])
    best = scores[centre]
    if not math.isfinite(best):
        return math.nan, math.nan, False, False
    level = best + tolerance * abs(best)
    low, low_open = _edge(values, scores, centre, -1, level)
    high, high_open = _edge(values, scores, centre, +1, level)
    return low, high, low_open, high_open


def _edge(values: np.ndarray, scores: np.ndarray, centre: int, direction: int, level: float):
    """Where the score first rises above level walking from centre in direction, and whether
    the sweep ran out first."""
    i = centre
    while 0 <= i + direction < len(values) and scores[i + direction] <= level:
        i += direction
    outside = i + direction
    if not 0 <= outside < len(values):
        return float(values[i]), True
    if not math.isfinite(scores[outside]):
        return float(values[i]), False
    fraction = (level - scores[i]) / (scores[outside] - scores[i])
    return float(values[i] + fraction * (values[outside] - values[i])), False


def write_table(path: str | Path, rows: list[dict]) -> Path:
    """The table, written whole through a temporary file (results.write_rows): a study killed
    while writing it leaves none, and its resume writes it."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return results.write_rows(path, COLUMNS, rows)


def sweep_around(designs_by_weighting: dict, problem: TuningProblem, scorer, known=None) -> dict:
    """weights -> the rows of its table, for each weighting's design; the points of all the
    sweeps scored together, each once."""
    found = {w: sweeps(x, problem) for w, x in designs_by_weighting.items()}
    points = [p for w, x in designs_by_weighting.items() for p in sweep_designs(x, found[w])]
    scored = score_designs(points, scorer, known)
    return {w: sweep_table(x, w, found[w], scored, problem) for w, x in designs_by_weighting.items()}
