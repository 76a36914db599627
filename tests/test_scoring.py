"""Scoring design points through the FMU: ranges, determinism, failures, decimation."""
from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
import pytest

from orchestrator import problem
from orchestrator.sim import evaluator, outcomes, tasks
from orchestrator import design, terrain
from orchestrator.problem import EvaluationSettings, SolverSettings
from orchestrator.sim.evaluator import Evaluator


@pytest.fixture(scope="module")
def terrain_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("terrain")


@pytest.fixture(scope="module")
def evaluator(fmu_path, terrain_dir):
    ev = Evaluator(EvaluationSettings(), terrain_dir, fmu_path)
    yield ev
    ev.close()


@pytest.mark.slow
def test_default_design_scores_as_the_design_brief_reports(evaluator):
    """design.md: GF about 0.09 and RC about 8.4 m/s^2 at the default design over seeds 1..20.
    Those come from an independent implementation of the same model and terrain, so the
    agreement should be close; the band is +/- 25 % as the brief's figures are rounded."""
    point = evaluator.evaluate(design.DEFAULT)
    assert not point.failed and len(point.rides) == 20
    assert 0.0675 < point.ground_following < 0.1125
    assert 6.3 < point.ride_comfort < 10.5
    assert point.penalty == 0.0
    assert point.score((0.5, 0.5)) == pytest.approx(0.5 * point.ground_following + 0.5 * point.ride_comfort)


def test_stiff_tire_reproduces_the_degenerate_ground_following_optimum(evaluator):
    """The paper's CCD optimum for [1, 0] (a huge tire stiffness) scores GF ~ 1e-4."""
    x = design.parse("9.3482,52448.7,0.929493,1.3534,1.29536,1.18824,2.22229,-0.629508")
    point = evaluator.evaluate(x)
    assert not point.failed
    assert point.ground_following < 1e-3


def test_two_evaluations_are_bit_identical(evaluator):
    x = design.parse("k1=4.4,b_RL=0.24,b_CL=0.7")
    a, b = evaluator.evaluate(x), evaluator.evaluate(x)
    assert (a.ground_following, a.ride_comfort, a.penalty) == (b.ground_following, b.ride_comfort, b.penalty)
    assert [s.ride_comfort for s in a.rides] == [s.ride_comfort for s in b.rides]
    assert a.penalty > 0   # b_RL = 0.24 gives zeta 0.22 > 0.2; check the penalty is applied consistently


@pytest.mark.slow
def test_another_process_gives_the_same_numbers(evaluator, fmu_path, terrain_dir):
    x = design.parse("k1=5,k2=30,b_CH=0.6")
    here = evaluator.evaluate(x)
    with tasks.make_pool(evaluator.settings, terrain_dir, fmu_path, workers=1) as pool:
        [there] = tasks.evaluate_points(pool, [x])
    assert (there.ground_following, there.ride_comfort) == (here.ground_following, here.ride_comfort)
    assert [s.steps for s in there.rides] == [s.steps for s in here.rides]


def test_unphysical_point_is_not_simulated(evaluator):
    point = evaluator.evaluate(design.parse("v_cross_C=1"))
    assert point.failed and point.rides == []
    assert point.reason.startswith("unphysical: v_cross_C")
    assert point.score((1.0, 0.0)) == math.inf


def test_solver_failure_is_plus_inf_with_reason_in_bounded_time(fmu_path, terrain_dir):
    settings = EvaluationSettings(seeds=(1, 2, 3), solver=SolverSettings(max_steps=200))
    ev = Evaluator(settings, terrain_dir, fmu_path)
    started = time.perf_counter()
    point = ev.evaluate(design.DEFAULT)
    ev.close()
    assert time.perf_counter() - started < 30
    assert point.failed and point.score((0.5, 0.5)) == math.inf
    assert point.failed_seeds == (1,)                     # stops at the first failed seed
    assert "seed 1" in point.reason and "max_steps" in point.reason


@pytest.mark.slow
def test_pathological_design_fails_cleanly_with_default_settings(evaluator):
    """A nearly rigid tire (1e8 kN/m) needs more steps than max_steps allows: a recorded
    failure, in bounded time (max_steps bounds the work of every run)."""
    started = time.perf_counter()
    point = evaluator.evaluate(design.parse("k2=1e8"))
    assert time.perf_counter() - started < 60
    assert point.failed and point.score((0.0, 1.0)) == math.inf
    assert "stopped at t" in point.reason and "max_steps" in point.reason


@pytest.mark.slow
def test_table_decimation_changes_scores_by_less_than_a_thousandth(fmu_path, tmp_path):
    """The FMU gets the terrain at 1 ms; the full 0.1 ms profile gives the same scores."""
    base = EvaluationSettings(seeds=(1, 2, 3, 4))
    coarse = Evaluator(base, tmp_path, fmu_path)
    fine = Evaluator(dataclasses.replace(base, terrain=terrain.TerrainSpec(table_step=1e-4)), tmp_path, fmu_path)
    for x in (design.DEFAULT, design.parse("4.39099,26.2983,0.419942,0.236607,0.713198,0.639914,2.73297,-5.30933")):
        a, b = coarse.evaluate(x), fine.evaluate(x)
        assert a.ground_following == pytest.approx(b.ground_following, rel=1e-3)
        assert a.ride_comfort == pytest.approx(b.ride_comfort, rel=1e-3)
    coarse.close()
    fine.close()


def test_settings_fingerprint_tracks_what_changes_a_score():
    base = EvaluationSettings()
    assert base.fingerprint() == EvaluationSettings().fingerprint()
    assert base.fingerprint() != dataclasses.replace(base, seeds=(1, 2)).fingerprint()
    assert base.fingerprint() != dataclasses.replace(base, solver=SolverSettings(rtol=1e-3)).fingerprint()
    assert base.fingerprint() == dataclasses.replace(base, solver=SolverSettings(run_time_limit=5)).fingerprint()


def test_settings_reject_bad_values():
    with pytest.raises(ValueError, match="start_mode"):
        EvaluationSettings(start_mode="sideways")
    with pytest.raises(ValueError, match="terrain covers"):
        EvaluationSettings(duration=20.0)


def test_traces_record_every_output_at_the_interval(evaluator):
    outcome = evaluator.ride(design.DEFAULT, 1, trace_interval=0.01)
    trace = outcome.trace
    assert len(trace) == 1001 and trace["time"].iloc[-1] == pytest.approx(10.0)
    assert np.isfinite(trace.to_numpy()).all()
    # The traced run integrates the same way: its accumulators give the same objectives.
    assert trace["int_gap"].iloc[-1] / 10.0 == pytest.approx(outcome.ground_following, rel=1e-12)
    assert math.sqrt(trace["int_a1_sq"].iloc[-1] / 10.0) == pytest.approx(outcome.ride_comfort, rel=1e-12)
    scored = evaluator.ride(design.DEFAULT, 1)
    assert scored.ride_comfort == pytest.approx(outcome.ride_comfort, rel=1e-3)


def test_relative_terrain_folder_works_from_any_working_directory(fmu_path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ev = Evaluator(EvaluationSettings(seeds=(1,)), "relative/terrain", fmu_path)
    point = ev.evaluate(design.DEFAULT)
    ev.close()
    assert not point.failed, point.reason


def test_an_unreadable_terrain_table_stops_the_evaluator_at_once(fmu_path, tmp_path):
    settings = EvaluationSettings(seeds=(1, 2))
    tables = terrain.ensure_tables(settings.seeds, settings.terrain, tmp_path)
    tables[2].write_text("time,y_ground\n0,0\n0.001,broken\n0.002,0\n")
    with pytest.raises(RuntimeError, match="terrain seed 2: .*line 3"):
        Evaluator(settings, tmp_path, fmu_path)
