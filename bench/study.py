"""The paper's study, timed under solver version 1 and version 2 side by side.

    python bench/study.py [--budget 640] [--sample 100] [--speedup-budget 100]

1. The full default study (7 optimizers x 3 weightings x budget calls, 20 seeds) on two
   workers, once per solver version at its default tolerance: the study part's wall time
   (no reports, no sensitivity sweeps), calls and simulated points per second, the share of
   the wall time the workers spent simulating, and the integrator's step attempts per ride
   (accepted and rejected steps, measured on a sample of the study's own simulated points).
   Then the ratio of the two times, and the time `report` takes on version 2's study.
2. With --speedup-budget N > 0: version 2's study with that budget on one worker and on two,
   side by side: the speed-up from the second core.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator import design  # noqa: E402
from orchestrator.problem import SOLVER_VERSIONS  # noqa: E402
from orchestrator.sim import evaluator, tasks  # noqa: E402
from orchestrator.study import config  # noqa: E402
from orchestrator.study.runner import Study  # noqa: E402


def run_study(directory: Path, budget: int, workers: int, version: int) -> dict:
    """The paper's study with the given budget and solver version on a local pool."""
    resolved = config.load(None, {"study.budget": budget, "study.sensitivity": False, "evaluation.solver": version})
    study = Study.create(resolved, directory)
    started = time.perf_counter()
    with tasks.make_pool(study.settings, study.terrain_dir, None, workers) as executor:
        executor_ready = time.perf_counter()
        runs = study.execute(executor, progress=False)
    wall = time.perf_counter() - started
    study.close()
    return {"wall": wall, "startup": executor_ready - started, "calls": sum(r["calls"] for r in runs),
            "simulated": sum(r["simulated_points"] for r in runs), "busy": sum(r["wall_time"] for r in runs),
            "workers": workers, "directory": directory, "settings": study.settings}


def attempts_per_ride(result: dict, sample: int, seed: int = 0) -> float:
    """The mean integrator attempts (steps + rejections) per ride over a random sample of the
    study's simulated points, scored again in this process."""
    rows = pd.read_csv(result["directory"] / "evaluations.csv")
    simulated = rows[~rows["cached"] & ~rows["failed"]].drop_duplicates(list(design.NAMES))
    chosen = simulated.sample(min(sample, len(simulated)), random_state=seed)
    scorer = evaluator.Evaluator(result["settings"], result["directory"] / "terrain")
    attempts, rides = 0, 0
    for x in chosen[list(design.NAMES)].to_numpy():
        point = scorer.evaluate(x)
        attempts += sum(r.steps + r.rejected for r in point.rides)
        rides += len(point.rides)
    scorer.close()
    return attempts / rides


def report_seconds(directory: Path) -> float:
    started = time.perf_counter()
    subprocess.run([sys.executable, "-m", "orchestrator", "report", str(directory)], check=True,
                   capture_output=True, cwd=ROOT)
    return time.perf_counter() - started


def describe(label: str, r: dict) -> str:
    efficiency = r["busy"] / (r["wall"] * r["workers"])
    return (f"{label}: {r['wall']:7.1f} s wall ({r['startup']:.1f} s starting workers), {r['calls']} calls, "
            f"{r['simulated']} simulated points, {r['simulated'] / r['wall']:6.1f} points/s, "
            f"workers busy {efficiency:.0%} of the wall time")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=640)
    parser.add_argument("--sample", type=int, default=100, help="simulated points sampled for the attempts per ride")
    parser.add_argument("--speedup-budget", type=int, default=0, help="also time 1 and 2 workers at this budget")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        full = {v: run_study(scratch / f"v{v}", args.budget, 2, v) for v in SOLVER_VERSIONS}
        for v, result in full.items():
            result["attempts"] = attempts_per_ride(result, args.sample)
        reports = report_seconds(full[2]["directory"])
        if args.speedup_budget:
            one = run_study(scratch / "one", args.speedup_budget, 1, 2)
            two = run_study(scratch / "two", args.speedup_budget, 2, 2)
    for v, result in full.items():
        tolerance = result["settings"].solver.rtol
        print(describe(f"solver {v} (rtol {tolerance:g}), budget {args.budget}, 2 workers", result))
        print(f"  step attempts per ride {result['attempts']:.0f} (sample of {args.sample} simulated points), "
              f"{1e3 * result['busy'] / result['simulated']:.1f} ms of simulation per simulated point")
    ratio = full[1]["wall"] / full[2]["wall"]
    print(f"study time, solver 1 / solver 2: {ratio:.2f}x ({full[1]['wall']:.1f} s vs {full[2]['wall']:.1f} s); "
          f"attempts per ride {full[1]['attempts'] / full[2]['attempts']:.2f}x")
    print(f"solver 2 under 120 s: {'yes' if full[2]['wall'] < 120 else 'NO'} ({full[2]['wall']:.1f} s)")
    print(f"report of solver 2's study: {reports:.1f} s, {reports / full[2]['wall']:.0%} of its study time "
          f"(goal <= 25 %)")
    if args.speedup_budget:
        print(describe(f"solver 2, budget {args.speedup_budget}, 1 worker ", one))
        print(describe(f"solver 2, budget {args.speedup_budget}, 2 workers", two))
        print(f"speed-up from 1 to 2 workers: {one['wall'] / two['wall']:.2f}x (target >= 1.7x)")


if __name__ == "__main__":
    main()
