"""Dask against the local pool, side by side: study throughput and per-task overhead.

    python bench/cluster.py [--budget 100] [--tasks 2000]

1. The same study (7 optimizers x 3 weightings x budget calls, 20 seeds) on the local
   pool of 2 workers and on a 2-worker Dask LocalCluster: wall time and points per second.
2. The cost per task of each executor alone: many empty tasks, submitted at once.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator.sim import cluster  # noqa: E402
from orchestrator import problem  # noqa: E402
from orchestrator.sim import evaluator, outcomes, tasks  # noqa: E402

sys.path.insert(0, str(ROOT / "bench"))
from study import local_pool, run_study  # noqa: E402


def empty_task(x):
    return x


def per_task_cost(executor, tasks: int) -> float:
    executor.submit(empty_task, 0).result()                      # warm
    started = time.perf_counter()
    futures = [executor.submit(empty_task, k) for k in range(tasks)]
    for future in futures:
        future.result()
    return (time.perf_counter() - started) / tasks


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--budget", type=int, default=100)
    parser.add_argument("--tasks", type=int, default=2000)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        dask = lambda s: cluster.dask_executor("local:2", s.settings, s.terrain_dir)  # noqa: E731
        local = run_study(scratch / "pool", args.budget, 2, local_pool(2))
        remote = run_study(scratch / "dask", args.budget, 2, dask)
        settings = problem.EvaluationSettings(seeds=(1,))
        with tasks.make_pool(settings, scratch / "t", None, 2) as executor:
            pool_cost = per_task_cost(executor, args.tasks)
        with cluster.dask_executor("local:2", settings, scratch / "t") as executor:
            dask_cost = per_task_cost(executor, args.tasks)
    for r in (local, remote):           # the study itself, as before: without starting the executor
        r["wall"] -= r["startup"]
    point = local["wall"] * 2 / local["simulated"]
    print(f"study, budget {args.budget}, {local['simulated']} simulated points, 2 workers each:")
    print(f"  local pool         {local['wall']:6.1f} s  {local['simulated'] / local['wall']:6.1f} points/s")
    print(f"  Dask LocalCluster  {remote['wall']:6.1f} s  {remote['simulated'] / remote['wall']:6.1f} points/s"
          f"  ({remote['wall'] / local['wall']:.2f}x the local pool's time)")
    print(f"cost per empty task, {args.tasks} submitted at once: local pool {1e3 * pool_cost:.3f} ms, "
          f"Dask {1e3 * dask_cost:.3f} ms")
    print(f"Dask's per-task cost is {dask_cost / point:.1%} of a point's simulation ({1e3 * point:.0f} ms "
          f"per point per worker)")


if __name__ == "__main__":
    main()
