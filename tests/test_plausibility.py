"""Plausibility and constraints in scoring: the paper's scores stay exactly as they were,
implausible tunings are named, and the [constraints] limits add to the penalty."""
from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from orchestrator.study import config
from orchestrator.study import results
from orchestrator import design, limits
from orchestrator.problem import EvaluationSettings
from orchestrator.sim.evaluator import Evaluator

STORED_PAPER_ROWS = Path(__file__).parent / "data" / "paper_study_sample.csv"
# The evaluations.csv columns of the paper study the rows were taken from (before plausibility).
STORED_COLUMNS = tuple(c for c in results.EVALUATION_COLUMNS if c not in results.PLAUSIBILITY_COLUMNS)
RIM_RIDER = design.parse("k1=3.626,k2=0.0734,b_RH=0.842,b_RL=0.170,b_CL=0.715,b_CH=0.623,"
                         "v_cross_R=0.905,v_cross_C=-1.616")      # the paper study's [0.5, 0.5] best


@pytest.fixture(scope="module")
def terrain_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("terrain")


@pytest.fixture(scope="module")
def paper(fmu_path, terrain_dir):
    evaluator = Evaluator(config.settings_of(config.load(None)), terrain_dir, fmu_path)
    yield evaluator
    evaluator.close()


@pytest.fixture(scope="module")
def paper_version_1(fmu_path, terrain_dir):
    """The paper's study as it was scored before solver versions."""
    evaluator = Evaluator(config.settings_of(config.load(None, {"evaluation.solver": 1})), terrain_dir, fmu_path)
    yield evaluator
    evaluator.close()


@pytest.mark.slow
def test_stored_paper_study_rows_score_exactly_as_they_were_saved(paper_version_1):
    """Rows of a paper study made before plausibility existed (bests, penalized and
    unphysical points among them): the same objectives, penalty and score, bit for bit,
    under solver version 1, which scored them."""
    rows = results.read_rows(STORED_PAPER_ROWS, STORED_COLUMNS)
    assert len(rows) == 11 and any(r["penalty"] > 0 for r in rows) and any(r["failed"] for r in rows)
    for row in rows:
        point = paper_version_1.evaluate([row[n] for n in design.NAMES])
        assert (point.ground_following, point.ride_comfort, point.penalty, point.failed) == \
            (row["ground_following"], row["ride_comfort"], row["penalty"], row["failed"]), row["run_id"]
        assert point.score((row["w_gf"], row["w_rc"])) == row["score"]


def test_a_tuning_on_its_rims_is_implausible_and_says_why(paper):
    point = paper.evaluate(RIM_RIDER)
    assert not point.failed and not point.plausible
    assert point.facts.tire_compression_percent > 100.0
    assert point.facts.rim_time > 0.5 * paper.settings.duration
    assert "static tire compression" in point.implausible_reasons
    assert "k2 0.0734 kN/m < " in point.implausible_reasons


def test_ride_facts_are_the_means_of_the_seeds_events(paper):
    point = paper.evaluate(design.DEFAULT)
    for name in ("rim_strikes", "rim_time", "bottom_outs", "airborne_time"):
        assert getattr(point.facts, name) == pytest.approx(np.mean([getattr(s, name) for s in point.rides]))
    static = paper.static_outputs(design.DEFAULT)
    assert point.facts.sag_percent == pytest.approx(-100.0 * static["x1"])
    assert point.facts.tire_compression_percent == pytest.approx(100.0 * (1.0 - static["x2"]))
    assert 0.0 < point.facts.airborne_time < paper.settings.duration


def test_unphysical_and_failed_points_are_not_plausible(paper):
    point = paper.evaluate(design.parse("k1=-1"))
    assert point.failed and not point.plausible and point.implausible_reasons == "unphysical"
    assert math.isnan(point.facts.sag_percent)


def test_violated_constraints_add_the_documented_penalty(fmu_path, terrain_dir, paper):
    settings = dataclasses.replace(paper.settings, seeds=(1, 2),
                                   constraint_limits=limits.Limits(bounds=(("k2", 40.0, 150.0),)))
    constrained = Evaluator(settings, terrain_dir, fmu_path)
    free = Evaluator(dataclasses.replace(settings, constraint_limits=limits.Limits()), terrain_dir, fmu_path)
    try:
        inside, outside = design.parse("k2=60"), design.DEFAULT            # DEFAULT: k2 = 20 < 40
        assert constrained.evaluate(inside).penalty == free.evaluate(inside).penalty
        expected = free.evaluate(outside).penalty + 100.0 * (((40.0 - 20.0) / 40.0) ** 2 + 1)
        assert constrained.evaluate(outside).penalty == pytest.approx(expected, rel=1e-12)
    finally:
        constrained.close()
        free.close()


def test_the_paper_config_sets_no_constraint_limits():
    assert EvaluationSettings().constraint_limits == limits.Limits()
    assert config.settings_of(config.load(None)).constraint_limits == limits.Limits()


# ---- the default sag rule ------------------------------------------------------------------

def test_a_soft_spring_is_implausible_by_its_sag_and_the_default_design_is_not(paper):
    soft = paper.evaluate(design.parse("k1=3.5"))        # the rest at the paper's defaults
    assert not soft.failed and 60.0 < soft.facts.sag_percent < 75.0
    assert not soft.plausible
    assert f"sag {soft.facts.sag_percent:.3g} % > 50 %" in soft.implausible_reasons
    default = paper.evaluate(design.DEFAULT)
    assert 35.0 < default.facts.sag_percent < 45.0 and default.plausible, default.implausible_reasons


def test_the_sag_rule_is_a_default_plausibility_rule_a_config_can_set_or_drop():
    assert limits.PLAUSIBLE.sag_percent == (10.0, 50.0)
    assert config.settings_of(config.load(None)).plausibility.sag_percent == (10.0, 50.0)
    dropped = config.load(None, {"plausibility.sag_percent": []})
    assert config.settings_of(dropped).plausibility.sag_percent == ()
    assert config.settings_of(dropped).constraint_limits == limits.Limits()     # it never scores


SEED_TABLE2 = {     # the source paper's Table 2 best designs of [0.5, 0.5] (CMA) and [0, 1] (GPS)
    "[0.5, 0.5]": [4.39099, 26.2983, 0.419942, 0.236607, 0.713198, 0.639914, 2.73297, -5.30933],
    "[0, 1]": [3.55062, 27.4778, 0.51524, 0.203226, 0.677425, 0.286786, 1.99681, -5.00467],
}


@pytest.mark.parametrize("weighting", SEED_TABLE2)
def test_the_seeds_table2_designs_break_the_sag_rule(paper, weighting):
    point = paper.evaluate(SEED_TABLE2[weighting])
    assert point.facts.sag_percent > 50.0 and not point.plausible
    assert "sag" in point.implausible_reasons and "> 50 %" in point.implausible_reasons
