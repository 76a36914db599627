"""The FMU's ride-event accumulators (rim, bottom-out, top-out, airborne, smallest x1/x2)
against counts and times computed here from traces, across resets and FMU states; and solver
version 2's, located inside one long step, against converged rides, fine traces and version 1."""
from __future__ import annotations

import math

import numpy as np
import pytest
from fmpy.fmi2 import fmi2FMUstate

from orchestrator import terrain
from orchestrator.sim.fmu import QuarterBikeFmu

from .fmi_helpers import ERROR, EVENT_COUNTS, EVENT_TIMES, OK, StateLayout, call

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


def run_state(inst) -> dict:
    """The events with the integrals and step counters: what a restored ride must repeat."""
    return {**events(inst), **dict(zip(("int_gap", "int_a1_sq", "n_steps", "n_rejected"),
                                       inst.get("int_gap", "int_a1_sq", "n_steps", "n_rejected")))}


@pytest.mark.parametrize("version", [1, 2])
def test_a_restored_state_continues_bit_identically(instance, terrain_csv, version):
    table = str(terrain_csv[0])
    uninterrupted = instance()
    assert uninterrupted.start(terrain_file=table, solver_version=version, **SOFT_AND_LIGHTLY_DAMPED) == OK
    stepped(uninterrupted, 0.0, 3.0)
    expected = run_state(uninterrupted)
    assert expected["rim_strikes"] > 0 and expected["bottom_outs"] > 0

    inst = instance()
    assert inst.start(terrain_file=table, solver_version=version, **SOFT_AND_LIGHTLY_DAMPED) == OK
    stepped(inst, 0.0, 1.5)
    saved, at_save = inst.slave.getFMUState(), run_state(inst)
    data = inst.slave.serializeFMUState(saved)
    stepped(inst, 1.5, 3.0)
    assert run_state(inst) == expected
    inst.slave.setFMUState(saved)
    assert run_state(inst) == at_save
    stepped(inst, 1.5, 3.0)
    assert run_state(inst) == expected
    restored = fmi2FMUstate()
    inst.slave.deserializeFMUState(data, restored)
    inst.slave.setFMUState(restored)
    assert run_state(inst) == at_save
    stepped(inst, 1.5, 3.0)
    assert run_state(inst) == expected
    inst.slave.freeFMUState(saved)
    inst.slave.freeFMUState(restored)


@pytest.fixture(scope="module")
def layout() -> StateLayout:
    return StateLayout()


def saved_bytes(instance, table, until=1.0, version=2) -> tuple:
    inst = instance()
    assert inst.start(terrain_file=str(table), solver_version=version, **RIM_RIDING) == OK
    assert inst.step(0.0, until) == OK
    state = inst.slave.getFMUState()
    data = inst.slave.serializeFMUState(state)
    inst.slave.freeFMUState(state)
    return inst, data


@pytest.mark.parametrize("version", [1, 2])
def test_the_serialized_state_holds_the_events(instance, terrain_csv, layout, version):
    inst, data = saved_bytes(instance, terrain_csv[0], version=version)
    now = events(inst)
    assert now["rim_strikes"] >= 1 and now["rim_time"] > 0.0
    for name in EVENTS:
        assert layout.read(data, name) == now[name], name
    assert layout.read(data, "events_t") == layout.read(data, "t") == 1.0
    assert (layout.read(data, "events_x1"), layout.read(data, "events_x2")) == tuple(inst.get("x1", "x2"))
    assert layout.read(data, "solver_version") == version
    # version 2 keeps the integrals beside the integrator; version 1 as its states 4 and 5
    integrals = ("int_gap", "int_a1_sq") if version == 2 else ("y4", "y5")
    assert [layout.read(data, field) for field in integrals] == inst.get("int_gap", "int_a1_sq")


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
    counts = counting_calls(monkeypatch, driver.calls.slave, ("fmi2GetReal", "fmi2GetInteger"))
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


# ---- Solver version 2: events inside the step, integrals from the dense output ---------------
# One 10 s doStep on the paper's terrain seed 1 (as the orchestrator scores), at the FMU's
# default tolerance (setupExperiment without one: its DefaultExperiment's 3e-5).

RIDE = 10.0
TOP_OUT_PRONE = dict(k1=20000.0, b_RL=100.0, b_RH=100.0)     # stiff spring, light rebound
SOFT_TIRE = dict(k2=3000.0, k1=2500.0, b_RH=300.0, b_RL=300.0, b_CL=300.0, b_CH=300.0)
SEED1_DESIGNS = {"top-out prone": TOP_OUT_PRONE, "soft tire": SOFT_TIRE, "default": {}}
# The counts of a reference ride (version 2 at rtol 1e-10, abs_tol 1e-12), which version 2
# reaches at its default tolerance.
CONVERGED = {"top-out prone": {"top_outs": 43}, "soft tire": {"rim_strikes": 46, "bottom_outs": 15},
             "default": {"rim_strikes": 1}}
RIDE_RESULTS = ("int_gap", "int_a1_sq", "n_steps", "n_rejected", *EVENTS)
REFERENCE = dict(rtol=1e-10, abs_tol=1e-12)


@pytest.fixture(scope="module")
def ride(unzipped, seed1_csv, seed1_version_1_csv):
    """ride(design, version, rtol=None, abs_tol=None, table=2): the results of one 10 s doStep
    on seed 1 (rtol None: the FMU's default) on the table of version `table` (each version's
    studies ride their own: version 1's times are the doubles i * dt), each run once per module."""
    done = {}
    tables = {1: seed1_version_1_csv, 2: seed1_csv}

    def run(design, version, rtol=None, abs_tol=None, table=2):
        key = (design, version, rtol, abs_tol, table)
        if key not in done:
            inst = unzipped.instance()
            try:
                values = dict(terrain_file=str(tables[table]), solver_version=version, **SEED1_DESIGNS[design])
                if abs_tol is not None:
                    values["abs_tol"] = abs_tol
                assert inst.start(rtol=rtol, **values) == OK, inst.log_text()
                assert inst.step(0.0, RIDE) == OK, inst.log_text()
                done[key] = dict(zip(RIDE_RESULTS, inst.get(*RIDE_RESULTS)))
            finally:
                inst.free()
        return done[key]
    return run


def scores(result) -> dict:
    """Ground following and ride comfort of a 10 s ride."""
    return {"GF": result["int_gap"] / RIDE, "RC": math.sqrt(result["int_a1_sq"] / RIDE)}


def relative_errors(result, reference) -> dict:
    ours, exact = scores(result), scores(reference)
    return {name: abs(ours[name] - exact[name]) / exact[name] for name in ours}


@pytest.mark.parametrize("design", SEED1_DESIGNS)
def test_version_2_counts_the_converged_events_in_one_step(ride, design):
    """At the default tolerance the counts are those of the reference ride, within 1: an
    excursion that begins and ends inside one integrator step is found in its dense output."""
    default, reference = ride(design, 2), ride(design, 2, **REFERENCE)
    for name, count in CONVERGED[design].items():
        assert abs(reference[name] - count) <= 1, (name, reference[name])
        assert abs(default[name] - count) <= 1, (name, default[name])


def test_the_default_tolerance_is_version_2s_3e_5(ride):
    assert ride("default", 2) == ride("default", 2, rtol=3e-5)
    assert ride("default", 2) != ride("default", 2, rtol=1e-5)


def test_version_1_misses_top_outs_inside_its_steps(ride):
    """Version 1 counts on accepted points only: the top-out prone design's short top-outs,
    many within one integrator step, are missed (32 of 43 at the default tolerance)."""
    version_1, version_2 = ride("top-out prone", 1), ride("top-out prone", 2)
    converged = CONVERGED["top-out prone"]["top_outs"]
    assert version_1["top_outs"] < converged - 1
    assert version_1["top_outs"] < version_2["top_outs"]
    assert version_1["n_steps"] > 0.5 * version_2["n_steps"]     # not for want of steps


def test_version_2_attempts_at_the_default_tolerance(ride):
    """The default design's integrator attempts (accepted + rejected) at rtol 3e-5: 2286."""
    result = ride("default", 2)
    assert 0 < result["n_steps"] + result["n_rejected"] <= 2350


# Version 2's relative score error at its default tolerance, measured (seed 1, its table):
#   top-out prone GF 5.5e-6 RC 2.0e-6, soft tire GF 5.0e-5 RC 2.1e-5, default GF 3.8e-5 RC 4.7e-6;
# version 1's at rtol 1e-5, as its studies ride (their table): GF 6.2e-6 RC 1.4e-5, GF 1.5e-4
# RC 3.1e-6, GF 6.4e-6 RC 1.6e-5. One ride's error is one sample of a wide distribution
# (docs/tolerance.md): on seed 1 the default design's GF error misses the target, which its
# 20-seed mean meets (the slow test below).
GF_MISSES_THE_TARGET = pytest.mark.xfail(
    strict=True, reason="on seed 1 alone version 2's GF error of the default design at rtol 3e-5 (3.8e-5) is "
                        "above both 3e-5 and version 1's at rtol 1e-5 (6.4e-6)")


@pytest.mark.parametrize("design, score", [
    ("top-out prone", "GF"), ("top-out prone", "RC"), ("soft tire", "GF"), ("soft tire", "RC"),
    pytest.param("default", "GF", marks=GF_MISSES_THE_TARGET), ("default", "RC")])
def test_version_2_scores_are_as_accurate_as_version_1s(ride, design, score):
    """The target, for the one ride on seed 1: within max(3e-5, version 1's error at rtol
    1e-5) of the reference, each version on its own table against the reference on it."""
    version_1 = relative_errors(ride(design, 1, rtol=1e-5, table=1), ride(design, 2, **REFERENCE, table=1))[score]
    version_2 = relative_errors(ride(design, 2), ride(design, 2, **REFERENCE))[score]
    assert version_2 <= max(3e-5, version_1)


@pytest.mark.parametrize("design", SEED1_DESIGNS)
def test_version_2_scores_are_within_1e_4_of_the_reference(ride, design):
    """What version 2 does reach at its default tolerance, with a margin of 2: 0.01 %, a
    tenth of the 0.1 % rule of docs/tolerance.md. The reference itself is converged: version
    2 at rtol 1e-11 moves its scores by under 1e-8."""
    reference = ride(design, 2, **REFERENCE)
    for score, error in relative_errors(ride(design, 2), reference).items():
        assert error <= 1e-4, (score, error)


@pytest.mark.parametrize("design", SEED1_DESIGNS)
def test_the_reference_is_version_1s_converged_ride_too(ride, design):
    """The references above are version 2's own; version 1, whose integrals and events take
    none of version 2's code, converges to the same ride: its GF (a kinked integrand, which
    converges slowly: 2.2e-5 off on the top-out prone design) and RC (under 2e-9) agree, and
    so do the counts."""
    version_2, version_1 = ride(design, 2, **REFERENCE), ride(design, 1, **REFERENCE)
    errors = relative_errors(version_1, version_2)
    assert errors["GF"] <= 5e-5 and errors["RC"] <= 1e-7, errors
    assert [version_1[name] for name in EVENT_COUNTS] == [version_2[name] for name in EVENT_COUNTS]


SEEDS_20 = range(1, 21)


@pytest.fixture(scope="module")
def twenty_tables(tmp_path_factory) -> dict[int, str]:
    directory = tmp_path_factory.mktemp("twenty_seeds")
    return {seed: str(terrain.write_table(directory / f"seed{seed}.csv", *terrain.table(seed))) for seed in SEEDS_20}


def one_ride(inst, table, version, rtol, **values) -> list:
    """A 10 s doStep of an instance reused from ride to ride (reset first)."""
    assert call(inst.slave.reset) == OK
    assert inst.start(rtol=rtol, terrain_file=table, solver_version=version, **values) == OK, inst.log_text()
    assert inst.step(0.0, RIDE) == OK, inst.log_text()
    return inst.get("int_gap", "int_a1_sq", *EVENT_COUNTS)


@pytest.mark.slow
@pytest.mark.parametrize("design", SEED1_DESIGNS)
def test_version_2_loses_no_accuracy_against_version_1_over_20_seeds(unzipped, twenty_tables, design):
    """docs/tolerance.md's rule for version 2's 3e-5: a design's 20-seed mean GF and RC within
    max(version 1's error at rtol 1e-5, 3e-5) of the reference's (measured: version 2 at most
    2.1e-5, the top-out prone design's GF); and every ride's counts within 2 of the reference's
    (the top-out prone design is off by 2 on one seed; version 1 by up to 18)."""
    rides = {}
    for key, rtol, extra in (("reference", 1e-10, {"abs_tol": 1e-12}), ("version 2", None, {}),
                             ("version 1", 1e-5, {})):
        version = 1 if key == "version 1" else 2
        inst = unzipped.instance()
        try:
            rides[key] = np.array([one_ride(inst, table, version, rtol, **SEED1_DESIGNS[design], **extra)
                                   for table in twenty_tables.values()])
        finally:
            inst.free()

    def means(r):
        return {"GF": np.mean(r[:, 0] / RIDE), "RC": np.mean(np.sqrt(r[:, 1] / RIDE))}

    exact = means(rides["reference"])
    errors = {key: {name: abs(value - exact[name]) / exact[name] for name, value in means(rides[key]).items()}
              for key in ("version 1", "version 2")}
    for name in ("GF", "RC"):
        assert errors["version 2"][name] <= max(3e-5, errors["version 1"][name]), (name, errors)
    assert np.max(np.abs(rides["version 2"][:, 2:] - rides["reference"][:, 2:])) <= 2


def test_on_flat_ground_a1_squared_stays_non_negative_only_under_version_2(instance):
    """At rest on flat ground a1 is about 0, and version 1's quadrature of a1^2 (a
    Dormand-Prince weight is negative) drifts below 0: -3.4e-8 after 10 s. Version 2 adds
    a Gauss-Legendre sum of squares, which cannot be negative."""
    integrals = {}
    for version in (1, 2):
        inst = instance()
        assert inst.start(rtol=None, y_ground=0.0, solver_version=version) == OK
        assert inst.step(0.0, RIDE) == OK
        integrals[version] = inst.get("int_a1_sq")
        assert inst.get("int_gap") == 0.0
    assert -1e-7 < integrals[1] < 0.0
    assert 0.0 <= integrals[2] < 1e-8


MONOTONE = ("int_gap", "int_a1_sq", "rim_time", "bottom_time", "airborne_time")


@pytest.mark.parametrize("design", ["soft tire", "top-out prone", "default"])
def test_version_2_integrals_and_zone_times_never_decrease(instance, seed1_csv, design):
    """A ride in 1 ms doSteps: from each communication point to the next the integrals and
    the zone times grow or stay, the counts too, and the disjoint zones' times (airborne,
    x2 > 1, and on the rim, x2 <= 0) add up to no more than the time elapsed."""
    inst = instance()
    assert inst.start(rtol=None, terrain_file=str(seed1_csv), solver_version=2, **SEED1_DESIGNS[design]) == OK
    reals, integers = [inst.vr(name) for name in MONOTONE], [inst.vr(name) for name in EVENT_COUNTS]
    before, counts_before = [0.0] * len(MONOTONE), [0] * len(EVENT_COUNTS)
    for k in range(round(RIDE / SAMPLE)):
        assert inst.step(k * SAMPLE, SAMPLE) == OK, inst.log_text()
        now, counts = inst.slave.getReal(reals), inst.slave.getInteger(integers)
        decreased = [name for name, a, b in zip(MONOTONE, before, now) if b < a]
        assert not decreased, (k, decreased)
        assert all(b >= a for a, b in zip(counts_before, counts)), k
        values = dict(zip(MONOTONE, now))
        elapsed = (k + 1) * SAMPLE
        assert values["airborne_time"] + values["rim_time"] <= elapsed * (1 + 1e-12), k
        assert values["bottom_time"] <= elapsed * (1 + 1e-12), k
        before, counts_before = now, counts
    assert before[1] > 0 and before[MONOTONE.index("airborne_time")] > 0   # not a vacuous ride


FINE = 1e-4           # s: communication step of the fine trace


def fine_trace_events(inst, seed1_csv, design, version) -> dict:
    assert inst.start(rtol=None, terrain_file=str(seed1_csv), solver_version=version, **SEED1_DESIGNS[design]) == OK
    for k in range(round(RIDE / FINE)):
        assert inst.step(k * FINE, (k + 1) * FINE - k * FINE) == OK, inst.log_text()
    return events(inst)


@pytest.mark.parametrize("fine_version", [1, 2])
@pytest.mark.parametrize("design", SEED1_DESIGNS)
def test_version_2_events_of_one_step_agree_with_a_fine_trace(instance, ride, seed1_csv, design, fine_version):
    """The events located in the dense output of a 10 s doStep against those of a ride in
    0.1 ms doSteps, whose integrator steps are all that short (under version 1 the events
    between its points are linear in time): counts within 1, zone times within 0.5 ms,
    minima within 1e-3 (measured: at most 1.2e-4 s and 7e-5)."""
    one_step = ride(design, 2)
    fine = fine_trace_events(instance(), seed1_csv, design, fine_version)
    for name in EVENT_COUNTS:
        assert abs(one_step[name] - fine[name]) <= 1, (name, one_step[name], fine[name])
    for name in EVENT_TIMES:
        assert one_step[name] == pytest.approx(fine[name], abs=5e-4), name
    for name in ("min_x1", "min_x2"):
        assert one_step[name] == pytest.approx(fine[name], abs=1e-3), name
    for name, count in CONVERGED[design].items():
        assert abs(fine[name] - count) <= 1, name                     # the fine trace sees them too
