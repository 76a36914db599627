"""Each weighting's best scored on holdout seeds no run rode (study/holdout.py): the config
key, holdout.csv, Table 2's columns, and the rule that the holdout never enters the search."""
from __future__ import annotations

import csv

import pandas as pd
import pytest

from helpers import run_config
from orchestrator import cli
from orchestrator.study import config, holdout

SMALL = """
[study]
name = "{name}"
output_dir = "{out}"
budget = 10
optimizers = ["gps", "nms"]
weightings = [[1.0, 0.0], [0.5, 0.5]]
fmu = "{fmu}"
sensitivity = false
{holdout}

[evaluation]
seeds = [1, 2, 3]
duration = 2.0
"""


def run_study(tmp_path, fmu_path, name, holdout_line=""):
    path = tmp_path / f"{name}.toml"
    path.write_text(SMALL.format(name=name, out=tmp_path, fmu=fmu_path, holdout=holdout_line))
    run_config(path)
    return tmp_path / name


def rows_without_wall_time(path):
    with open(path, newline="") as handle:
        table = list(csv.reader(handle))
    keep = [i for i, name in enumerate(table[0]) if name != "wall_time"]
    return [[row[i] for i in keep] for row in table]


@pytest.fixture(scope="module")
def study(fmu_path, tmp_path_factory):
    return run_study(tmp_path_factory.mktemp("holdout"), fmu_path, "held")


# ---- The config ---------------------------------------------------------------------------

def test_the_default_holdout_is_as_many_seeds_right_after_the_studys():
    assert config.load(None)["study"]["holdout_seeds"] == list(range(21, 41))
    quick = config.load(None, {"evaluation.seeds": [1, 2, 3, 4, 5]})
    assert config.problem_of(quick).holdout_seeds == (6, 7, 8, 9, 10)
    assert config.load(None, {"evaluation.seeds": "3,9"})["study"]["holdout_seeds"] == [10, 11]


def test_holdout_seeds_are_set_turned_off_or_refused_when_the_study_rides_them():
    assert config.load(None, {"study.holdout_seeds": "101-103"})["study"]["holdout_seeds"] == [101, 102, 103]
    assert config.load(None, {"study.holdout_seeds": []})["study"]["holdout_seeds"] == []
    with pytest.raises(config.ConfigError, match="study.holdout_seeds 3, 20 are seeds the study rides"):
        config.load(None, {"study.holdout_seeds": [3, 20, 30]})


def test_a_study_saved_before_holdouts_has_none(tmp_path):
    path = tmp_path / "config.toml"
    path.write_text("[study]\nname = 'old'\n")
    assert config.load_saved(path)["study"]["holdout_seeds"] == []


def test_the_holdout_is_not_part_of_the_fingerprint():
    assert "study.holdout_seeds" in config.RUN_ONLY_KEYS


# ---- A study ------------------------------------------------------------------------------

@pytest.mark.slow
def test_every_weightings_best_is_scored_on_the_holdout(study):
    rows = holdout.read(study)
    assert [(r["w_gf"], r["w_rc"]) for r in rows] == [(1.0, 0.0), (0.5, 0.5)]
    assert {r["holdout_seeds"] for r in rows} == {"4-6"}
    table2 = pd.read_csv(study / "reports" / "table2.csv")
    for row, (_, best) in zip(rows, table2.iterrows()):
        assert best["holdout_seeds"] == "4-6" and best["holdout_score"] == row["score"]
        assert best["holdout_ground_following"] == row["ground_following"]
        assert best["holdout_change"] == pytest.approx(row["score"] / best["score"] - 1, rel=1e-15)
        assert [best[n] for n in holdout.design.NAMES] == [row[n] for n in holdout.design.NAMES]
    markdown = (study / "reports" / "table2.md").read_text()
    assert "| Holdout score | Holdout GF | Holdout RC | Change |" in markdown
    assert "terrain seeds 4-6, which no run rode" in (study / "reports" / "summary.md").read_text()


@pytest.mark.slow
def test_compare_rescoring_on_the_holdout_seeds_gives_the_holdout_score(study, tmp_path):
    assert cli.main(["compare", str(study), "--rescore", "--seeds", "4-6", "--out", str(tmp_path),
                     "--no-progress"]) == 0
    rescored = pd.read_csv(tmp_path / "comparison.csv")
    table2 = pd.read_csv(study / "reports" / "table2.csv")
    for _, best in table2.iterrows():
        [same] = rescored[rescored["run_id"] == best["run_id"]]["rescored_score"].tolist()
        assert same == best["holdout_score"]


@pytest.mark.slow
def test_the_holdout_never_enters_the_search(study, tmp_path, fmu_path):
    without = run_study(tmp_path, fmu_path, "held", "holdout_seeds = []")
    for name in ("evaluations.csv", "runs.csv"):
        assert rows_without_wall_time(without / name) == rows_without_wall_time(study / name)
    assert not holdout.path_of(without).exists()
    assert "holdout_score" not in pd.read_csv(without / "reports" / "table2.csv").columns


@pytest.mark.slow
def test_a_resumed_study_scores_only_the_holdout_rows_it_lacks(study, tmp_path, monkeypatch):
    whole = holdout.path_of(study).read_bytes()
    rows = holdout.read(study)
    holdout.results.write_rows(holdout.path_of(study), holdout.HOLDOUT_COLUMNS, rows[:1])
    scored = []

    def counting(score):
        return lambda points: scored.extend(points) or score(points)
    original = holdout.score_bests
    monkeypatch.setattr(holdout, "score_bests",
                        lambda d, bests, problem, score: original(d, bests, problem, counting(score)))
    assert cli.main(["run", "--resume", str(study), "--no-progress", "--no-report"]) == 0
    assert len(scored) == 1
    assert holdout.path_of(study).read_bytes() == whole


def test_a_hand_edited_holdout_on_the_studys_own_seeds_is_refused_before_anything_is_scored(tmp_path):
    problem = config.problem_of(config.load(None, {"evaluation.seeds": [1, 2, 3]}))
    edited = holdout.TuningProblem(settings=problem.settings, holdout_seeds=(3, 4, 5))
    scored = []
    with pytest.raises(ValueError, match=r"holdout_seeds 3 are seeds the study rides: edit holdout_seeds"):
        holdout.score_bests(tmp_path, {(0.5, 0.5): holdout.np.ones(8)}, edited, scored.append)
    assert scored == [] and not holdout.path_of(tmp_path).exists()
