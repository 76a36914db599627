"""Faults during a study: workers and the main process killed at random moments, Ctrl-C,
two processes on one study, a config edited between runs. The results must be those of
an undisturbed run, row for row, and nothing saved may be lost."""
from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import psutil
import pytest

from helpers import cli as run_cli
from orchestrator.study import config
from orchestrator import problem
from orchestrator.sim import evaluator, outcomes, tasks
from orchestrator.study import results
from orchestrator import design, terrain
from orchestrator.study.runner import Study, StudyLock
from orchestrator.sim.workers import GuardedPool

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "bench"))
from faults import wait_for_rows, workers_of  # noqa: E402  (the long version's helpers)

pytestmark = pytest.mark.slow     # whole studies, sanitizers, valgrind, fuzzing, kill loops, Dask

# Small enough to be quick, long enough (450 calls) for kills to land mid-study.
FAULTS = """
[study]
name = "{name}"
output_dir = "{out}"
budget = 150
sensitivity = false              # the sweeps have tests of their own
optimizers = ["gps", "cma", "pso"]
weightings = [[0.5, 0.5]]
fmu = "{fmu}"

[evaluation]
seeds = [1, 2, 3]
duration = 5.0
"""
CALLS = 3 * 150


def write_config(tmp_path, fmu_path, name):
    path = tmp_path / f"{name}.toml"
    path.write_text(FAULTS.format(name=name, out=tmp_path / "results", fmu=fmu_path))
    return path


def without_reports(args) -> list[str]:
    """A run's arguments: these tests check the CSVs, and test_study.py the reports."""
    return [*map(str, args), *(["--no-report"] if args[0] == "run" else [])]


def cli(*args, timeout=600):
    return run_cli(*without_reports(args), timeout=timeout)


def start(*args):
    """The CLI in its own process group, as a terminal would run it: with Ctrl-C's default
    action even when the tests run in the background (a non-interactive shell starts
    background jobs with SIGINT ignored, and children inherit that)."""
    return subprocess.Popen([sys.executable, "-m", "orchestrator", *without_reports(args), "--no-progress"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                            start_new_session=True, preexec_fn=_default_sigint)


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def is_gone(worker: psutil.Process) -> bool:
    try:
        return worker.status() == psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return True


def comparable(directory):
    """The study's CSVs as text, without the wall-time columns."""
    read = lambda name: pd.read_csv(directory / name, dtype=str, keep_default_na=False)  # noqa: E731
    return [read(name).drop(columns=list(results.WALL_TIME_COLUMNS))
            for name in ("evaluations.csv", "runs.csv")]


def assert_same_results(directory, reference):
    evaluations, runs = comparable(directory)
    assert len(evaluations) == CALLS
    assert evaluations.equals(reference[0])
    assert runs.equals(reference[1])


@pytest.fixture(scope="module")
def undisturbed(fmu_path, tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("faults")
    result = cli("run", "--config", write_config(tmp_path, fmu_path, "whole"), "--workers", "2")
    assert result.returncode == 0, result.stderr
    directory = tmp_path / "results" / "whole"
    return directory, comparable(directory)


def copy_study(undisturbed, tmp_path, name="copy"):
    directory = tmp_path / name
    shutil.copytree(undisturbed[0], directory)
    return directory


# ---- kills ---------------------------------------------------------------------------------

def test_workers_killed_at_random_moments_change_no_row(undisturbed, fmu_path, tmp_path):
    rng = random.Random(7)
    evaluations = tmp_path / "results" / "workers" / "evaluations.csv"
    process = start("run", "--config", write_config(tmp_path, fmu_path, "workers"), "--workers", "2")
    killed = 0
    for threshold in sorted(rng.sample(range(20, CALLS * 2 // 3), 3)):
        if not wait_for_rows(evaluations, threshold, process):
            break
        time.sleep(rng.uniform(0, 0.2))
        workers = workers_of(process)
        if workers:
            rng.choice(workers).kill()
            killed += 1
    _, stderr = process.communicate(timeout=600)
    assert process.returncode == 0, stderr
    assert killed == 3, "every kill must land mid-study"
    assert_same_results(evaluations.parent, undisturbed[1])


def test_main_process_killed_and_resumed_changes_no_row(undisturbed, fmu_path, tmp_path):
    rng = random.Random(11)
    directory = tmp_path / "results" / "main"
    command = ("run", "--config", write_config(tmp_path, fmu_path, "main"), "--workers", "2")
    for threshold in sorted(rng.sample(range(20, CALLS * 3 // 4), 3)):
        process = start(*command)
        assert wait_for_rows(directory / "evaluations.csv", threshold, process), "the kill must land mid-study"
        time.sleep(rng.uniform(0, 0.2))
        process.kill()                  # the main process only: its workers find the pool gone
        process.wait()
        command = ("run", "--resume", directory, "--workers", "2")
    resumed = cli(*command)
    assert resumed.returncode == 0, resumed.stderr
    assert_same_results(directory, undisturbed[1])


@pytest.mark.parametrize("executor", [["--workers", "2"], ["--scheduler", "local:2"]], ids=["pool", "dask"])
def test_ctrl_c_stops_the_workers_and_the_study_resumes(undisturbed, fmu_path, tmp_path, executor):
    directory = tmp_path / "results" / "ctrl_c"
    process = start("run", "--config", write_config(tmp_path, fmu_path, "ctrl_c"), *executor)
    assert wait_for_rows(directory / "evaluations.csv", CALLS // 3, process)
    workers = workers_of(process)
    os.killpg(process.pid, signal.SIGINT)           # Ctrl-C reaches the whole process group
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    assert stderr.strip().splitlines()[-1] == f"interrupted; continue with `run --resume {directory}`"
    assert workers and all(is_gone(w) for w in workers)
    assert 0 < len(results.read_rows(directory / "evaluations.csv", results.EVALUATION_COLUMNS)) < CALLS

    resumed = cli("run", "--resume", directory, "--workers", "2")
    assert resumed.returncode == 0, resumed.stderr
    assert_same_results(directory, undisturbed[1])


def start_worker_crashing_on(point, *worker_args):
    """Pool initializer: a worker whose process dies whenever it is asked to score point."""
    tasks.start_worker(*worker_args)
    evaluator = tasks.worker_evaluator()
    evaluate = evaluator.evaluate

    def crash_on_point(x, **options):
        if np.array_equal(x, point):
            os._exit(11)                # as a segfault in the FMU would
        return evaluate(x, **options)
    evaluator.evaluate = crash_on_point


def test_a_point_that_kills_every_worker_scores_inf_and_the_study_goes_on(fmu_path, tmp_path):
    resolved = config.load(None, {"study.name": "crash", "study.output_dir": str(tmp_path),
                                  "study.budget": 20, "study.optimizers": ["gps"],
                                  "study.weightings": [[0.5, 0.5]], "study.fmu": str(fmu_path),
                                  "evaluation.seeds": [1, 2], "evaluation.duration": 5.0})
    study = Study.create(resolved, tmp_path / "crash")
    start_point = np.array(resolved["study"]["start"])
    terrain.ensure_tables(study.settings.seeds, study.settings.terrain, study.terrain_dir)
    with GuardedPool(2, start_worker_crashing_on,
                     (start_point, study.settings, str(study.terrain_dir), str(fmu_path))) as pool:
        study.execute(pool, progress=False)
    rows = pd.read_csv(study.evaluations_path)
    crashed = rows[(rows[list(design.NAMES)].to_numpy() == start_point).all(axis=1)]
    assert len(rows) == 20 and len(crashed) >= 1
    assert np.isinf(crashed["score"]).all() and crashed["failed"].all()
    assert set(crashed["reason"]) == {"the worker process died 3 times (exit codes 11, 11, 11)"}
    assert np.isfinite(rows["score"]).any()


# ---- one process per study -------------------------------------------------------------------

def test_a_study_run_by_another_process_is_refused_at_once(undisturbed, fmu_path, tmp_path):
    directory = copy_study(undisturbed, tmp_path)
    before = (directory / "evaluations.csv").read_bytes()
    fresh = tmp_path / "results" / "fresh"
    fresh.mkdir(parents=True)
    held = [StudyLock(directory), StudyLock(fresh)]
    try:
        resumed = cli("run", "--resume", directory)
        created = cli("run", "--config", write_config(tmp_path, fmu_path, "fresh"))
    finally:
        for lock in held:
            lock.release()
    for result, where in ((resumed, directory), (created, fresh)):
        assert result.returncode == 2
        assert result.stderr == (f"error: study {where} is being run by another process "
                                 f"(pid {os.getpid()}); wait for it to finish\n")
    assert (directory / "evaluations.csv").read_bytes() == before
    assert not (fresh / "evaluations.csv").exists()


# ---- the saved config ------------------------------------------------------------------------

def test_resume_refuses_an_edited_config_and_names_every_change(undisturbed, tmp_path):
    directory = copy_study(undisturbed, tmp_path)
    saved = {name: (directory / name).read_bytes() for name in ("evaluations.csv", "runs.csv")}
    path = directory / "config.toml"
    path.write_text(path.read_text().replace("seeds = [1, 2, 3]", "seeds = [1, 2, 3, 4]")
                    .replace("m1 = 50.0", "m1 = 60.0").replace("budget = 150", "budget = 100"))
    result = cli("run", "--resume", directory)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and result.stderr.startswith("error: cannot resume")
    for change in ("evaluation.seeds [1, 2, 3] -> [1, 2, 3, 4]", "model.m1 50.0 -> 60.0",
                   "study.budget 150 -> 100", f"`run --config {path} --name NEW`"):
        assert change in result.stderr
    assert {name: (directory / name).read_bytes() for name in saved} == saved


def test_the_fingerprint_ignores_where_and_how_a_study_runs_only():
    paper = config.load(None)
    elsewhere = config.load(None, {"study.name": "other", "study.workers": 2, "evaluation.run_time_limit": 60.0})
    heavier = config.load(None, {"model.m1": 60.0})
    assert config.fingerprint(elsewhere) == config.fingerprint(paper)
    assert config.fingerprint(heavier) != config.fingerprint(paper)
    assert config.differences(paper, heavier) == ["model.m1 50.0 -> 60.0"]


def test_a_study_without_fingerprint_resumes_checked_against_its_rows(undisturbed, tmp_path):
    """A study made before fingerprints were recorded: half its rows, a run-only key edited."""
    directory = copy_study(undisturbed, tmp_path)
    (directory / "fingerprint.json").unlink()
    (directory / "runs.csv").unlink()
    lines = (directory / "evaluations.csv").read_text().splitlines(keepends=True)
    (directory / "evaluations.csv").write_text("".join(lines[:1 + CALLS // 2]))
    path = directory / "config.toml"
    path.write_text(path.read_text().replace("workers = 0", "workers = 2"))
    result = cli("run", "--resume", directory)
    assert result.returncode == 0, result.stderr
    assert_same_results(directory, undisturbed[1])
    assert (directory / "fingerprint.json").is_file()


@pytest.mark.parametrize("edit, problem", [
    (("budget = 150", "budget = 100"), "has 150 calls, more than study.budget = 100"),
    (("seed = 0", "seed = 1"), "has rows with seed = 0, but config.toml gives 1"),
])
def test_a_study_without_fingerprint_refuses_rows_its_config_does_not_fit(undisturbed, tmp_path, edit, problem):
    directory = copy_study(undisturbed, tmp_path)
    (directory / "fingerprint.json").unlink()
    before = (directory / "evaluations.csv").read_bytes()
    path = directory / "config.toml"
    path.write_text(path.read_text().replace(*edit))
    result = cli("run", "--resume", directory)
    assert result.returncode == 2
    assert result.stderr.count("\n") == 1 and problem in result.stderr
    assert (directory / "evaluations.csv").read_bytes() == before


# ---- workers ---------------------------------------------------------------------------------

@pytest.mark.parametrize("flags, config_line, message", [
    (["--workers", "-1"], "", "--workers -1: a study needs at least 1 worker process"),
    (["--workers", "0"], "", "--workers 0: a study needs at least 1 worker process"),
    ([], "workers = -1", "study.workers must be >= 0, got -1"),
])
def test_fewer_than_one_worker_is_a_one_line_error(fmu_path, tmp_path, flags, config_line, message):
    path = write_config(tmp_path, fmu_path, "none")
    path.write_text(path.read_text().replace("[study]\n", f"[study]\n{config_line}\n"))
    result = cli("run", "--config", path, *flags, timeout=120)
    assert result.returncode == 2
    assert result.stderr.startswith("error: ") and result.stderr.count("\n") == 1
    assert message in result.stderr
    assert not (tmp_path / "results").exists()
