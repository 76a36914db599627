"""Each weighting's best scored on holdout seeds: terrain seeds no run rode.

An optimizer that keeps the best of many designs on a study's seeds keeps the design that is
luckiest on them, so a best's own score is biased low. Scored once more on as many seeds that
no run saw (`[study] holdout_seeds`), the change says how much of the score came from the
seeds. The holdout rides go to no optimizer and to neither evaluations.csv nor runs.csv:
they are rows of holdout.csv, one per weighting's best, written when the study ends (a
resumed study scores only the rows it lacks).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import design
from ..problem import TuningProblem, format_seed_list
from . import results

HOLDOUT_FILE = "holdout.csv"
HOLDOUT_COLUMNS = ("w_gf", "w_rc", *design.NAMES, "holdout_seeds", "score", "ground_following",
                   "ride_comfort", "penalty", "failed", "reason")


def path_of(study_dir: str | Path) -> Path:
    return Path(study_dir) / HOLDOUT_FILE


def read(study_dir: str | Path) -> list[dict]:
    """The rows of a study's holdout.csv ([] when it has none)."""
    return results.read_rows(path_of(study_dir), HOLDOUT_COLUMNS)


def _matches(row: dict, weights, x, seeds_text: str) -> bool:
    return ((row["w_gf"], row["w_rc"]) == tuple(weights) and row["holdout_seeds"] == seeds_text
            and all(row[n] == v for n, v in zip(design.NAMES, x)))


def score_bests(study_dir: str | Path, bests: dict[tuple, np.ndarray], problem: TuningProblem, score) -> list[dict]:
    """holdout.csv for the bests (weights -> design) on problem.holdout_seeds: the rows already
    there for the same best and seeds are kept, the others scored with score(points) (a list of
    PointResults, ridden on the holdout seeds) and the file rewritten whole."""
    seeds = problem.holdout_seeds
    if not seeds or not bests:
        return []
    ridden = sorted(set(seeds) & set(problem.settings.seeds))
    if ridden:      # only a hand-edited config.toml gets here: a new config refuses it
        raise ValueError(f"[study] holdout_seeds {format_seed_list(ridden)} are seeds the study rides: edit "
                         f"holdout_seeds in the study's config.toml and resume (the rows are kept)")
    seeds_text = format_seed_list(seeds)
    saved = read(study_dir)
    kept = {w: next((r for r in saved if _matches(r, w, x, seeds_text)), None) for w, x in bests.items()}
    lacking = [w for w, row in kept.items() if row is None]
    for weights, point in zip(lacking, score([bests[w] for w in lacking])):
        kept[weights] = _row(weights, point, seeds_text)
    rows = [kept[w] for w in bests]
    results.write_rows(path_of(study_dir), HOLDOUT_COLUMNS, rows)
    return rows


def _row(weights, point, seeds_text: str) -> dict:
    return {"w_gf": weights[0], "w_rc": weights[1], **dict(zip(design.NAMES, map(float, point.x))),
            "holdout_seeds": seeds_text, "score": point.score(weights),
            "ground_following": point.ground_following, "ride_comfort": point.ride_comfort,
            "penalty": point.penalty, "failed": point.failed, "reason": point.reason}
