"""The FMU's physics against an independent scipy implementation, and its invariants."""
from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import brentq

from . import reference_model as ref


def run_sampled(inst, t_end, interval, names, **start):
    assert inst.start(**start) == 0, inst.log_text()
    rows, t = [inst.get(*names)], 0.0
    for k in range(1, round(t_end / interval) + 1):
        assert inst.step(t, k * interval - t) == 0, inst.log_text()
        t = k * interval
        rows.append(inst.get(*names))
    return np.array(rows)


@pytest.mark.slow
def test_trajectories_and_objectives_match_scipy_reference(instance, terrain_csv):
    path, time, height = terrain_csv
    t_end, interval = 3.0, 0.01
    sample_times = np.arange(round(t_end / interval) + 1) * interval
    expected, int_gap, int_a1_sq = ref.simulate(ref.Params(), time, height, t_end, sample_times)

    fmu = run_sampled(instance(), t_end, interval, ["y1", "v1", "y2", "v2", "int_gap", "int_a1_sq"],
                      rtol=1e-8, abs_tol=1e-10, terrain_file=str(path))
    position_error = np.abs(fmu[:, [0, 2]] - expected[:, [0, 2]]).max()
    assert position_error < 1e-4
    gf, rc = fmu[-1, 4] / t_end, math.sqrt(fmu[-1, 5] / t_end)
    assert gf == pytest.approx(int_gap / t_end, rel=5e-3)
    assert rc == pytest.approx(math.sqrt(int_a1_sq / t_end), rel=5e-3)
    assert gf > 0.0  # the run leaves the ground sometimes, so the gap term is exercised


def test_outputs_are_the_model_equations(instance, terrain_csv):
    """Every algebraic output equals the reference formula at the same state."""
    path, _, _ = terrain_csv
    inst = instance()
    assert inst.start(terrain_file=str(path), b_RH=800.0, b_CL=400.0) == 0
    assert inst.step(0.0, 1.234) == 0
    names = ["y1", "v1", "y2", "v2", "yg", "a1", "a2", "x1", "x2", "k1_mod", "k2_mod", "b1", "gap", "v_net"]
    v = dict(zip(names, inst.get(*names)))
    p = ref.Params(b_RH=800.0, b_CL=400.0)
    a1, a2, gap = ref.accelerations(p, v["y1"], v["v1"], v["y2"], v["v2"], v["yg"])
    x1 = ((v["y1"] - v["y2"]) - p.spring_length) / p.travel
    x2 = (v["y2"] - v["yg"]) / p.tire_thickness
    assert v["a1"] == pytest.approx(a1, rel=1e-12, abs=1e-9)
    assert v["a2"] == pytest.approx(a2, rel=1e-12, abs=1e-9)
    assert v["gap"] == pytest.approx(gap, abs=1e-15)
    assert v["x1"] == pytest.approx(x1, rel=1e-13)
    assert v["x2"] == pytest.approx(x2, rel=1e-13)
    assert v["k1_mod"] == pytest.approx(ref.k1_mod(p, x1), rel=1e-13)
    assert v["k2_mod"] == pytest.approx(ref.k2_mod(p, x2), rel=1e-13)
    assert v["b1"] == pytest.approx(ref.damping(p, v["v1"] - v["v2"]), rel=1e-13)
    assert v["v_net"] == pytest.approx(v["v1"] - v["v2"], abs=1e-15)


@pytest.mark.parametrize("vn, expected", [(-5.0, "b_CH"), (-1.0, "b_CL"), (1.0, "b_RL"), (5.0, "b_RH")])
def test_damping_has_the_four_regimes(vn, expected):
    """The resolved Eq. 3a gives each coefficient in its own regime (checked on the reference)."""
    p = ref.Params(b_RH=4.0, b_RL=3.0, b_CL=2.0, b_CH=1.0)
    assert ref.damping(p, vn) == pytest.approx(getattr(p, expected), rel=1e-9)


def analytic_sag(p: ref.Params):
    x1 = brentq(lambda x: p.k1 * (math.exp(-p.ramp_rate * (x + 1)) + math.exp(p.ramp_rate * x) + 1)
                * x * p.travel + p.m1 * p.g, -1.0, 0.0, xtol=1e-16)
    x2 = brentq(lambda x: p.k2 * (0.5 * (math.tanh(p.contact_steepness * (1 - x)) + 1)
                                  + math.exp(-p.ramp_rate * x)) * (x - 1) * p.tire_thickness
                + (p.m1 + p.m2) * p.g, 0.0, 1.0, xtol=1e-16)
    return x1, x2


@pytest.mark.parametrize("k1, k2", [(6000.0, 20000.0), (3000.0, 80000.0)])
def test_static_equilibrium_on_flat_ground_stays_put(instance, k1, k2):
    p = ref.Params(k1=k1, k2=k2)
    x1, x2 = analytic_sag(p)
    inst = instance()
    assert inst.start(k1=k1, k2=k2, y_ground=0.0, rtol=1e-8, abs_tol=1e-10) == 0  # input held at 0
    y1_0, y2_0 = inst.get("y1", "y2")
    assert y2_0 == pytest.approx(x2 * p.tire_thickness, abs=1e-13)
    assert y1_0 - y2_0 == pytest.approx(p.spring_length + x1 * p.travel, abs=1e-13)
    assert inst.step(0.0, 5.0) == 0
    y1, y2, v1, v2, a1 = inst.get("y1", "y2", "v1", "v2", "a1")
    assert abs(y1 - y1_0) < 1e-9 and abs(y2 - y2_0) < 1e-9
    assert abs(v1) < 1e-9 and abs(v2) < 1e-9 and abs(a1) < 1e-6


def test_equilibrium_start_moves_with_the_ground(instance, tmp_path):
    """On a constant slope the bodies ride along at the ground's speed, with no settling."""
    slope = -0.5  # m/s of ground height
    table = tmp_path / "ramp.csv"
    table.write_text("time,y_ground\n0,0\n10,%r\n" % (10 * slope))
    inst = instance()
    assert inst.start(terrain_file=str(table), rtol=1e-8, abs_tol=1e-10) == 0
    assert inst.get("v1") == slope and inst.get("v2") == slope
    assert inst.step(0.0, 2.0) == 0
    assert inst.get("v1") == pytest.approx(slope, abs=1e-9)
    assert inst.get("int_a1_sq") < 1e-12


def test_unloaded_start_has_springs_at_free_length(instance):
    inst = instance()
    assert inst.start(start_mode=1, y_ground=0.1) == 0
    y1, y2, v1, v2, yg = inst.get("y1", "y2", "v1", "v2", "yg")
    assert (v1, v2) == (0.0, 0.0)
    assert y2 - yg == pytest.approx(0.0635, abs=1e-15)
    assert y1 - y2 == pytest.approx(0.5, abs=1e-15)
    assert inst.step(0.0, 1.0) == 0
    assert inst.get("int_a1_sq") > 1.0  # it drops and settles: the score sees it


def test_accumulators_do_not_depend_on_the_communication_step(unzipped, terrain_csv):
    path, _, _ = terrain_csv
    one = unzipped.instance()
    many = unzipped.instance()
    try:
        assert one.start(rtol=1e-6, terrain_file=str(path)) == 0
        assert one.step(0.0, 10.0) == 0
        assert many.start(rtol=1e-6, terrain_file=str(path)) == 0
        for k in range(10000):
            assert many.step(k * 1e-3, 1e-3) == 0
        gf_one, rc_one = one.objectives(10.0)
        gf_many, rc_many = many.objectives(10.0)
        assert gf_many == pytest.approx(gf_one, rel=1e-3)
        assert rc_many == pytest.approx(rc_one, rel=1e-3)
    finally:
        one.free()
        many.free()


def test_input_with_derivatives_equals_the_table(instance, terrain_csv):
    """Driving y_ground with values and slopes at the table's points reproduces the table path."""
    path, time, height = terrain_csv
    n = 1000                                     # the first second, at the table's 1 ms points
    by_table = instance()
    assert by_table.start(rtol=1e-8, terrain_file=str(path)) == 0
    by_input = instance()
    slopes = np.diff(height) / np.diff(time)
    # The slope set before initialization gives the start the ground's speed, as the table does.
    assert by_input.set(y_ground=height[0]) == 0
    by_input.slave.setRealInputDerivatives([by_input.vr("y_ground")], [1], [slopes[0]])
    assert by_input.start(rtol=1e-8) == 0
    assert by_input.get("v1") == by_table.get("v1") == slopes[0]
    for k in range(n):
        assert by_table.step(time[k], time[k + 1] - time[k]) == 0
        by_input.set(y_ground=height[k])
        by_input.slave.setRealInputDerivatives([by_input.vr("y_ground")], [1], [slopes[k]])
        assert by_input.step(time[k], time[k + 1] - time[k]) == 0
    assert by_input.get("yg") == pytest.approx(height[n], abs=1e-12)
    for name in ("y1", "y2", "int_a1_sq"):
        assert by_input.get(name) == pytest.approx(by_table.get(name), rel=1e-6, abs=1e-9)
