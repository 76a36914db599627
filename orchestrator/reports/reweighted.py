"""The study's best per weighting: reports/reweighted.csv.

Each run only knows its own points, but a point's GF, RC and penalty do not depend on the
weighting, so the study can say, for free, which of all its evaluated points is best under
each weighting: a point another run asked may beat the weighting's own runs.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from .. import design
from ..problem import weighted_score, weighting_text
from ..study.reading import StudyResults

REWEIGHTED_COLUMNS = ["weighting", "w_gf", "w_rc", "score", "ground_following", "ride_comfort", "penalty",
                      "run_id", "call", *design.NAMES, "plausible", "implausible_reasons",
                      "own_best_score", "own_best_run_id", "beats_own_runs"]


def weightings_of_study(study: StudyResults) -> list[tuple[float, float]]:
    """The study's weightings: its config's, else those its rows have."""
    return list(study.problem.weightings) if study.config else study.weightings


def scores_under(evaluations: pd.DataFrame, weights) -> np.ndarray:
    """Every evaluated point's score under weights, by the score's own formula."""
    failed = evaluations["failed"].to_numpy(dtype=bool) if "failed" in evaluations else \
        ~np.isfinite(evaluations["score"].to_numpy(dtype=float))
    return np.array([weighted_score(gf, rc, penalty, bad, weights) for gf, rc, penalty, bad in
                     zip(evaluations["ground_following"], evaluations["ride_comfort"], evaluations["penalty"],
                         failed)], dtype=float)


def reweighted(study: StudyResults) -> pd.DataFrame:
    """One row per weighting: the best of all evaluated points under it (penalty included),
    the run and call that first asked it, its verdict, and the weighting's own runs' best."""
    evaluations = study.evaluations
    rows = []
    for weights in weightings_of_study(study):
        scores = scores_under(evaluations, weights)
        best = evaluations.iloc[int(np.argmin(scores))]      # the first, in (run, call) order
        own = study.bests[(study.bests["w_gf"] == weights[0]) & (study.bests["w_rc"] == weights[1])]
        own_best = own.iloc[int(np.argmin(own["best_score"].to_numpy(dtype=float)))] if len(own) else None
        own_score = float(own_best["best_score"]) if own_best is not None else np.inf
        rows.append({"weighting": weighting_text(*weights), "w_gf": weights[0], "w_rc": weights[1],
                     "score": float(scores.min()), "ground_following": best["ground_following"],
                     "ride_comfort": best["ride_comfort"], "penalty": best["penalty"],
                     "run_id": best["run_id"], "call": int(best["call"]),
                     **{name: best[name] for name in design.NAMES},
                     "plausible": best.get("plausible"), "implausible_reasons": best.get("implausible_reasons", ""),
                     "own_best_score": own_score,
                     "own_best_run_id": own_best["run_id"] if own_best is not None else "",
                     "beats_own_runs": bool(scores.min() < own_score)})
    return pd.DataFrame(rows, columns=REWEIGHTED_COLUMNS)


def summary_lines(table: pd.DataFrame) -> list[str]:
    """Where another run's point beats a weighting's own runs."""
    return [f"- {row['weighting']}: the point {row['run_id']} asked at call {row['call']} scores "
            f"{row['score']:.6g} under it, better than its own runs' best {row['own_best_score']:.6g} "
            f"({row['own_best_run_id']})" for _, row in table.iterrows() if row["beats_own_runs"]]
