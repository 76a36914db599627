"""The study end to end from the command line: files, resume after SIGKILL, determinism."""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from helpers import cli
from orchestrator.study import results
from orchestrator import design

pytestmark = pytest.mark.slow     # whole studies, sanitizers, valgrind, fuzzing, kill loops, Dask

SMALL = """
[study]
name = "{name}"
output_dir = "{out}"
budget = {budget}
sensitivity = false              # the sweeps have tests of their own
optimizers = ["gps", "cma"]
weightings = [[0.5, 0.5]]
fmu = "{fmu}"

[evaluation]
seeds = [1, 2]
"""


def write_config(tmp_path, fmu_path, name="small", budget=30, out=None, preset="paper"):
    path = tmp_path / f"{name}.toml"
    path.write_text(SMALL.format(name=name, out=out or tmp_path / "results", budget=budget, fmu=fmu_path)
                    + f'\n[optimizers]\nhyperparameters = "{preset}"\n')
    return path


def comparable(path):
    """evaluations.csv without its wall-time column."""
    return pd.read_csv(path).drop(columns=list(results.WALL_TIME_COLUMNS))


@pytest.fixture(scope="module")
def small_study(fmu_path, tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("study")
    result = cli("run", "--config", write_config(tmp_path, fmu_path), "--workers", "2")
    assert result.returncode == 0, result.stderr
    return tmp_path / "results" / "small", result


def test_small_study_writes_consistent_files(small_study):
    directory, result = small_study
    evaluations = pd.read_csv(directory / "evaluations.csv")
    runs = pd.read_csv(directory / "runs.csv")
    assert list(evaluations.columns) == list(results.EVALUATION_COLUMNS)
    assert list(runs.columns) == list(results.RUN_COLUMNS)
    assert len(evaluations) == 2 * 30 and set(runs["run_id"]) == {"gps_w0.5-0.5_t0", "cma_w0.5-0.5_t0"}
    for run_id, rows in evaluations.groupby("run_id"):
        assert rows["call"].tolist() == list(range(1, 31))
        run = runs.set_index("run_id").loc[run_id]
        assert run["best_score"] == rows["score"].min()
        assert run["calls"] == 30
        best = rows.loc[rows["score"].idxmin()]
        assert [run[n] for n in design.NAMES] == [best[n] for n in design.NAMES]
        assert run["distinct_points"] == len(rows[list(design.NAMES)].drop_duplicates())
    # The score column is the weighted objective plus the penalty.
    finite = evaluations[np.isfinite(evaluations["score"])]
    assert np.allclose(finite["score"], 0.5 * finite["ground_following"] + 0.5 * finite["ride_comfort"]
                       + finite["penalty"], rtol=1e-12)
    assert (directory / "config.toml").is_file()
    assert len(list((directory / "terrain").rglob("seed_*.csv"))) == 2 + 2   # its seeds' and its holdout's
    assert list((directory / "traces").glob("best_w0.5-0.5_seed1.csv"))


def test_study_writes_the_telemetry_of_each_weightings_best(small_study):
    directory, _ = small_study
    sheet = directory / "telemetry" / "best_w0.5-0.5"
    zones = pd.read_csv(sheet / "telemetry.csv")
    assert zones["zone"].tolist() == ["HSC", "LSC", "LSR", "HSR"]
    assert zones["time_percent"].sum() == pytest.approx(100)
    summary = pd.read_csv(sheet / "telemetry_summary.csv").set_index("quantity")
    trace = pd.read_csv(directory / "traces" / "best_w0.5-0.5_seed1.csv")
    assert summary.loc["sag", "value"] == pytest.approx(-100 * trace["x1"].iloc[0])  # starts at rest
    assert (sheet / "telemetry.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_reports_agree_with_the_evaluations(small_study):
    directory, result = small_study
    table1 = pd.read_csv(directory / "reports" / "table1.csv")
    evaluations = pd.read_csv(directory / "evaluations.csv")
    assert (directory / "reports" / "table1.md").is_file() and (directory / "reports" / "table2.md").is_file()
    assert list((directory / "reports").glob("*.png"))
    numbers = table1.select_dtypes("number").to_numpy().ravel()
    assert np.isclose(numbers, evaluations["score"].min(), rtol=1e-9).any()
    table2 = pd.read_csv(directory / "reports" / "table2.csv")
    best = evaluations.loc[evaluations["score"].idxmin()]
    assert table2.iloc[0]["k1"] == pytest.approx(best["k1"])


def test_report_regenerates_from_the_csvs(small_study, tmp_path):
    directory, _ = small_study
    (directory / "reports" / "table1.md").unlink()
    result = cli("report", directory)
    assert result.returncode == 0, result.stderr
    assert (directory / "reports" / "table1.md").is_file()


def test_existing_study_is_not_overwritten(small_study, fmu_path):
    directory, _ = small_study
    result = cli("run", "--config", directory.parent.parent / "small.toml")
    assert result.returncode != 0
    assert "already holds a study" in result.stderr and "--resume" in result.stderr


def test_one_and_two_workers_give_identical_results(small_study, fmu_path, tmp_path):
    """Also run from another working directory with a relative output folder."""
    directory, _ = small_study
    result = cli("run", "--config", write_config(tmp_path, fmu_path, name="one", out="results"),
                 "--workers", "1", "--no-report", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert comparable(tmp_path / "results" / "one" / "evaluations.csv").equals(
        comparable(directory / "evaluations.csv"))


@pytest.mark.parametrize("preset", ["paper", "tuned"])
def test_killed_study_resumes_to_the_same_results(fmu_path, tmp_path, preset):
    config = write_config(tmp_path, fmu_path, name="killed", budget=80, preset=preset)
    reference = cli("run", "--config", write_config(tmp_path, fmu_path, name="whole", budget=80, preset=preset),
                    "--no-report")
    assert reference.returncode == 0, reference.stderr

    evaluations = tmp_path / "results" / "killed" / "evaluations.csv"
    process = subprocess.Popen([sys.executable, "-m", "orchestrator", "run", "--config", str(config), "--no-report"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if evaluations.exists() and sum(1 for _ in open(evaluations)) > 40:
            break
        time.sleep(0.05)
    os.killpg(process.pid, signal.SIGKILL)          # the study and its workers, mid-study
    process.wait()
    written = sum(1 for _ in open(evaluations)) - 1
    assert 0 < written < 160, "the kill must land mid-study"

    resumed = cli("run", "--resume", tmp_path / "results" / "killed", "--no-report")
    assert resumed.returncode == 0, resumed.stderr
    assert comparable(evaluations).equals(comparable(tmp_path / "results" / "whole" / "evaluations.csv"))


def test_a_study_recorded_before_a_key_existed_resumes(small_study, tmp_path):
    """A key the program gained since (here the preset and CMA-ES's constants) is absent from
    an older study's record; with its default it changes nothing, so the study resumes. A
    value changed since is still refused."""
    import json
    import shutil

    from orchestrator.study import config as study_config
    directory = tmp_path / "older"
    shutil.copytree(small_study[0], directory)
    record = json.loads((directory / "fingerprint.json").read_text())
    del record["config"]["optimizers"]["hyperparameters"], record["config"]["optimizers"]["cma"]["constants"]
    record["fingerprint"] = study_config.fingerprint(record["config"])      # as the older program hashed it
    (directory / "fingerprint.json").write_text(json.dumps(record))
    toml = (directory / "config.toml").read_text()
    (directory / "config.toml").write_text(toml.replace('hyperparameters = "paper"\n', "")
                                           .replace('constants = "book"\n', ""))
    resumed = cli("run", "--resume", directory, "--no-progress")
    assert resumed.returncode == 0, resumed.stderr

    (directory / "config.toml").write_text(toml.replace("sigma = 0.8", "sigma = 0.5"))
    refused = cli("run", "--resume", directory, "--no-progress")
    assert refused.returncode != 0 and "optimizers.cma.sigma 0.8 -> 0.5" in refused.stderr


def test_tuned_study_with_the_realistic_bounds(fmu_path, tmp_path):
    """The tuned preset maps the realistic config's bounded k2 to [0, 1]; the run's points stay
    in design units and its start is the config's."""
    config = tmp_path / "realistic-tuned.toml"
    text = (pathlib.Path(__file__).parents[1] / "configs" / "realistic.toml").read_text()
    config.write_text(text + '\n[evaluation]\nseeds = [1, 2]\n\n[optimizers]\nhyperparameters = "tuned"\n')
    result = cli("run", "--config", config, "--budget", "40", "--name", "rt", "--out", tmp_path / "results",
                 "--no-progress", "--no-report", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    evaluations = pd.read_csv(tmp_path / "results" / "rt" / "evaluations.csv")
    assert len(evaluations) == 7 * 3 * 40
    first = evaluations[(evaluations["call"] == 1) & (evaluations["optimizer"] != "cma")]   # CMA samples first
    assert len(first) == 6 * 3 and np.allclose(first[list(design.NAMES)].to_numpy(), [8.0, 60.0, 1.0, 1.0, 1.0, 1.0, 2.0, -2.0])
    # GPS's first probe moves k2 by a fifth of its box [46, 131]: 17 kN/m
    gps = evaluations[evaluations["run_id"] == "gps_w0.5-0.5_t0"].sort_values("call")
    assert gps["k2"].round(9).isin([43.0, 77.0]).any()
    assert not evaluations.duplicated(["run_id", *design.NAMES]).any()   # known points are never called
    assert not (tmp_path / "results" / "rt" / "reports" / "table1.md").exists()   # --no-report: a later `report`


@pytest.mark.parametrize("text, message", [
    ("[study]\nbudgett = 5\n", "unknown key 'study.budgett'"),
    ("[study]\nbudget = 'many'\n", "study.budget must be an integer"),
    ("[study]\nweightings = [[1.0, -0.5]]\n", "study.weightings[0][1] must be >= 0"),
])
def test_config_errors_stop_the_run_before_anything_runs(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    result = cli("run", "--config", path, "--out", tmp_path / "results")
    assert result.returncode != 0
    assert message in result.stderr
    assert not (tmp_path / "results").exists()
