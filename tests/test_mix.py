"""A mix of terrains: [evaluation] terrains rides every seed on each terrain, and a point's GF
and RC are the weighted means of its means on each; without it nothing changes."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from helpers import cli as run_cli
from orchestrator import design, terrain
from orchestrator.problem import EvaluationSettings, MixedTerrain, ride_name
from orchestrator.sim.evaluator import Evaluator
from orchestrator.study import config, results

ROOT = Path(__file__).resolve().parent.parent
SEEDS = (1, 2)
ISO_C = terrain.TerrainSpec(source="iso8608", iso_class="C")
ISO_E_SLOW = terrain.TerrainSpec(source="iso8608", iso_class="E", speed=3.0)
MIX = (MixedTerrain("paper", terrain.TerrainSpec()), MixedTerrain("iso-C", ISO_C, 3.0),
       MixedTerrain("iso-E", ISO_E_SLOW, 0.5))

STUDY = """
[study]
name = "{name}"
output_dir = "{out}"
budget = 12
sensitivity = false
optimizers = ["gps"]
weightings = [[0.5, 0.5]]

[evaluation]
seeds = [1, 2]
terrains = [
    {{name = "paper", source = "paper"}},
    {{name = "iso-C", source = "iso8608", iso_class = "C", weight = 3.0}},
]
"""


def cli(*args):
    return run_cli(*args, cwd=ROOT)


def mix_settings(**changes) -> EvaluationSettings:
    return EvaluationSettings(seeds=SEEDS, terrain=MIX[0].terrain, terrains=MIX, **changes)


# ---- config ----------------------------------------------------------------------------------

def test_the_default_has_no_mix_and_one_condition():
    c = config.load(None)
    settings = config.settings_of(c)
    assert c["evaluation"]["terrains"] == [] and settings.terrains == ()
    [alone] = settings.conditions
    assert (alone.tag, alone.terrain, alone.weight) == ("", settings.terrain, 1.0)
    assert settings.condition_tags == () and settings.rides_per_point == 20


def test_a_mix_in_the_config_gives_named_weighted_terrains():
    c = config.load(ROOT / "configs" / "trail-mix.toml")
    settings = config.settings_of(c)
    assert [t.name for t in settings.terrains] == ["paper", "iso-C", "iso-E", "trail"]
    assert [t.weight for t in settings.terrains] == [1.0] * 4
    assert settings.terrains[1].terrain == terrain.TerrainSpec(source="iso8608", iso_class="C")
    assert Path(settings.terrains[3].terrain.profile_file).is_absolute()
    assert settings.terrain == settings.terrains[0].terrain        # [terrain] is the first: traces ride it
    assert settings.condition_tags == ("paper", "iso-C", "iso-E", "trail")
    assert settings.rides_per_point == 4 * 20


def test_terrain_names_default_from_their_source():
    c = config.load(None, {"evaluation.terrains": [
        {"source": "paper"}, {"source": "iso8608", "iso_class": "E"}, {"source": "iso8608", "gd_n0": 1e-4},
        {"source": "profile", "profile_file": str(ROOT / "examples" / "trail_profile.csv")}]})
    assert [t["name"] for t in c["evaluation"]["terrains"]] == ["paper", "iso-E", "iso-gd", "trail_profile"]


def test_a_saved_mix_reads_back_to_the_same_study():
    c = config.load(ROOT / "configs" / "trail-mix.toml")
    import tomllib
    again = config.resolve(tomllib.loads(config.to_toml(c)))
    assert again == c and config.fingerprint(again) == config.fingerprint(c)


@pytest.mark.parametrize("terrains, extra, message", [
    ([{"source": "paper"}, {"source": "paper"}], {}, "evaluation.terrains[1] is named 'paper' like "
                                                    "evaluation.terrains[0]"),
    ([{"source": "paper", "colour": "red"}], {}, "unknown key 'evaluation.terrains[0].colour'"),
    ([{"source": "paper", "weight": 0}], {}, "evaluation.terrains[0].weight must be > 0"),
    ([{"source": "paper", "name": "a b"}], {}, "a terrain's name is its columns' suffix"),
    ([{"source": "iso8608", "iso_class": "Z"}], {}, "evaluation.terrains[0].iso_class = 'Z' is not allowed"),
    ("paper", {}, "evaluation.terrains must be a list of terrain tables"),
    ([{"source": "paper"}], {"evaluation.speeds": [3.0, 5.0]}, "evaluation.speeds and evaluation.terrains "
                                                               "exclude each other"),
    ([{"source": "paper"}], {"terrain.source": "iso8608"}, "terrain.source = 'iso8608' conflicts with "
                                                           "[evaluation] terrains"),
])
def test_a_bad_mix_is_a_config_error_naming_the_key(terrains, extra, message):
    with pytest.raises(config.ConfigError) as error:
        config.load(None, {"evaluation.terrains": terrains, **extra})
    assert message in str(error.value)


def test_a_mix_and_speeds_are_refused_by_the_settings_too():
    with pytest.raises(ValueError, match="speeds and terrains exclude each other"):
        mix_settings(speeds=(3.0,))
    with pytest.raises(ValueError, match="terrain must be the first of them"):
        EvaluationSettings(seeds=SEEDS, terrains=MIX[1:])


def test_a_mix_is_described_and_its_rides_named():
    settings = mix_settings()
    assert settings.conditions_text == "on paper, iso-C and iso-E"
    assert ride_name(2, settings.condition("iso-C")) == "seed 2 on iso-C"
    assert settings.ridden_speeds == (5.0, 3.0)
    longer = settings.with_duration(12.0)
    assert {t.terrain.duration for t in longer.terrains} == {12.0} and longer.terrain == longer.terrains[0].terrain


def test_the_weighted_means_of_a_mix():
    settings = mix_settings()
    means = {"paper": (1.0, 10.0), "iso-C": (2.0, 20.0), "iso-E": (5.0, 50.0)}
    assert settings.mixed(means) == pytest.approx(((1 + 6 + 2.5) / 4.5, (10 + 60 + 25) / 4.5), rel=1e-15)


# ---- scoring -----------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def terrain_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("terrain")


def evaluate(settings, x, terrain_dir, fmu_path):
    evaluator = Evaluator(settings, terrain_dir, fmu_path)
    try:
        return evaluator.evaluate(x)
    finally:
        evaluator.close()


def test_a_point_of_a_mix_is_the_weighted_mean_of_each_terrains_own_score(terrain_dir, fmu_path):
    x = design.DEFAULT
    point = evaluate(mix_settings(), x, terrain_dir, fmu_path)
    assert not point.failed
    assert [(r.condition, r.seed) for r in point.rides] == [(t.name, s) for t in MIX for s in SEEDS]
    assert {r.speed for r in point.rides if r.condition == "iso-E"} == {3.0}
    for mixed in MIX:      # each terrain's means are those of a study of that terrain alone, bit for bit
        alone = evaluate(EvaluationSettings(seeds=SEEDS, terrain=mixed.terrain), x, terrain_dir, fmu_path)
        assert point.by_condition[mixed.name] == (alone.ground_following, alone.ride_comfort)
    total = sum(t.weight for t in MIX)
    for i, objective in enumerate((point.ground_following, point.ride_comfort)):
        weighted = sum(t.weight * point.by_condition[t.name][i] for t in MIX) / total
        assert objective == pytest.approx(weighted, rel=1e-14)
    assert point.ground_following != pytest.approx(np.mean([r.ground_following for r in point.rides]), rel=1e-6)
    row = results.point_columns(point, mix_settings().condition_tags)
    assert row["ground_following_iso-E"] == point.by_condition["iso-E"][0]


# ---- a study of a mix -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def mix_study(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mix")
    path = folder / "mix.toml"
    path.write_text(STUDY.format(name="mix", out=folder / "results"))
    result = cli("run", "--config", path, "--workers", "1", "--no-progress")
    assert result.returncode == 0, result.stderr
    return folder / "results" / "mix"


@pytest.mark.slow
def test_a_study_of_a_mix_writes_each_terrains_means_and_scores_their_weighted_mean(mix_study):
    evaluations = pd.read_csv(mix_study / "evaluations.csv")
    tags = ("paper", "iso-C")
    assert list(evaluations.columns) == list(results.evaluation_columns(tags))
    finite = evaluations[np.isfinite(evaluations["score"])]
    assert len(finite) > 0
    for objective in ("ground_following", "ride_comfort"):
        mixed = (finite[f"{objective}_paper"] + 3.0 * finite[f"{objective}_iso-C"]) / 4.0
        assert np.allclose(finite[objective], mixed, rtol=1e-14, atol=0)
    mean = 0.5 * finite["ground_following"] + 0.5 * finite["ride_comfort"] + finite["penalty"]
    assert np.allclose(finite["score"], mean, rtol=1e-14, atol=0)
    assert "Terrains: a mix of paper (weight 1" in (mix_study / "reports" / "summary.md").read_text()


@pytest.mark.slow
def test_the_terrain_command_writes_each_table_a_mix_study_scored(mix_study, tmp_path):
    settings = config.settings_of(config.load(mix_study / "config.toml"))
    for name in ("paper", "iso-C"):
        out = tmp_path / f"{name}.csv"
        result = cli("terrain", "--study", mix_study, "--terrain", name, "--seed", 2, "--out", out)
        assert result.returncode == 0, result.stderr
        spec = next(t.terrain for t in settings.terrains if t.name == name)
        scored = mix_study / "terrain" / terrain.spec_key(spec) / "seed_0002.csv"
        assert out.read_bytes() == scored.read_bytes()
    wrong = cli("terrain", "--study", mix_study, "--terrain", "iso-Z", "--seed", 2, "--out", tmp_path / "z.csv")
    assert wrong.returncode == 2 and "the study's mix has paper, iso-C" in wrong.stderr


@pytest.mark.slow
def test_simulate_of_a_mix_studys_best_scores_as_the_study_did(mix_study, tmp_path):
    result = cli("simulate", "--study", mix_study, "--weighting", "0.5,0.5", "--out", tmp_path / "sim",
                 "--trace-seeds", "1")
    assert result.returncode == 0, result.stderr
    assert "weighted mean over 4 rides" in result.stdout and "  on iso-C: ground following" in result.stdout
    summary = pd.read_csv(tmp_path / "sim" / "summary.csv").set_index("quantity")["value"]
    best = pd.read_csv(mix_study / "runs.csv").iloc[0]
    assert float(summary["score_0.5_0.5"]) == best["best_score"]
    rides = pd.read_csv(tmp_path / "sim" / "scores.csv")
    assert rides["terrain"].tolist() == ["paper", "paper", "iso-C", "iso-C"]


@pytest.mark.slow
def test_a_mix_study_resumes_to_the_same_rows(mix_study, tmp_path):
    import shutil
    directory = tmp_path / "resumed"
    shutil.copytree(mix_study, directory)
    lines = (directory / "evaluations.csv").read_text().splitlines(keepends=True)
    (directory / "evaluations.csv").write_text("".join(lines[:6]))
    result = cli("run", "--resume", directory, "--no-progress")
    assert result.returncode == 0, result.stderr
    resumed, whole = (pd.read_csv(d / "evaluations.csv").drop(columns="wall_time") for d in (directory, mix_study))
    assert resumed.equals(whole)
    edited = directory / "config.toml"
    edited.write_text(edited.read_text().replace("weight = 3.0", "weight = 2.0"))
    refused = cli("run", "--resume", directory, "--no-progress")
    assert refused.returncode == 2 and "evaluation.terrains" in refused.stderr
    assert math.isfinite(pd.read_csv(directory / "runs.csv")["best_score"].iloc[0])
