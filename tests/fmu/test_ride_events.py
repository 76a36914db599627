"""The FMU's ride-event accumulators (rim, bottom-out, top-out, airborne, smallest x1/x2)
against counts and times computed here from traces, across resets and FMU states."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi2 import fmi2FMUstate

from orchestrator.sim.fmu import QuarterBikeFmu

from .fmi_helpers import ERROR, OK, StateLayout, call

EVENTS = ("rim_time", "rim_strikes", "bottom_time", "bottom_outs", "top_outs", "airborne_time",
          "min_x1", "min_x2")
SAMPLE = 1e-3                       # one doStep per sample
RIM_RIDING = dict(k2=100.0)         # static equilibrium x2 about -0.41: on the rim
SOFT_AND_LIGHTLY_DAMPED = dict(k1=2500.0, b_RH=200.0, b_RL=200.0, b_CL=200.0, b_CH=200.0)


def events(inst) -> dict:
    return dict(zip(EVENTS, inst.get(*EVENTS)))


def traced(inst, t_end: float, **start):
    """(time, x1, x2) at every doStep of SAMPLE, and the events at the end."""
    assert inst.start(**start) == OK, inst.log_text()
    samples = [(0.0, *inst.get("x1", "x2"))]
    for k in range(round(t_end / SAMPLE)):
        assert inst.step(k * SAMPLE, SAMPLE) == OK, inst.log_text()
        samples.append(((k + 1) * SAMPLE, *inst.get("x1", "x2")))
    return np.array(samples).T, events(inst)


def entries(inside) -> int:
    """Starts of a condition along a trace (true at the first sample counts)."""
    return int(inside[0]) + int(np.count_nonzero(inside[1:] & ~inside[:-1]))


def crossings(inside) -> int:
    return int(np.count_nonzero(inside[1:] != inside[:-1]))


def time_at_or_below(t, v, level) -> float:
    """Time v <= level, v linear between samples."""
    a, b, dt = v[:-1], v[1:], np.diff(t)
    below_a, below_b = a <= level, b <= level
    with np.errstate(divide="ignore", invalid="ignore"):
        edge = np.where(below_a, (level - a) / (b - a), (level - b) / (a - b))
    part = np.where(below_a & below_b, 1.0, np.where(below_a != below_b, edge, 0.0))
    return float(np.sum(dt * part))


def trace_events(t, x1, x2) -> dict:
    return {"rim_time": time_at_or_below(t, x2, 0.0), "rim_strikes": entries(x2 <= 0.0),
            "bottom_time": time_at_or_below(t, x1, -1.0), "bottom_outs": entries(x1 <= -1.0),
            "top_outs": entries(x1 >= 0.0), "airborne_time": t[-1] - t[0] - time_at_or_below(t, x2, 1.0),
            "min_x1": float(x1.min()), "min_x2": float(x2.min())}


def zone_crossings(x1, x2) -> dict:
    return {"rim_time": crossings(x2 <= 0.0), "bottom_time": crossings(x1 <= -1.0),
            "airborne_time": crossings(x2 > 1.0)}


DESIGNS = {"default": {}, "rim-riding": RIM_RIDING, "soft, lightly damped": SOFT_AND_LIGHTLY_DAMPED}
# The zones each design must visit on seed 3, so that no comparison is vacuous.
VISITED = {"default": ("airborne_time",), "rim-riding": ("rim_strikes",),
           "soft, lightly damped": ("rim_strikes", "bottom_outs", "top_outs", "airborne_time")}


@pytest.mark.parametrize("name", DESIGNS)
def test_traced_run_agrees_with_the_trace(instance, terrain_csv, name):
    """With a doStep per ms every sample is an accepted point, so the FMU sees what the trace
    sees. Its accepted points may be finer than the samples where the integrator needs it;
    linear interpolation over a 1 ms step then moves a crossing by a second-order amount,
    far below the 0.1 ms per crossing allowed."""
    (t, x1, x2), fmu = traced(instance(), 10.0, terrain_file=str(terrain_csv[0]), **DESIGNS[name])
    expected = trace_events(t, x1, x2)
    assert all(expected[zone] > 0 for zone in VISITED[name])
    for count in ("rim_strikes", "bottom_outs", "top_outs"):
        assert fmu[count] == expected[count], count
    for zone, n in zone_crossings(x1, x2).items():
        assert fmu[zone] == pytest.approx(expected[zone], abs=1e-4 * n + 1e-12), zone
    assert fmu["min_x1"] <= expected["min_x1"] and fmu["min_x2"] <= expected["min_x2"]


@pytest.mark.parametrize("name", DESIGNS)
def test_scoring_run_agrees_with_the_trace_within_a_step(instance, terrain_csv, name):
    """One doStep over the run (as the orchestrator scores): the accepted steps, about
    run time / n_steps long, bound how far an entry or exit may move."""
    (t, x1, x2), _ = traced(instance(), 10.0, terrain_file=str(terrain_csv[0]), **DESIGNS[name])
    expected = trace_events(t, x1, x2)
    inst = instance()
    assert inst.start(terrain_file=str(terrain_csv[0]), **DESIGNS[name]) == OK
    assert inst.step(0.0, 10.0) == OK
    fmu, step = events(inst), 10.0 / inst.get("n_steps")
    for count in ("rim_strikes", "bottom_outs", "top_outs"):
        assert fmu[count] == expected[count], count
    for zone, n in zone_crossings(x1, x2).items():
        assert fmu[zone] == pytest.approx(expected[zone], abs=2 * step * n + 1e-12), zone
    # Within a step of its minimum x moves by about |x''| step^2: well under 0.01.
    assert fmu["min_x1"] <= expected["min_x1"] + 0.01 and fmu["min_x2"] <= expected["min_x2"] + 0.01


def test_equilibrium_on_the_rim_counts_a_strike_at_the_start(instance):
    inst = instance()
    assert inst.start(y_ground=0.0, **RIM_RIDING) == OK
    start = events(inst)
    x2 = inst.get("x2")
    assert x2 < -0.3
    assert start == {"rim_time": 0.0, "rim_strikes": 1, "bottom_time": 0.0, "bottom_outs": 0,
                     "top_outs": 0, "airborne_time": 0.0, "min_x1": inst.get("x1"), "min_x2": x2}
    assert inst.step(0.0, 2.0) == OK
    end = events(inst)
    assert end["rim_strikes"] == 1 and end["rim_time"] == pytest.approx(2.0, rel=1e-12)
    # The equilibrium holds to the integrator's abs_tol (1e-6 m, 1.6e-5 of the tire).
    assert end["airborne_time"] == 0.0 and end["min_x2"] == pytest.approx(x2, abs=2e-5)


def test_unloaded_start_counts_a_top_out_at_the_start(instance):
    """Springs at free length: x1 = 0 is past full extension."""
    inst = instance()
    assert inst.start(start_mode=1) == OK
    assert inst.get("x1") == 0.0 and inst.get("top_outs") == 1


@pytest.fixture(scope="module")
def drop_table(tmp_path_factory):
    """Flat, then a 20 cm step down at 0.5 s."""
    path = tmp_path_factory.mktemp("drop") / "drop.csv"
    path.write_text("time,y_ground\n0,0\n0.5,0\n0.501,-0.2\n3,-0.2\n")
    return path


def test_a_drop_is_airborne_and_flat_ground_is_not(instance, drop_table):
    (t, x1, x2), fmu = traced(instance(), 2.0, terrain_file=str(drop_table))
    expected = trace_events(t, x1, x2)
    assert fmu["airborne_time"] > 0.05
    assert fmu["airborne_time"] == pytest.approx(expected["airborne_time"], abs=1e-4 * crossings(x2 > 1.0))
    flat = instance()
    assert flat.start(y_ground=0.0) == OK and flat.step(0.0, 2.0) == OK
    assert flat.get("airborne_time") == 0.0 and flat.get("rim_time") == 0.0


def test_reset_clears_the_events(instance, terrain_csv):
    inst = instance()
    assert inst.start(terrain_file=str(terrain_csv[0]), **SOFT_AND_LIGHTLY_DAMPED) == OK
    assert inst.step(0.0, 3.0) == OK
    assert inst.get("rim_strikes") > 0 and inst.get("bottom_outs") > 0
    assert call(inst.slave.reset) == OK
    assert inst.start(y_ground=0.0) == OK
    fresh = instance()
    assert fresh.start(y_ground=0.0) == OK
    assert events(inst) == events(fresh)
    assert inst.get("rim_strikes", "bottom_outs", "top_outs") == [0, 0, 0]


# ---- FMU states ------------------------------------------------------------------------------

def stepped(inst, t_from, t_to, step=0.1):
    """doSteps on the grid k * step, so that interrupted and whole runs share their points."""
    for k in range(round(t_from / step), round(t_to / step)):
        assert inst.step(k * step, (k + 1) * step - k * step) == OK


def test_a_restored_state_continues_bit_identically(instance, terrain_csv):
    table = str(terrain_csv[0])
    uninterrupted = instance()
    assert uninterrupted.start(terrain_file=table, **SOFT_AND_LIGHTLY_DAMPED) == OK
    stepped(uninterrupted, 0.0, 3.0)
    expected = events(uninterrupted)

    inst = instance()
    assert inst.start(terrain_file=table, **SOFT_AND_LIGHTLY_DAMPED) == OK
    stepped(inst, 0.0, 1.5)
    saved, at_save = inst.slave.getFMUState(), events(inst)
    data = inst.slave.serializeFMUState(saved)
    stepped(inst, 1.5, 3.0)
    assert events(inst) == expected
    inst.slave.setFMUState(saved)
    assert events(inst) == at_save
    stepped(inst, 1.5, 3.0)
    assert events(inst) == expected
    restored = fmi2FMUstate()
    inst.slave.deserializeFMUState(data, restored)
    inst.slave.setFMUState(restored)
    assert events(inst) == at_save
    stepped(inst, 1.5, 3.0)
    assert events(inst) == expected
    inst.slave.freeFMUState(saved)
    inst.slave.freeFMUState(restored)


@pytest.fixture(scope="module")
def layout() -> StateLayout:
    return StateLayout()


def saved_bytes(instance, table, until=1.0) -> tuple:
    inst = instance()
    assert inst.start(terrain_file=str(table), **RIM_RIDING) == OK
    assert inst.step(0.0, until) == OK
    state = inst.slave.getFMUState()
    data = inst.slave.serializeFMUState(state)
    inst.slave.freeFMUState(state)
    return inst, data


def test_the_serialized_state_holds_the_events(instance, terrain_csv, layout):
    inst, data = saved_bytes(instance, terrain_csv[0])
    now = events(inst)
    assert now["rim_strikes"] >= 1 and now["rim_time"] > 0.0
    for name in EVENTS:
        assert layout.read(data, name) == now[name], name
    assert layout.read(data, "events_t") == layout.read(data, "t") == 1.0
    assert (layout.read(data, "events_x1"), layout.read(data, "events_x2")) == tuple(inst.get("x1", "x2"))


NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("field, value, reason", [
    ("rim_strikes", -1, "event counts"), ("bottom_outs", -(2**63), "event counts"),
    ("top_outs", -5, "event counts"),
    ("rim_time", NAN, "rim time"), ("bottom_time", -1e-3, "bottom-out time"),
    ("airborne_time", INF, "airborne time"), ("rim_time", 1.5, "within the run so far"),
    ("min_x1", NAN, "smallest x1"), ("min_x2", -INF, "smallest x2"),
    ("events_x1", INF, "x1 of the last step"), ("events_x2", NAN, "x2 of the last step"),
    ("events_t", NAN, "event time"), ("events_t", 0.5, "is not the integrator time"),
])
def test_bad_event_fields_are_refused(instance, terrain_csv, layout, field, value, reason):
    inst, data = saved_bytes(instance, terrain_csv[0])
    state = fmi2FMUstate()
    status = call(inst.slave.deserializeFMUState, layout.patched(data, field, value), state)
    assert status == ERROR and state.value is None
    assert reason in inst.log_text()


# ---- The orchestrator's reading --------------------------------------------------------------

@pytest.fixture(scope="module")
def driver(fmu_path):
    fmu = QuarterBikeFmu(fmu_path)
    inst = fmu.instance()
    yield inst
    inst.free()


def counting_calls(monkeypatch, slave, names):
    counts = dict.fromkeys(names, 0)
    for name in names:
        function = getattr(slave, name)

        def counted(*args, _name=name, _function=function):
            counts[_name] += 1
            return _function(*args)
        monkeypatch.setattr(slave, name, counted)
    return counts


def test_run_outcome_reads_the_events_with_one_call_per_type(driver, instance, terrain_csv, monkeypatch):
    table = str(terrain_csv[0])
    counts = counting_calls(monkeypatch, driver.slave, ("fmi2GetReal", "fmi2GetInteger"))
    outcome = driver.ride({"k2": 100.0}, {}, table, 3.0, 1e-6)
    assert counts == {"fmi2GetReal": 1, "fmi2GetInteger": 1}
    inst = instance()
    assert inst.start(rtol=1e-6, terrain_file=table, **RIM_RIDING) == OK and inst.step(0.0, 3.0) == OK
    assert not outcome.failed and {name: getattr(outcome, name) for name in EVENTS} == events(inst)
    assert outcome.rim_strikes >= 1


def test_a_failed_run_reports_the_events_up_to_its_failure(driver, terrain_csv, tmp_path):
    outcome = driver.ride({}, {"max_steps": 100}, str(terrain_csv[0]), 3.0, 1e-6)
    assert outcome.failed and 0.0 < outcome.time_reached < 3.0
    assert 0.0 <= outcome.airborne_time <= outcome.time_reached
    assert math.isfinite(outcome.min_x1) and math.isfinite(outcome.min_x2)
    missing = driver.ride({}, {}, str(tmp_path / "missing.csv"), 3.0, 1e-6)
    assert missing.failed and missing.steps == 0
    assert all(math.isnan(getattr(missing, name)) for name in EVENTS if name.endswith(("time", "x1", "x2")))
    assert (missing.rim_strikes, missing.bottom_outs, missing.top_outs) == (0, 0, 0)
