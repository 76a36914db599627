"""Terrain statistics, the design space, constraints and penalty: pure Python, exact values."""
from __future__ import annotations

import math

import numpy as np
import pytest

from orchestrator import design, terrain


def test_n_scale_is_one_wheel_diameter_of_samples():
    spec = terrain.TerrainSpec()
    assert spec.n_scale == round(0.711 / (5.0 * 1e-4)) == 1422
    assert terrain.TerrainSpec(speed=10.0).n_scale == 711


def test_smoothed_slopes_have_the_specified_statistics():
    """Mean -0.2; std sqrt(20 / n_scale) after the moving average (independent raw samples).

    The smoothed series is correlated over n_scale samples, so 20 seeds hold about 1400
    independent windows: the bands below are about 4 standard errors wide."""
    spec = terrain.TerrainSpec()
    slopes = np.concatenate([terrain.smoothed_slopes(seed, spec) for seed in range(1, 21)])
    assert slopes.size == 20 * spec.n_samples
    assert slopes.mean() == pytest.approx(-0.2, abs=0.015)
    assert slopes.std() == pytest.approx(math.sqrt(20.0 / spec.n_scale), rel=0.08)


def test_moving_average_is_over_the_last_n_scale_raw_samples():
    spec = terrain.TerrainSpec(duration=0.01)            # 100 samples
    rng = np.random.default_rng(7)
    raw = rng.normal(-0.2, math.sqrt(20.0), spec.n_samples + spec.n_scale - 1)
    expected = np.array([raw[i:i + spec.n_scale].mean() for i in range(spec.n_samples)])
    assert np.allclose(terrain.smoothed_slopes(7, spec), expected, rtol=0, atol=1e-12)


def test_height_is_the_running_sum_of_slope_times_distance():
    spec = terrain.TerrainSpec(duration=0.5)
    time, height = terrain.profile(3, spec)
    slopes = terrain.smoothed_slopes(3, spec)
    assert height[0] == 0.0 and time[1] == pytest.approx(1e-4)
    assert np.allclose(np.diff(height), slopes * spec.speed * spec.dt, rtol=0, atol=1e-15)


def test_each_seed_always_gives_the_same_profile():
    a, b, c = (terrain.table(seed)[1] for seed in (5, 5, 6))
    assert np.array_equal(a, b)
    assert not np.allclose(a, c)


def test_table_is_the_decimated_profile():
    time, height = terrain.table(2)
    full_time, full_height = terrain.profile(2)
    assert time.size == 10001 and time[-1] == pytest.approx(10.0)
    assert np.array_equal(height, full_height[::10])


def test_tables_are_written_once_and_reused(tmp_path):
    paths = terrain.ensure_tables([1, 2], terrain.TerrainSpec(duration=1.0), tmp_path)
    stamp = paths[1].stat().st_mtime_ns
    again = terrain.ensure_tables([1, 2], terrain.TerrainSpec(duration=1.0), tmp_path)
    assert again == paths and paths[1].stat().st_mtime_ns == stamp
    other = terrain.ensure_tables([1], terrain.TerrainSpec(duration=2.0), tmp_path)
    assert other[1].parent != paths[1].parent             # another spec, another folder
    data = np.loadtxt(paths[1], delimiter=",", skiprows=1)
    assert np.array_equal(data[:, 1], terrain.table(1, terrain.TerrainSpec(duration=1.0))[1])


def test_bad_table_step_is_rejected():
    with pytest.raises(ValueError, match="whole multiple"):
        _ = terrain.TerrainSpec(table_step=1.5e-4).decimation


def test_parse_by_name_and_by_vector():
    x = design.parse("k1=4.4,b_RL=0.24")
    assert x.tolist() == [4.4, 20.0, 1.0, 0.24, 1.0, 1.0, 2.0, -2.0]
    assert design.parse("6,20,1,1,1,1,2,-2").tolist() == design.DEFAULT.tolist()
    assert design.parse(None).tolist() == design.DEFAULT.tolist()


@pytest.mark.parametrize("text, message", [("k3=1", "unknown parameter 'k3'"), ("k1=abc", "not a number"),
                                           ("1,2,3", "a design has 8 values")])
def test_parse_errors_name_the_problem(text, message):
    with pytest.raises(ValueError, match=message):
        design.parse(text)


def test_conversion_to_si():
    si = design.to_fmu_parameters(design.parse("k1=4.4,b_CL=0.7,v_cross_C=-5"))
    assert si["k1"] == 4400.0 and si["k2"] == 20000.0 and si["b_CL"] == 700.0 and si["v_cross_C"] == -5.0


@pytest.mark.parametrize("text, culprit", [("k1=0", "k1"), ("k2=-1", "k2"), ("b_RH=0", "b_RH"),
                                           ("v_cross_R=-1", "v_cross_R"), ("v_cross_C=0.5", "v_cross_C"),
                                           ("b_CH=nan", "b_CH")])
def test_sign_constraints_make_a_point_unphysical(text, culprit):
    reason = design.unphysical_reason(design.parse(text))
    assert reason is not None and reason.startswith(culprit)
    assert design.unphysical_reason(design.DEFAULT) is None


def test_damping_ratio_of_the_default_design():
    # zeta = 1000 / (2 sqrt(50 * 6000)) = 0.912870929...
    ratios = design.damping_ratios(design.DEFAULT)
    assert ratios["b_RH"] == pytest.approx(0.9128709291752769, rel=1e-15)
    assert design.penalty(design.DEFAULT) == 0.0


def test_penalty_hand_computed_cases():
    # b_RL = 0.1 kN.s/m: zeta = 100 / 1095.445... = 0.0912870929; violation 0.2 - zeta
    low = 0.2 - 100.0 / (2 * math.sqrt(50 * 6000))
    assert design.penalty(design.parse("b_RL=0.1")) == pytest.approx(100 * (low ** 2 + 1), rel=1e-14)
    # b_RH = 2 and b_CH = 0.1: one ratio above 1, one below 0.2
    high = 2000.0 / (2 * math.sqrt(50 * 6000)) - 1.0
    expected = 100 * (high ** 2 + low ** 2 + 2)
    assert design.penalty(design.parse("b_RH=2,b_CH=0.1")) == pytest.approx(expected, rel=1e-14)
    # A softer spring raises every ratio: k1 = 1 kN/m puts all four at 2.236 > 1
    all_high = 1000.0 / (2 * math.sqrt(50 * 1000)) - 1.0
    assert design.penalty(design.parse("k1=1")) == pytest.approx(100 * (4 * all_high ** 2 + 4), rel=1e-14)


def test_penalty_bounds_are_strict():
    # Exactly on the bound is a violation of the strict inequality with zero depth: count only.
    k1 = 6.0
    b_at_limit = 0.2 * 2 * math.sqrt(50 * k1 * 1000) / 1000
    assert design.penalty(design.parse(f"b_RL={b_at_limit!r}")) == pytest.approx(100.0, abs=1e-9)


def test_terrain_tables_write_each_number_as_its_shortest_round_trip_decimal(tmp_path):
    time, height = terrain.table(3)
    path = terrain.write_table(tmp_path / "t.csv", time, height)
    lines = path.read_text().splitlines()
    assert lines[0] == "time,y_ground" and len(lines) == len(time) + 1
    fields = [line.split(",") for line in lines[1:]]
    assert [float(t) for t, _ in fields] == time.tolist()          # the very doubles
    assert [float(h) for _, h in fields] == height.tolist()
    assert all(h == repr(v) for (_, h), v in zip(fields, height.tolist()))
    assert fields[1][0] == "0.001"
