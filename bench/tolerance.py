"""Convergence study behind the default integrator tolerance.

Scores several designs (the default, stiff, soft, lightly damped, and the paper's three
optima) at a range of relative tolerances against a tight-tolerance reference, and
reports the cheapest tolerance whose ground following and ride comfort are all within
0.1 % of the reference.

    python bench/tolerance.py [--markdown docs/tolerance.md]
"""
from __future__ import annotations

import argparse
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator import design  # noqa: E402
from orchestrator.problem import EvaluationSettings, SolverSettings  # noqa: E402
from orchestrator.sim.evaluator import Evaluator  # noqa: E402

DESIGNS = {
    "default": "",
    "stiff": "k1=12,k2=80,b_RH=2,b_RL=2,b_CL=2,b_CH=2",
    "soft": "k1=3,k2=10,b_RH=0.4,b_RL=0.4,b_CL=0.4,b_CH=0.4",
    "light damping": "b_RH=0.25,b_RL=0.25,b_CL=0.25,b_CH=0.25",
    "paper CCD [1,0]": "9.3482,52448.7,0.929493,1.3534,1.29536,1.18824,2.22229,-0.629508",
    "paper CMA [.5,.5]": "4.39099,26.2983,0.419942,0.236607,0.713198,0.639914,2.73297,-5.30933",
    "paper GPS [0,1]": "3.55062,27.4778,0.51524,0.203226,0.677425,0.286786,1.99681,-5.00467",
}
TOLERANCES = (1e-3, 3e-4, 1e-4, 3e-5, 1e-5)
REFERENCE = SolverSettings(rtol=1e-9, abs_tol=1e-10)
LIMIT = 1e-3


def score(evaluator, x):
    started = time.perf_counter()
    point = evaluator.evaluate(x)
    return point, time.perf_counter() - started


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--markdown", type=Path, help="also write the table as Markdown here")
    args = parser.parse_args()
    base = EvaluationSettings()
    rows, worst = [], {}
    with tempfile.TemporaryDirectory() as scratch:
        def evaluator(solver):
            return Evaluator(dataclasses.replace(base, solver=solver), scratch)
        reference = evaluator(REFERENCE)
        candidates = {tol: evaluator(dataclasses.replace(base.solver, rtol=tol)) for tol in TOLERANCES}
        for name, text in DESIGNS.items():
            x = design.parse(text)
            ref, _ = score(reference, x)
            for tol, ev in candidates.items():
                point, seconds = score(ev, x)
                gf_error = abs(point.ground_following / ref.ground_following - 1)
                rc_error = abs(point.ride_comfort / ref.ride_comfort - 1)
                worst[tol] = max(worst.get(tol, 0.0), gf_error, rc_error)
                rows.append((name, tol, ref.ground_following, ref.ride_comfort, gf_error, rc_error,
                             point.steps, 1e3 * seconds))
                print(f"{name:18s} rtol {tol:7.0e}  GF err {gf_error:8.1e}  RC err {rc_error:8.1e}  "
                      f"steps {point.steps:7d}  {1e3 * seconds:8.1f} ms", flush=True)
    passing = [tol for tol in TOLERANCES if worst[tol] <= LIMIT]
    choice = max(passing) if passing else None
    summary = (f"Cheapest tolerance with every score within {LIMIT:.1%} of the reference "
               f"(rtol {REFERENCE.rtol:g}, abs_tol {REFERENCE.abs_tol:g}): "
               f"{'rtol %g' % choice if choice else 'none of those tried'}; worst error per tolerance: "
               + ", ".join(f"{tol:g}: {err:.1e}" for tol, err in worst.items()))
    print(summary)
    if args.markdown:
        lines = ["| design | rtol | GF (reference) | RC (reference) | GF rel. error | RC rel. error | "
                 "steps / point | ms / point |", "|---|---|---|---|---|---|---|---|"]
        lines += [f"| {n} | {t:g} | {g:.5g} | {r:.5g} | {ge:.1e} | {re:.1e} | {s} | {ms:.1f} |"
                  for n, t, g, r, ge, re, s, ms in rows]
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text("\n".join(lines) + "\n\n" + summary + "\n")


if __name__ == "__main__":
    main()
