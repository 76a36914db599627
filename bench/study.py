"""The paper's study, timed: total wall time, throughput, and parallel efficiency.

    python bench/study.py [--budget 640] [--speedup-budget 100]

1. The full default study (7 optimizers x 3 weightings x budget calls, 20 seeds) on two
   workers: wall time, calls and simulated points per second, and the share of the wall
   time the workers spent simulating (parallel efficiency).
2. The same study with a smaller budget on one worker and on two, side by side: the
   speed-up from the second core.
3. The scoring bench's per-point time of the default design, for scale.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator.study import config  # noqa: E402
from orchestrator import problem  # noqa: E402
from orchestrator.sim import evaluator, outcomes, tasks  # noqa: E402
from orchestrator import design  # noqa: E402
from orchestrator.study.runner import Study  # noqa: E402


def local_pool(workers: int):
    """An executor factory: the study's local pool of that many workers."""
    return lambda study: tasks.make_pool(study.settings, study.terrain_dir, None, workers)


def run_study(directory: Path, budget: int, workers: int, executor_factory=None) -> dict:
    """The paper's study with the given budget on executor_factory(study) (default: the local pool)."""
    study = Study.create(config.load(None, {"study.budget": budget}), directory)
    started = time.perf_counter()
    with (executor_factory or local_pool(workers))(study) as executor:
        executor_ready = time.perf_counter()
        runs = study.execute(executor, progress=False)
    wall = time.perf_counter() - started
    return {"wall": wall, "startup": executor_ready - started, "calls": sum(r["calls"] for r in runs),
            "simulated": sum(r["simulated_points"] for r in runs),
            "busy": sum(r["wall_time"] for r in runs), "workers": workers}


def per_point_time(directory: Path, repeats: int = 10) -> float:
    evaluator = evaluator.Evaluator(problem.EvaluationSettings(), directory)
    evaluator.evaluate(design.DEFAULT)
    started = time.perf_counter()
    for _ in range(repeats):
        evaluator.evaluate(design.DEFAULT)
    evaluator.close()
    return (time.perf_counter() - started) / repeats


def describe(label: str, r: dict) -> str:
    efficiency = r["busy"] / (r["wall"] * r["workers"])
    return (f"{label}: {r['wall']:7.1f} s wall ({r['startup']:.1f} s starting workers), {r['calls']} calls, "
            f"{r['simulated']} simulated points, {r['calls'] / r['wall']:7.1f} calls/s, "
            f"{r['simulated'] / r['wall']:6.1f} points/s, workers busy {efficiency:.0%} of the wall time")


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=640)
    parser.add_argument("--speedup-budget", type=int, default=100)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        point = per_point_time(scratch / "terrain")
        full = run_study(scratch / "full", args.budget, 2)
        one = run_study(scratch / "one", args.speedup_budget, 1)
        two = run_study(scratch / "two", args.speedup_budget, 2)
    print(f"scoring one default point in-process: {1e3 * point:.1f} ms")
    print(describe(f"full study, budget {args.budget}, 2 workers", full))
    print(f"  mean simulation time per simulated point {1e3 * full['busy'] / full['simulated']:.1f} ms "
          f"({full['busy'] / full['simulated'] / point:.2f}x the default point)")
    print(describe(f"budget {args.speedup_budget}, 1 worker ", one))
    print(describe(f"budget {args.speedup_budget}, 2 workers", two))
    print(f"speed-up from 1 to 2 workers: {one['wall'] / two['wall']:.2f}x (target >= 1.7x)")
    print(f"full study under 5 minutes: {'yes' if full['wall'] < 300 else 'NO'} ({full['wall'] / 60:.1f} min)")


if __name__ == "__main__":
    main()
