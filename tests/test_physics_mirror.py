"""The Python mirrors of the C model are tied to the FMU: its model constants are the FMU's
start values, and the damping curve and the implied spring rate reproduce its own outputs."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from fmpy import read_model_description

from orchestrator import design, physics
from orchestrator.problem import EvaluationSettings, ModelConstants, SolverSettings
from orchestrator.sim.evaluator import Evaluator


def start_values(fmu_path) -> dict[str, str]:
    return {v.name: v.start for v in read_model_description(str(fmu_path)).modelVariables}


def test_model_constants_are_the_fmus_start_values(fmu_path):
    starts = start_values(fmu_path)
    for name, value in dataclasses.asdict(ModelConstants()).items():
        assert float(starts[name]) == value, name


def test_solver_defaults_are_the_fmus(fmu_path):
    starts = start_values(fmu_path)
    assert float(starts["abs_tol"]) == SolverSettings.abs_tol
    assert int(starts["solver_version"]) == SolverSettings().version
    experiment = read_model_description(str(fmu_path)).defaultExperiment
    assert float(experiment.tolerance) == SolverSettings().rtol      # the default version's


@pytest.fixture(scope="module")
def traced(fmu_path, tmp_path_factory):
    """A 3 s trace of a design with four distinct damping regimes, every millisecond."""
    x = design.parse("k1=5,b_RH=1.4,b_RL=0.6,b_CL=0.9,b_CH=0.3,v_cross_R=0.4,v_cross_C=-0.3")
    settings = EvaluationSettings(seeds=(2,), duration=3.0)
    evaluator = Evaluator(settings, tmp_path_factory.mktemp("terrain"), fmu_path)
    try:
        ride = evaluator.ride(x, 2, trace_interval=1e-3)
    finally:
        evaluator.close()
    assert not ride.failed
    return x, ride.trace


def test_the_damping_curve_is_the_fmus(traced):
    x, trace = traced
    params = {**dataclasses.asdict(ModelConstants()), **design.to_fmu_parameters(x)}
    curve = physics.damping_curve(params, trace["v_net"].to_numpy())
    assert np.allclose(curve, trace["b1"], rtol=1e-12, atol=0.0)
    assert np.ptp(trace["b1"]) > 500.0        # the trace crosses regimes: the check has teeth


def test_the_spring_multiplier_and_implied_k1_are_the_fmus(traced):
    x, trace = traced
    k1 = design.to_fmu_parameters(x)["k1"]
    assert np.allclose(k1 * physics.spring_multiplier(trace["x1"]), trace["k1_mod"], rtol=1e-12, atol=0.0)
    assert physics.implied_k1(trace) == pytest.approx(k1, rel=1e-12)
