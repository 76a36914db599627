"""The trade-off between ground following and ride comfort, from the points a study has
already simulated (nothing more is run).

pareto.csv holds the non-dominated (GF, RC) points among every plausible evaluated point.
A point's penalty (its violated constraints) counts against both objectives, as it counts
in every weighted score: a design the constraints penalize cannot hide a feasible one, and
each weighting's plausible best lies on the front. pareto.png draws the front over all
evaluated points, implausible ones in grey, with each weighting's best marked.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import design
from ..study.results import RIDE_FACT_COLUMNS

OBJECTIVES = ("ground_following", "ride_comfort")
PARETO_COLUMNS = (*design.NAMES, *OBJECTIVES, "plausible", "penalty", *RIDE_FACT_COLUMNS)


def distinct_points(evaluations: pd.DataFrame) -> pd.DataFrame:
    """One row per evaluated design with finite objectives (a study asks many twice)."""
    finite = np.isfinite(evaluations["ground_following"]) & np.isfinite(evaluations["ride_comfort"])
    return evaluations[finite].drop_duplicates(list(design.NAMES)).reset_index(drop=True)


def non_dominated(gf: np.ndarray, rc: np.ndarray) -> np.ndarray:
    """Mask of the points no other point dominates (both objectives minimized; a point
    dominates another when it is no worse in both and better in one). Equal points all stay."""
    order = np.lexsort((rc, gf))
    keep = np.zeros(len(gf), dtype=bool)
    best_rc_before = np.inf           # least RC among points of strictly smaller GF
    start = 0
    while start < len(order):
        stop = start
        while stop < len(order) and gf[order[stop]] == gf[order[start]]:
            stop += 1
        group = order[start:stop]     # equal GF, ascending RC
        least = rc[group[0]]
        if least < best_rc_before:
            keep[group[rc[group] == least]] = True
        best_rc_before = min(best_rc_before, least)
        start = stop
    return keep


def penalized_objectives(points: pd.DataFrame) -> tuple[np.ndarray, np.ndarray]:
    """(GF + penalty, RC + penalty): what dominance compares."""
    penalty = points["penalty"].to_numpy(dtype=float)
    return points["ground_following"].to_numpy(dtype=float) + penalty, \
        points["ride_comfort"].to_numpy(dtype=float) + penalty


def pareto_front(evaluations: pd.DataFrame) -> pd.DataFrame:
    """The non-dominated plausible points, in increasing ground following."""
    points = distinct_points(evaluations)
    plausible = points[points["plausible"].astype(bool)]
    front = plausible[non_dominated(*penalized_objectives(plausible))]
    return front.sort_values(list(OBJECTIVES)).reset_index(drop=True)[list(PARETO_COLUMNS)]
