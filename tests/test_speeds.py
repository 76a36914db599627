"""Speed as a study dimension: [evaluation] speeds rides every seed at every speed; without
it everything scores and is written exactly as at the terrain's own speed alone."""
from __future__ import annotations

import itertools
import math
import shutil
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from compare_helpers import run_compare
from helpers import cli
from orchestrator.analysis import compare
from orchestrator.reports import comparison
from orchestrator.study import config
from orchestrator.study import results
from orchestrator.analysis import simulate
from orchestrator.problem import TuningProblem
from orchestrator.reports import simulation
from orchestrator import design
from orchestrator.problem import EvaluationSettings, SolverSettings
from orchestrator.sim.evaluator import Evaluator

STORED_PAPER_ROWS = Path(__file__).parent / "data" / "paper_study_sample.csv"
STORED_COLUMNS = tuple(c for c in results.EVALUATION_COLUMNS if c not in results.PLAUSIBILITY_COLUMNS)
SEEDS, SPEEDS = (1, 2, 3), (3.0, 5.0)
SPEED_COLUMNS = ["ground_following_3mps", "ride_comfort_3mps", "ground_following_5mps", "ride_comfort_5mps"]
TAGS = ("3mps", "5mps")

STUDY = """
[study]
name = "{name}"
output_dir = "{out}"
budget = 12
sensitivity = false
optimizers = ["gps"]
weightings = [[0.5, 0.5]]
fmu = "{fmu}"

[evaluation]
seeds = [1, 2]
speeds = {speeds}
"""


@pytest.fixture(scope="module")
def terrain_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("terrain")


@pytest.fixture(scope="module")
def single(fmu_path, terrain_dir):
    evaluator = Evaluator(EvaluationSettings(seeds=SEEDS), terrain_dir, fmu_path)
    yield evaluator
    evaluator.close()


@pytest.fixture(scope="module")
def several(fmu_path, terrain_dir):
    evaluator = Evaluator(EvaluationSettings(seeds=SEEDS, speeds=SPEEDS), terrain_dir, fmu_path)
    yield evaluator
    evaluator.close()


# ---- the default: the terrain's own speed, as before -------------------------------------

def test_the_default_config_sets_no_speeds():
    assert config.load(None)["evaluation"]["speeds"] == []
    settings = config.settings_of(config.load(None))
    assert settings.speeds == () and settings.ridden_speeds == (settings.terrain.speed,) == (5.0,)
    assert settings.condition_tags == ()
    assert results.evaluation_columns(settings.condition_tags) == results.EVALUATION_COLUMNS


@pytest.mark.slow
def test_version_1_scores_the_stored_paper_rows_exactly(fmu_path, terrain_dir):
    """Rows saved before solver versions: version 1 (what their study rode) scores them bit for bit."""
    evaluator = Evaluator(EvaluationSettings(solver=SolverSettings(version=1)), terrain_dir, fmu_path)
    try:
        for row in results.read_rows(STORED_PAPER_ROWS, STORED_COLUMNS):
            point = evaluator.evaluate([row[n] for n in design.NAMES])
            assert (point.ground_following, point.ride_comfort, point.penalty, point.failed) == \
                (row["ground_following"], row["ride_comfort"], row["penalty"], row["failed"]), row["run_id"]
            assert point.score((row["w_gf"], row["w_rc"])) == row["score"]
            if not point.failed:
                assert point.by_condition == {}        # no columns of its own
    finally:
        evaluator.close()


# ---- several speeds ----------------------------------------------------------------------

def test_a_point_is_the_mean_over_every_seed_at_every_speed(several):
    point = several.evaluate(design.DEFAULT)
    assert not point.failed
    assert [(s.speed, s.seed) for s in point.rides] == list(itertools.product(SPEEDS, SEEDS))
    assert point.ground_following == float(np.mean([s.ground_following for s in point.rides]))
    assert point.ride_comfort == float(np.mean([s.ride_comfort for s in point.rides]))
    assert point.facts.rim_strikes == pytest.approx(np.mean([s.rim_strikes for s in point.rides]))
    assert several.settings.condition_tags == TAGS
    for tag, (gf, rc) in point.by_condition.items():
        runs = [s for s in point.rides if s.condition == tag]
        assert {s.speed for s in runs} == {float(tag[:-3])}
        assert (gf, rc) == (np.mean([s.ground_following for s in runs]), np.mean([s.ride_comfort for s in runs]))
    assert point.by_condition["3mps"] != point.by_condition["5mps"]      # another speed, another ride
    assert list(results.per_condition_columns(point, TAGS)) == SPEED_COLUMNS


def test_the_terrains_own_speed_scores_as_the_single_speed_evaluation(several, single):
    for x in (design.DEFAULT, design.parse("k1=4.4,b_RL=0.24,b_CL=0.7")):
        alone = single.evaluate(x)
        assert several.evaluate(x).by_condition["5mps"] == (alone.ground_following, alone.ride_comfort)
    at = several.settings.terrain_at
    assert several.tables[1, at(5.0)] == single.tables[1, at(5.0)]          # the very same table file
    assert several.tables[1, at(3.0)].parent != single.tables[1, at(5.0)].parent


def test_a_failed_run_names_its_seed_and_speed(fmu_path, terrain_dir):
    """2500 integrator steps of solver version 1 suffice at 3 m/s on seeds 1 and 2, not at
    5 m/s on seed 1."""
    solver = SolverSettings(version=1, max_steps=2500)
    evaluator = Evaluator(EvaluationSettings(seeds=(1, 2), speeds=SPEEDS, solver=solver), terrain_dir, fmu_path)
    alone = Evaluator(EvaluationSettings(seeds=(1, 2), solver=solver), terrain_dir, fmu_path)
    try:
        point = evaluator.evaluate(design.DEFAULT)
        assert point.failed and point.reason.startswith("seed 1 at 5 m/s: integration stopped")
        assert [(s.speed, s.seed) for s in point.rides] == [(3.0, 1), (3.0, 2), (5.0, 1)]  # stops there
        assert point.failed_seeds == (1,) and set(results.per_condition_columns(point, TAGS).values()) == {math.inf}
        assert alone.evaluate(design.DEFAULT).reason.startswith("seed 1: integration stopped")
    finally:
        evaluator.close()
        alone.close()


def test_simulate_shows_each_runs_speed_only_when_speeds_are_set(several, single):
    x = design.DEFAULT
    with_speeds = TuningProblem(settings=several.settings)
    by_speed = simulation.ride_table(simulate.SimulationReport(several.evaluate(x), with_speeds, {}, {}, {}))
    alone = simulation.ride_table(simulate.SimulationReport(single.evaluate(x), TuningProblem(), {}, {}, {}))
    assert list(alone.columns) == list(simulation.RIDE_COLUMNS)
    assert list(by_speed.columns) == ["seed", "speed", *simulation.RIDE_COLUMNS[1:]]
    assert by_speed["speed"].tolist() == [v for v in SPEEDS for _ in SEEDS]


# ---- a study with speeds ---------------------------------------------------------------------

def make_study(tmp_path, fmu_path, name, speeds, reports=True):
    path = tmp_path / f"{name}.toml"
    path.write_text(STUDY.format(name=name, out=tmp_path / "results", fmu=fmu_path, speeds=list(speeds)))
    result = cli("run", "--config", path, "--workers", "1", "--no-progress", *([] if reports else ["--no-report"]))
    assert result.returncode == 0, result.stderr
    return tmp_path / "results" / name


@pytest.fixture(scope="module")
def speeds_study(fmu_path, tmp_path_factory):
    return make_study(tmp_path_factory.mktemp("speeds"), fmu_path, "speeds", SPEEDS)


@pytest.mark.slow
def test_a_study_without_speeds_keeps_the_papers_header(fmu_path, tmp_path):
    directory = make_study(tmp_path, fmu_path, "plain", (), reports=False)
    header = (directory / "evaluations.csv").read_text().splitlines()[0]
    assert tuple(header.split(",")) == results.EVALUATION_COLUMNS


@pytest.mark.slow
def test_a_study_with_speeds_writes_each_speeds_means(speeds_study):
    evaluations = pd.read_csv(speeds_study / "evaluations.csv")
    assert list(evaluations.columns) == list(results.evaluation_columns(TAGS))
    assert list(evaluations.columns[-len(SPEED_COLUMNS):]) == SPEED_COLUMNS
    finite = evaluations[np.isfinite(evaluations["score"])]
    assert len(finite) > 0
    for objective in ("ground_following", "ride_comfort"):
        both = finite[[f"{objective}_3mps", f"{objective}_5mps"]].mean(axis=1)
        assert np.allclose(finite[objective], both, rtol=1e-12, atol=0)
    assert "Riding speeds: 3, 5 m/s" in (speeds_study / "reports" / "summary.md").read_text()


@pytest.mark.slow
def test_a_study_with_speeds_resumes_to_the_same_rows(speeds_study, tmp_path):
    directory = tmp_path / "resumed"
    shutil.copytree(speeds_study, directory)
    (directory / "runs.csv").unlink()
    lines = (directory / "evaluations.csv").read_text().splitlines(keepends=True)
    (directory / "evaluations.csv").write_text("".join(lines[:7]))
    result = cli("run", "--resume", directory, "--no-progress")
    assert result.returncode == 0, result.stderr
    resumed, whole = (pd.read_csv(d / "evaluations.csv").drop(columns="wall_time") for d in (directory, speeds_study))
    assert resumed.equals(whole)


@pytest.mark.slow
@pytest.mark.parametrize("without_fingerprint", [False, True])
def test_a_study_resumed_with_other_speeds_is_refused(speeds_study, tmp_path, without_fingerprint):
    directory = tmp_path / "edited"
    shutil.copytree(speeds_study, directory)
    if without_fingerprint:                 # then the header of evaluations.csv is the check
        (directory / "fingerprint.json").unlink()
    path = directory / "config.toml"
    path.write_text(path.read_text().replace("speeds = [3.0, 5.0]", "speeds = [3.0, 8.0]"))
    result = cli("run", "--resume", directory)
    assert result.returncode == 2
    expected = "the header is not that of this file type" if without_fingerprint \
        else "evaluation.speeds [3.0, 5.0] -> [3.0, 8.0]"
    assert expected in result.stderr


@pytest.mark.slow
def test_compare_rescores_at_the_studys_speeds(speeds_study, fmu_path, terrain_dir, tmp_path):
    compared = run_compare([speeds_study], tmp_path / "compare", rescore_seeds=(7,), fmu_path=fmu_path,
                                   workers=1)
    row = compared.table.iloc[0]
    evaluator = Evaluator(EvaluationSettings(seeds=(7,), speeds=SPEEDS), terrain_dir, fmu_path)
    try:
        point = evaluator.evaluate([row[n] for n in design.NAMES])
    finally:
        evaluator.close()
    assert (row["rescored_ground_following"], row["rescored_ride_comfort"]) == \
        (point.ground_following, point.ride_comfort)
    assert compared.settings.speeds == SPEEDS
    assert not any(c.endswith("mps") for c in compared.table.columns)
    assert any("every seed ridden at 3, 5 m/s" in note for note in compared.notes)


# ---- config errors ---------------------------------------------------------------------------

@pytest.mark.parametrize("value, message", [
    ([3, -3], "evaluation.speeds[1] must be > 0, got -3"),
    ([0], "evaluation.speeds[0] must be > 0, got 0"),
    ([3, "fast"], "evaluation.speeds[1] must be a number, got 'fast'"),
    (5.0, "evaluation.speeds must be a list of speeds in m/s"),
    ([3, 5, 3.0], "evaluation.speeds[2] = 3.0 repeats evaluation.speeds[0]"),
    (list(range(1, 12)), "evaluation.speeds has 11 speeds; at most 10"),
])
def test_bad_speeds_are_config_errors_naming_the_key(value, message):
    with pytest.raises(config.ConfigError) as error:
        config.load(None, {"evaluation.speeds": value})
    assert message in str(error.value)
