"""Studies on a Dask LocalCluster (loopback only): the same results as the local pool,
and nothing lost or counted twice when a worker dies."""
from __future__ import annotations

import os
import signal
import sys
import threading
import time
from contextlib import contextmanager

import pandas as pd
import pytest

from orchestrator.sim import cluster
from orchestrator.study import config
from orchestrator import problem
from orchestrator.sim import evaluator, outcomes, tasks
from orchestrator.study import results
from orchestrator.study.runner import Study

pytestmark = pytest.mark.slow     # whole studies, sanitizers, valgrind, fuzzing, kill loops, Dask


def small_config(tmp_path, fmu_path, name, budget=40):
    return config.load(None, {"study.name": name, "study.output_dir": str(tmp_path), "study.budget": budget,
                              "study.optimizers": ["gps", "pso", "cma"], "study.weightings": [[0.5, 0.5]],
                              "study.fmu": str(fmu_path), "evaluation.seeds": [1, 2],
                              "study.sensitivity": False})


def run_study(resolved, executor_factory):
    study = Study.create(resolved, f"{resolved['study']['output_dir']}/{resolved['study']['name']}")
    with executor_factory(study) as executor:
        study.execute(executor, progress=False)
    return pd.read_csv(study.evaluations_path).drop(columns=list(results.WALL_TIME_COLUMNS)), study


def local_pool(study):
    return tasks.make_pool(study.settings, study.terrain_dir, study.config["study"]["fmu"], 2)


def dask_local(study):
    return cluster.dask_executor("local:2", study.settings, study.terrain_dir, study.config["study"]["fmu"])


@pytest.fixture(scope="module")
def reference(fmu_path, tmp_path_factory):
    rows, _ = run_study(small_config(tmp_path_factory.mktemp("pool"), fmu_path, "pool"), local_pool)
    return rows


def test_dask_study_equals_the_local_pool_row_for_row(reference, fmu_path, tmp_path):
    rows, _ = run_study(small_config(tmp_path, fmu_path, "dask"), dask_local)
    assert len(rows) == 3 * 40
    assert rows.equals(reference)


def test_a_worker_killed_mid_study_loses_nothing(reference, fmu_path, tmp_path):
    resolved = small_config(tmp_path, fmu_path, "killed")
    evaluations = tmp_path / "killed" / "evaluations.csv"
    killed = []

    @contextmanager
    def factory(study):
        with dask_local(study) as executor:
            pids = list(executor.client.run(os.getpid).values())

            def kill_one_worker():
                deadline = time.monotonic() + 60
                while time.monotonic() < deadline:
                    if evaluations.exists() and sum(1 for _ in open(evaluations)) > 30:
                        os.kill(pids[0], signal.SIGKILL)
                        killed.append(pids[0])
                        return
                    time.sleep(0.02)

            threading.Thread(target=kill_one_worker, daemon=True).start()
            yield executor

    rows, _ = run_study(resolved, factory)
    assert killed, "the worker must be killed while the study runs"
    assert not rows.duplicated(["run_id", "call"]).any()
    assert rows.groupby("run_id")["call"].apply(list).map(lambda c: c == list(range(1, 41))).all()
    assert rows.equals(reference)


@pytest.mark.parametrize("text, message", [("local:0", "worker count N >= 1"), ("local:x", "local:N"),
                                           ("http://host:80", "neither local:N nor an address")])
def test_bad_scheduler_names_are_rejected(text, message):
    with pytest.raises(ValueError, match=message):
        cluster.parse_scheduler(text)
    with pytest.raises(config.ConfigError, match="study.scheduler"):
        config.load(None, {"study.scheduler": text})


def test_addresses_are_accepted():
    assert cluster.parse_scheduler("tcp://10.0.0.5:8786") == ("address", "tcp://10.0.0.5:8786")
    assert cluster.parse_scheduler("local:3") == ("local", 3)


def test_without_dask_the_message_says_how_to_install_it(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "distributed", None)       # as if not installed
    with pytest.raises(RuntimeError, match=r"pip install -e '\.\[dask\]'"):
        with cluster.dask_executor("local:2", problem.EvaluationSettings(seeds=(1,)), tmp_path):
            pass
