"""Kill -9 robustness of a study, the long version of tests/test_study_faults.py.

    python bench/faults.py [--kills 10] [--budget 100] [--seed 1]

Runs a study (the paper's 7 optimizers x 3 weightings, budget calls each, terrain seeds
1-5) three times on 2 workers and compares each with the first, row for row (every column
of evaluations.csv but wall_time):

1. undisturbed;
2. with a worker SIGKILLed at `--kills` random moments (the pool reruns its point);
3. with the main process SIGKILLed at `--kills` random moments, each time resumed with
   `run --resume` (at the end resumed to completion).

Prints, per run, its wall time, how many kills landed mid-study and how many rows differ
from the undisturbed run (the target is 0).
"""
from __future__ import annotations

import argparse
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pandas as pd
import psutil

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator.study import results  # noqa: E402

CONFIG = """
[study]
name = "{name}"
output_dir = "{out}"
budget = {budget}

[evaluation]
seeds = [1, 2, 3, 4, 5]
"""
WEIGHTINGS, OPTIMIZERS = 3, 7


def cli(*args) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "orchestrator", *map(str, args), "--workers", "2",
                             "--no-progress"], cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True, start_new_session=True)


def finish(process: subprocess.Popen) -> None:
    _, stderr = process.communicate()
    if process.returncode != 0:
        raise SystemExit(f"the study failed: {stderr.strip()}")


def stop(process: subprocess.Popen) -> None:
    """Leave no study of ours running when the bench stops early (its own process group)."""
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()


def rows_written(path: Path) -> int:
    return sum(1 for _ in open(path)) - 1 if path.exists() else 0


def wait_for_rows(path: Path, count: int, process: subprocess.Popen) -> bool:
    """Until the file has count rows; False if the process ended first."""
    while rows_written(path) < count:
        if process.poll() is not None:
            return False
        time.sleep(0.02)
    return process.poll() is None


def workers_of(process: subprocess.Popen) -> list[psutil.Process]:
    """The study's live worker processes (not the resource tracker, not a killed one)."""
    workers = []
    for child in psutil.Process(process.pid).children():
        try:
            if "spawn_main" in " ".join(child.cmdline()):
                workers.append(child)
        except psutil.Error:             # gone, or a zombie not yet reaped
            pass
    return workers


def moments(rng: random.Random, kills: int, calls: int) -> list[int]:
    """Row counts at which to kill, spread over the study (then a random delay each)."""
    return sorted(rng.sample(range(calls // 50, calls * 9 // 10), kills))


def undisturbed(config: Path) -> None:
    finish(cli("run", "--config", config))


def kill_workers(config: Path, directory: Path, rng: random.Random, kills: int, calls: int) -> int:
    process, landed = cli("run", "--config", config), 0
    try:
        for count in moments(rng, kills, calls):
            if not wait_for_rows(directory / "evaluations.csv", count, process):
                break
            time.sleep(rng.uniform(0, 0.3))
            workers = workers_of(process)
            if workers and process.poll() is None:
                rng.choice(workers).kill()
                landed += 1
        finish(process)
    finally:
        stop(process)
    return landed


def kill_main(config: Path, directory: Path, rng: random.Random, kills: int, calls: int) -> int:
    command, landed = ("run", "--config", config), 0
    for count in moments(rng, kills, calls):
        process = cli(*command)
        try:
            if not wait_for_rows(directory / "evaluations.csv", count, process):
                finish(process)
                return landed
            time.sleep(rng.uniform(0, 0.3))
            if process.poll() is None:
                process.kill()              # the main process only: its workers find the pool gone
                landed += 1
            process.wait()
        finally:
            stop(process)
        command = ("run", "--resume", directory)
    finish(cli(*command))
    return landed


def rows_differing(directory: Path, reference: Path) -> int:
    """Rows of evaluations.csv that differ as text (wall_time aside), counting missing or extra ones."""
    read = lambda d: pd.read_csv(d / "evaluations.csv", dtype=str, keep_default_na=False).drop(  # noqa: E731
        columns=list(results.WALL_TIME_COLUMNS))
    a, b = read(directory), read(reference)
    common = min(len(a), len(b))
    differing = (a.iloc[:common].to_numpy() != b.iloc[:common].to_numpy()).any(axis=1).sum()
    return int(differing) + abs(len(a) - len(b))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kills", type=int, default=10, help="kills per disturbed run (default 10)")
    parser.add_argument("--budget", type=int, default=100, help="calls per optimizer run (default 100)")
    parser.add_argument("--seed", type=int, default=1, help="seed of the kill moments")
    args = parser.parse_args()
    rng = random.Random(args.seed)
    calls = args.budget * WEIGHTINGS * OPTIMIZERS
    with tempfile.TemporaryDirectory() as scratch:
        out = Path(scratch)

        def config(name: str) -> Path:
            path = out / f"{name}.toml"
            path.write_text(CONFIG.format(name=name, out=out, budget=args.budget))
            return path

        print(f"study: {OPTIMIZERS} optimizers x {WEIGHTINGS} weightings x {args.budget} calls = {calls} rows, "
              f"5 terrain seeds, 2 workers")
        for name, disturb in (("undisturbed", None), ("worker_kills", kill_workers), ("main_kills", kill_main)):
            started = time.perf_counter()
            landed = disturb(config(name), out / name, rng, args.kills, calls) if disturb else undisturbed(config(name))
            wall = time.perf_counter() - started
            differing = rows_differing(out / name, out / "undisturbed")
            kills = f"{landed}/{args.kills} kills landed mid-study, " if disturb else ""
            print(f"{name:<12} {wall:6.1f} s wall (study and report), {kills}"
                  f"{differing} of {calls} rows differ from the undisturbed run")


if __name__ == "__main__":
    main()
