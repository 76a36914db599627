"""One study under solver version 1 and version 2, side by side, as Markdown.

    python bench/solver_versions.py V1_STUDY V2_STUDY [--title "the paper's study"]

Both folders hold the same study (the same config but `[evaluation] solver`), each reported
(`report DIR`). Prints Table 1's scores and ranks under both versions, each weighting's best
(optimizer, score, GF, RC, design), and the ride events a limit judges for each best: as its
own study scored it, and version 1's bests scored again under version 2 on the same seeds
(the same design, counted the new way), so that what moved because of the numerics is told
apart from what moved because the optimizers went elsewhere.
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator import design  # noqa: E402
from orchestrator.problem import weighting_label, weighting_text  # noqa: E402
from orchestrator.sim.evaluator import Evaluator  # noqa: E402
from orchestrator.study.folder import StudyFolder  # noqa: E402

EVENTS = ("rim_strikes", "bottom_outs", "top_outs", "rim_time", "airborne_time")


def table1(folder: StudyFolder) -> pd.DataFrame:
    return pd.read_csv(folder.reports_dir / "table1.csv").set_index("optimizer")


def bests(folder: StudyFolder) -> pd.DataFrame:
    return pd.read_csv(folder.reports_dir / "table2.csv")


def table1_markdown(v1: StudyFolder, v2: StudyFolder, weightings) -> list[str]:
    one, two = table1(v1), table1(v2)
    head = " | ".join(f"{weighting_text(*w)} v1 | v2" for w in weightings)
    lines = [f"| optimizer | mean rank v1 | v2 | {head} |", "|---|---|---|" + "---|---|" * len(weightings)]
    for name in one.index:
        cells = []
        for w in weightings:
            tag = weighting_label(*w)
            cells += [f"{one.loc[name, f'{tag}_score']:.4g} [{one.loc[name, f'{tag}_rank']:g}]",
                      f"{two.loc[name, f'{tag}_score']:.4g} [{two.loc[name, f'{tag}_rank']:g}]"]
        lines.append(f"| {name.upper() if len(name) <= 3 else name.title()} | {one.loc[name, 'mean_rank']:.2f} | "
                     f"{two.loc[name, 'mean_rank']:.2f} | " + " | ".join(cells) + " |")
    return lines


def events_of(evaluator: Evaluator, x, weights=None) -> dict:
    """The means per ride of the events; with weights, the point's score, GF and RC too."""
    point = evaluator.evaluate(x)
    counted = {e: float(np.mean([getattr(r, e) for r in point.rides])) for e in EVENTS}
    if weights is not None:
        counted.update(score=point.score(weights), ground_following=point.ground_following,
                       ride_comfort=point.ride_comfort)
    return counted


def bests_markdown(v1: StudyFolder, v2: StudyFolder, weightings, scratch: Path) -> list[str]:
    one, two = bests(v1), bests(v2)
    settings = v1.problem.settings
    rescorer = Evaluator(dataclasses.replace(settings, solver=dataclasses.replace(
        v2.problem.settings.solver)), scratch)
    own = {1: Evaluator(settings, scratch), 2: Evaluator(v2.problem.settings, scratch)}
    lines = ["| weighting | solver | optimizer | score | GF | RC | design (" + ", ".join(design.NAMES)
             + ") | rim strikes | bottom-outs | top-outs | time on the rim, s | airborne, s |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for w in weightings:
        for version, table in ((1, one), (2, two)):
            row = table[(table["w_gf"] == w[0]) & (table["w_rc"] == w[1])].iloc[0]
            x = np.array([row[n] for n in design.NAMES])
            counted = events_of(own[version], x)
            lines.append(_best_line(w, f"v{version}", row, x, counted))
            if version == 1:
                rescored = events_of(rescorer, x, w)
                lines.append(_best_line(w, "v1's best under v2", {"optimizer": "", **rescored}, x, rescored))
    for evaluator in (rescorer, *own.values()):
        evaluator.close()
    return lines


def _best_line(w, label, row, x, counted) -> str:
    scores = f"{row['optimizer']} | {row['score']:.5g} | {row['ground_following']:.5g} | {row['ride_comfort']:.5g}"
    shown = ", ".join(f"{v:.4g}" for v in x)
    return (f"| {weighting_text(*w)} | {label} | {scores} | {shown} | {counted['rim_strikes']:.2f} | "
            f"{counted['bottom_outs']:.2f} | {counted['top_outs']:.2f} | {counted['rim_time']:.3f} | "
            f"{counted['airborne_time']:.3f} |")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("version1", type=Path)
    parser.add_argument("version2", type=Path)
    parser.add_argument("--title", default="")
    args = parser.parse_args()
    v1, v2 = StudyFolder(args.version1).require(), StudyFolder(args.version2).require()
    assert v1.problem.settings.solver.version == 1 and v2.problem.settings.solver.version == 2, \
        "give the version 1 study first, then the version 2 study"
    weightings = v1.problem.weightings
    with tempfile.TemporaryDirectory() as scratch:
        lines = [f"**{args.title or v1.name}: Table 1** (each cell: the run's best score [its rank])", "",
                 *table1_markdown(v1, v2, weightings), "",
                 "**Each weighting's best**, and the ride events a limit judges (means per ride over the "
                 "study's seeds):", "", *bests_markdown(v1, v2, weightings, Path(scratch))]
    print("\n".join(lines))


if __name__ == "__main__":
    main()
