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

Where a limit (a damping ratio or a [constraints] limit: the penalty jumps by its weight)
ends a window between two grid points, a straight line across the jump says nothing, so the
edge is located by bisection between the last point inside and the first outside, to
RESOLUTION of the value, in at most MAX_BISECTIONS more scored points per window end. Those
points are scored by the same scorer, in rounds that gather every edge of every weighting,
and are rows of the table like the grid's (`bisection` true).

One table per weighting, `sensitivity_<w_gf>-<w_rc>.csv`: a row per sweep point with its
score, GF, RC, penalty, verdict and the limits it breaks (damping ratios and [constraints]), and on every row of a parameter its
summary (the score's change for the +-10 % moves, the window of values over which the
score stays within 1 % of the design's and what ends it at each side). This module loads
without fmpy.
"""
from __future__ import annotations

import math
from collections import ChainMap
from dataclasses import dataclass, replace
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
RESOLUTION = 1e-4          # relative: a limit's edge is bracketed to this share of the value
MAX_BISECTIONS = 14        # scored points per window end at most: 2**-14 of a cell as wide as
                           # 1.6 times the value still reaches RESOLUTION (the grids' cells are
                           # 0.05 to 0.15 times it: 9 to 11 points)

# What ends a window at one side (the `window_low_end`, `window_high_end` columns):
OPEN = "open"              # the sweep ended inside the window: it goes on beyond
SCORE = "score"            # the score crossed the 1 % level (the chord between two points)
LIMIT = "limit"            # a limit's penalty jumps there (located by bisection)
BOUND = "bound"            # the sweep ended inside it at the parameter's [constraints] bound
FAILURE = "failure"        # the next point failed (the last point inside is the end)

POINT_COLUMNS = ("w_gf", "w_rc", "parameter", "value", "change_percent", "is_design", *design.NAMES,
                 "score", "ground_following", "ride_comfort", "penalty", "failed", "reason", "plausible",
                 "implausible_reasons", "broken_limits", "active_limits", "sag_percent", "bisection")
SUMMARY_COLUMNS = ("design_value", "design_score", "change_minus_10", "change_plus_10",
                   "change_minus_10_percent", "change_plus_10_percent", "window_low", "window_high",
                   "window_low_open", "window_high_open", "window_low_end", "window_high_end",
                   "lowest_value", "lowest_score")
ADDED_COLUMNS = {"bisection": False, "window_low_end": "", "window_high_end": ""}   # and their
# values in a table written before they were (its ends' kinds unknown but for the open ones)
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
    """One parameter's values, ascending, the design's own among them; bisected: those of them
    that bisection added to the grid."""
    parameter: str
    values: tuple[float, ...]
    bisected: frozenset[float] = frozenset()

    @property
    def index(self) -> int:
        return design.NAMES.index(self.parameter)

    def designs(self, x) -> list[np.ndarray]:
        """x with this parameter set to each of the values."""
        return [self.design(x, value) for value in self.values]

    def design(self, x, value: float) -> np.ndarray:
        """x with this parameter set to value."""
        point = design.as_vector(x).copy()
        point[self.index] = value
        return point

    def with_values(self, added) -> "Sweep":
        """The sweep with the bisection's values added."""
        added = frozenset(map(float, added)) - set(self.values)
        return replace(self, values=tuple(sorted({*self.values, *added})), bisected=self.bisected | added)


def sweeps(x, problem: TuningProblem) -> list[Sweep]:
    """The eight sweeps around design x under the problem's model and [constraints] bounds."""
    x = design.as_vector(x)
    bounds = parameter_bounds(problem)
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


def parameter_bounds(problem: TuningProblem) -> dict[str, tuple[float, float]]:
    """parameter -> its [constraints] bounds (lo, hi), beyond which the penalty applies."""
    return {name: (lo, hi) for name, lo, hi in problem.settings.constraint_limits.bounds}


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


def points_to_score(designs_by_weighting: dict, problem: TuningProblem, known=None) -> int:
    """How many designs sweep_around scores on its grids (known and unphysical ones are not
    scored); its bisection adds more as it goes."""
    known = known or {}
    points = {design_key(p): p for x in designs_by_weighting.values() for p in sweep_designs(x, sweeps(x, problem))}
    return sum(1 for key, p in points.items() if key not in known and not design.unphysical_reason(p))


# ---- The limits a point breaks ----------------------------------------------------------------

def broken_keys(point: PointResult, problem: TuningProblem) -> frozenset[str]:
    """The limits a scored point breaks, each named by its key and side whatever the value
    ('sag_percent max', 'zeta_RL max'): where the next point breaks one that the last point
    inside a window does not, the penalty jumps by its weight."""
    found = limits.checks(problem.settings.constraint_limits, point.x, point.facts)
    keys = {f"{c.key} {'max' if c.upper else 'min'}" for c in found if c.violated}
    return frozenset(keys | {key for key, _ in _damping_breaks(point.x, problem)})


def damping_violations(x, problem: TuningProblem) -> str:
    """The damping-ratio constraints x breaks (they add to the penalty too): 'zeta_RH 1.03 > 1'."""
    return "; ".join(text for _, text in _damping_breaks(x, problem))


def _damping_breaks(x, problem: TuningProblem) -> list[tuple[str, str]]:
    """(key, text) of each damping-ratio constraint x breaks: ('zeta_RH max', 'zeta_RH 1.03 >= 1')."""
    s = problem.settings
    if design.unphysical_reason(x):
        return []
    broken = []
    for name, zeta in design.damping_ratios(x, s.model.m1).items():
        label = f"zeta_{name.removeprefix('b_')}"
        if zeta <= s.constraints.zeta_min:
            broken.append((f"{label} min", f"{label} {zeta:.4g} <= {s.constraints.zeta_min:g}"))
        elif zeta >= s.constraints.zeta_max:
            broken.append((f"{label} max", f"{label} {zeta:.4g} >= {s.constraints.zeta_max:g}"))
    return broken


# ---- The window ---------------------------------------------------------------------------------

@dataclass(frozen=True)
class Edge:
    """One end of a window: where it is, what ends it there (OPEN, SCORE, LIMIT, BOUND,
    FAILURE) and the first sweep value beyond it (NaN when the sweep ended inside)."""
    value: float
    kind: str
    beyond: float = math.nan


NO_EDGE = Edge(math.nan, "")         # no window: the design's own score is not finite


def window_level(design_score: float, tolerance: float = WINDOW) -> float:
    """The highest score inside the window."""
    return design_score + tolerance * abs(design_score)


def window(values: np.ndarray, scores: np.ndarray, design_value: float,
           tolerance: float = WINDOW) -> tuple[float, float, bool, bool]:
    """window_edges without limits or bounds, as (low, high, low_open, high_open)."""
    low, high = window_edges(values, scores, design_value, tolerance)
    return low.value, high.value, low.kind == OPEN, high.kind == OPEN


def window_edges(values, scores, design_value: float, tolerance: float = WINDOW, broken=None,
                 bounds: tuple[float, float] | None = None) -> tuple[Edge, Edge]:
    """The interval around design_value over which the score stays <= window_level, as its low
    and high ends. Walking out from the design, an end is
    - SCORE where the straight line between the last point inside and the first outside
      crosses the level;
    - LIMIT at the last point inside when the first outside breaks a limit that it does not
      (broken: the set of broken_keys of each point): the score jumps there, and bisection
      has brought the two points close;
    - FAILURE at the last point inside when the first outside failed;
    - BOUND at the sweep's end, inside the window, when that end is the parameter's bound
      (bounds: its (lo, hi)) to within SAME times the design's value (the grid leaves out a
      bound that close to one of its anchors, which then ends the sweep), beyond which the
      penalty applies; OPEN at any other end of the sweep.
    NO_EDGE twice when the design's own score is not finite."""
    order = np.argsort(values, kind="stable")
    values, scores = np.asarray(values, float)[order], np.asarray(scores, float)[order]
    broken = [broken[i] for i in order] if broken is not None else [frozenset()] * len(values)
    centre = int(np.flatnonzero(values == design_value)[0])
    if not math.isfinite(scores[centre]):
        return NO_EDGE, NO_EDGE
    curve = _Curve(values, scores, broken, window_level(scores[centre], tolerance), abs(design_value) or 1.0)
    low, high = bounds or (-math.inf, math.inf)
    return curve.edge(centre, -1, low), curve.edge(centre, +1, high)


@dataclass(frozen=True)
class _Curve:
    """A sweep's points in ascending value, the window's level and the design's scale."""
    values: np.ndarray
    scores: np.ndarray
    broken: list
    level: float
    scale: float

    def edge(self, centre: int, direction: int, bound: float) -> Edge:
        """Where the score first rises above the level walking from centre in direction."""
        values, scores = self.values, self.scores
        i = centre
        while 0 <= i + direction < len(values) and scores[i + direction] <= self.level:
            i += direction
        last, outside = float(values[i]), i + direction
        if not 0 <= outside < len(values):
            return Edge(last, BOUND if abs(last - bound) <= SAME * self.scale else OPEN)
        beyond = float(values[outside])
        if not math.isfinite(scores[outside]):
            return Edge(last, FAILURE, beyond)
        if self.broken[outside] - self.broken[i]:
            return Edge(last, LIMIT, beyond)
        fraction = (self.level - scores[i]) / (scores[outside] - scores[i])
        return Edge(float(last + fraction * (beyond - last)), SCORE, beyond)


# ---- Limits' edges, by bisection ----------------------------------------------------------------

@dataclass
class _Bracket:
    """A window end at a limit being narrowed: a value inside the window, one outside, and
    the values scored between them so far."""
    weights: tuple[float, float]
    x: np.ndarray
    sweep: Sweep
    level: float
    inside: float
    outside: float
    added: list[float]

    @property
    def middle(self) -> float:
        return 0.5 * (self.inside + self.outside)

    @property
    def done(self) -> bool:
        """Narrow enough, out of points, or out of floats between its ends."""
        width = abs(self.outside - self.inside)
        return (width <= RESOLUTION * max(abs(self.inside), abs(self.outside))
                or len(self.added) >= MAX_BISECTIONS or self.middle in (self.inside, self.outside))

    def halve(self, point: PointResult) -> None:
        """Keep the half the middle's score says the edge is in; whatever makes the middle
        leave the window (the limit, or the score rising first) the bracket follows it."""
        self.added.append(self.middle)
        if point.score(self.weights) <= self.level:
            self.inside = self.middle
        else:
            self.outside = self.middle


def bisect_limit_edges(designs_by_weighting: dict, found: dict, scored: dict, problem: TuningProblem,
                       scorer, known=None) -> dict:
    """weights -> its sweeps with the points bisection adds where a limit ends a window; their
    results go into scored. Each round scores the middles of every bracket not yet done in
    one call of scorer (each distinct design once, none that known or scored holds)."""
    brackets = [bracket for w, x in designs_by_weighting.items() for sweep in found[w]
                for bracket in _limit_brackets(w, x, sweep, scored, problem)]
    every_result = ChainMap(scored, known or {})
    while waiting := [b for b in brackets if not b.done]:
        middles = [b.sweep.design(b.x, b.middle) for b in waiting]
        scored.update(score_designs(middles, scorer, every_result))
        for bracket, middle in zip(waiting, middles):
            bracket.halve(scored[design_key(middle)])
    added: dict[tuple, list[float]] = {}
    for b in brackets:
        added.setdefault((b.weights, b.sweep.parameter), []).extend(b.added)
    return {w: [s.with_values(added.get((w, s.parameter), ())) for s in sweeps_of]
            for w, sweeps_of in found.items()}


def _limit_brackets(weights, x, sweep: Sweep, scored: dict, problem: TuningProblem) -> list[_Bracket]:
    """A bracket for each end of the sweep's window that a limit makes: the grid cell it lies in."""
    results = [scored[design_key(p)] for p in sweep.designs(x)]
    design_value = float(x[sweep.index])
    scores = [r.score(weights) for r in results]
    edges = window_edges(sweep.values, scores, design_value, broken=[broken_keys(r, problem) for r in results])
    level = window_level(scores[sweep.values.index(design_value)])
    return [_Bracket(weights, design.as_vector(x), sweep, level, edge.value, edge.beyond, [])
            for edge in edges if edge.kind == LIMIT]


# ---- The table ---------------------------------------------------------------------------------

def sweep_table(x, weights, found: list[Sweep], scored: dict, problem: TuningProblem) -> list[dict]:
    """The rows of sensitivity_<weighting>.csv: every sweep point, then its parameter's summary."""
    x = design.as_vector(x)
    bounds = parameter_bounds(problem)
    rows = []
    for sweep in found:
        results = [scored[design_key(p)] for p in sweep.designs(x)]
        points = [_point_row(x, weights, sweep, value, point, problem) for value, point in zip(sweep.values, results)]
        summary = summarize(np.array(sweep.values), np.array([r["score"] for r in points]), float(x[sweep.index]),
                            [broken_keys(point, problem) for point in results], bounds.get(sweep.parameter))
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
            "active_limits": limits.active_limits(found), "sag_percent": point.facts.sag_percent,
            "bisection": value in sweep.bisected}


def summarize(values: np.ndarray, scores: np.ndarray, design_value: float, broken=None,
              bounds: tuple[float, float] | None = None) -> dict:
    """One parameter's summary: the score's change at value * (1 -+ STEP) (absolute, and in % of
    the design's score), the window and what ends it at each side (window_edges), and the
    lowest score of the sweep (its bisection points included) and where it is."""
    at = {float(v): float(s) for v, s in zip(values, scores)}
    best = at[design_value]
    minus, plus = (at.get(design_value * (1 + sign * STEP), math.nan) - best for sign in (-1, 1))
    low, high = window_edges(values, scores, design_value, broken=broken, bounds=bounds)
    lowest = int(np.argmin(scores))
    percent = (lambda change: 100.0 * change / abs(best)) if math.isfinite(best) and best else (lambda _: math.nan)
    return {"design_value": design_value, "design_score": best,
            "change_minus_10": minus, "change_plus_10": plus,
            "change_minus_10_percent": percent(minus), "change_plus_10_percent": percent(plus),
            "window_low": low.value, "window_high": high.value,
            "window_low_open": low.kind == OPEN, "window_high_open": high.kind == OPEN,
            "window_low_end": low.kind, "window_high_end": high.kind,
            "lowest_value": float(values[lowest]), "lowest_score": float(scores[lowest])}


def write_table(path: str | Path, rows: list[dict]) -> Path:
    """The table, written whole through a temporary file (results.write_rows): a study killed
    while writing it leaves none, and its resume writes it."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    return results.write_rows(path, COLUMNS, rows)


def sweep_around(designs_by_weighting: dict, problem: TuningProblem, scorer, known=None) -> dict:
    """weights -> the rows of its table, for each weighting's design; the points of all the
    sweeps scored together, each once, then the bisection's in rounds (bisect_limit_edges)."""
    found = {w: sweeps(x, problem) for w, x in designs_by_weighting.items()}
    points = [p for w, x in designs_by_weighting.items() for p in sweep_designs(x, found[w])]
    scored = score_designs(points, scorer, known)
    found = bisect_limit_edges(designs_by_weighting, found, scored, problem, scorer, known)
    return {w: sweep_table(x, w, found[w], scored, problem) for w, x in designs_by_weighting.items()}
