"""How much of a best's score is luck: each weighting's best of a study ridden on many seeds.

    python bench/holdout.py results/realistic [--seeds 1-400] [--block 20] [--workers N]

For every weighting's best (Table 2), the script scores it on each of --seeds (one seed at a
time, the study's problem otherwise) and prints, as Markdown for docs/reading_results.md:
- the best's score, GF and RC on the study's own seeds and on all of --seeds, and the change;
- the seeds split into blocks of --block: the range of the block means, their relative SD,
  and the rank of the block that is the study's own seeds (1 = the best block);
- the per-seed coefficient of variation of GF and of RC, and the seeds a mean then needs
  for a 5 % standard error ((CV / 0.05)^2).
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

import numpy as np

from orchestrator import design
from orchestrator.problem import format_seed_list, parse_seed_list, weighting_text
from orchestrator.sim import tasks
from orchestrator.study.reading import load_study

TARGET_STANDARD_ERROR = 0.05


def per_seed_scores(study, x, seeds, workers) -> tuple[np.ndarray, np.ndarray]:
    """GF and RC of design x on each seed alone (the study's conditions, its problem)."""
    settings = dataclasses.replace(study.problem.settings, seeds=tuple(seeds))
    with tasks.make_pool(settings, study.directory / "terrain", study.config["study"]["fmu"] or None,
                         workers) as pool:
        points = [pool.submit(tasks.evaluate_in_worker, design.as_vector(x), seeds=(seed,)) for seed in seeds]
        results = [p.result() for p in points]
    return (np.array([r.ground_following for r in results]), np.array([r.ride_comfort for r in results]))


def block_means(values: np.ndarray, block: int) -> np.ndarray:
    usable = len(values) // block * block
    return values[:usable].reshape(-1, block).mean(axis=1)


def report(study, seeds, block, workers) -> list[str]:
    own = tuple(study.problem.settings.seeds)
    lines = [f"Study `{study.name}`, each weighting's best on seeds {format_seed_list(seeds)} (blocks of {block}; "
             f"the study's own seeds {format_seed_list(own)}):", "",
             "| Weighting | Objective | Own seeds | All seeds | Change | Block means | Block SD | Own block's rank "
             "| Per-seed CV | Seeds for 5 % SE |",
             "| --- | --- | ---: | ---: | ---: | --- | ---: | ---: | ---: | ---: |"]
    for weights in study.problem.weightings:
        best = study.bests[(study.bests["w_gf"] == weights[0]) & (study.bests["w_rc"] == weights[1])]
        if best.empty:
            continue
        row = best.iloc[int(np.argmin(best["best_score"].to_numpy(float)))]
        x = [row[n] for n in design.NAMES]
        gf, rc = per_seed_scores(study, x, seeds, workers)
        for name, values in (("GF", gf), ("RC", rc)):
            lines.append(_line(weights, name, values, seeds, own, block))
    return lines


def _line(weights, name, values, seeds, own, block) -> str:
    index = {seed: i for i, seed in enumerate(seeds)}
    own_mean = float(np.mean([values[index[s]] for s in own if s in index]))
    means = block_means(values, block)
    rank = 1 + int(np.sum(means < own_mean)) if own == tuple(seeds[:len(own)]) else math.nan
    cv = float(np.std(values, ddof=1) / np.mean(values))
    return (f"| {weighting_text(*weights)} | {name} | {own_mean:.4g} | {np.mean(values):.4g} | "
            f"{100 * (np.mean(values) / own_mean - 1):+.1f} % | {means.min():.4g} to {means.max():.4g} | "
            f"{100 * np.std(means, ddof=1) / np.mean(means):.1f} % | {rank} of {len(means)} | {cv:.3f} | "
            f"{math.ceil((cv / TARGET_STANDARD_ERROR) ** 2)} |")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", type=Path)
    parser.add_argument("--seeds", default="1-400", help="terrain seeds to ride each best on (default 1-400)")
    parser.add_argument("--block", type=int, default=20, help="seeds per block (default 20)")
    parser.add_argument("--workers", type=int, help="worker processes (default: one per core)")
    args = parser.parse_args(argv)
    study = load_study(args.study)
    print("\n".join(report(study, parse_seed_list(args.seeds), args.block, args.workers)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
