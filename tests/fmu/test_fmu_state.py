"""The FMU state: a versioned, checksummed byte form and validation on every restore.
A bad state must give fmi2Error with a reason, leave the instance as it was and leak nothing."""
from __future__ import annotations

import ctypes
import math

import pytest
from fmpy.fmi2 import fmi2FMUstate

from orchestrator import terrain

from .fmi_helpers import (ERROR, OK, PHASE_INSTANTIATED, PHASE_STEP_COMPLETE, STATE_FORMAT_VERSION,
                          StateLayout, call, fnv1a64)

STEP = 0.1


@pytest.fixture(scope="module")
def layout() -> StateLayout:
    return StateLayout()


@pytest.fixture(scope="module")
def other_tables(tmp_path_factory):
    """Two tables unlike seed 3's: same row count other heights (seed 4), and fewer rows."""
    directory = tmp_path_factory.mktemp("other_tables")
    time, height = terrain.table(4)
    same_rows = terrain.write_table(directory / "seed4.csv", time, height)
    time, height = terrain.table(3)
    fewer_rows = terrain.write_table(directory / "seed3_half.csv", time[: len(time) // 2],
                                     height[: len(height) // 2])
    return same_rows, fewer_rows


def output_names(inst) -> list[str]:
    return [v.name for v in inst.unzipped.description.modelVariables if v.causality == "output"]


def outputs(inst) -> list:
    return [inst.get(name) for name in output_names(inst)]


def running(instance, table, until=0.5, **values):
    """An instance on the table (with values set), stepped to `until`."""
    inst = instance()
    assert inst.start(terrain_file=str(table), **values) == OK
    assert inst.step(0.0, until) == OK
    return inst


def serialized(inst) -> bytes:
    state = inst.slave.getFMUState()
    data = inst.slave.serializeFMUState(state)
    inst.slave.freeFMUState(state)
    return data


def deserialize(inst, data: bytes):
    state = fmi2FMUstate()
    return call(inst.slave.deserializeFMUState, data, state), state


def assert_runs_like_a_fresh_instance(inst, instance, table, t=0.5, **values):
    """inst, at time t of a run on table (with values set), continues exactly as an
    undisturbed run."""
    reference = running(instance, table, t, **values)
    assert inst.step(t, 0.5) == OK and reference.step(t, 0.5) == OK
    assert outputs(inst) == outputs(reference)


@pytest.mark.parametrize("version, dimension", [(1, 6), (2, 4)])
def test_layout_matches_the_serialized_bytes(instance, terrain_csv, layout, version, dimension):
    inst = running(instance, terrain_csv[0], solver_version=version)
    data = serialized(inst)
    assert len(data) == layout.size
    assert layout.read(data, "magic") == b"QBFMUST\0"
    assert layout.read(data, "version") == STATE_FORMAT_VERSION and layout.read(data, "size") == layout.size
    assert layout.read(data, "guid").rstrip(b"\0").decode() == inst.unzipped.description.guid
    assert layout.read(data, "phase") == PHASE_STEP_COMPLETE and layout.read(data, "started") == 1
    assert layout.read(data, "k1") == 6000.0 and layout.read(data, "max_steps") == 1000000
    assert layout.read(data, "solver_version") == version
    # version 1 integrates the objectives as integrator states, version 2 beside them
    assert (layout.read(data, "n"), layout.read(data, "n_controlled")) == (dimension, 4)
    integral = layout.read(data, "y4") if version == 1 else layout.read(data, "int_gap")
    assert integral == inst.get("int_gap") > 0
    assert layout.read(data, "t") == 0.5 and layout.read(data, "y0") == inst.get("y1")
    assert layout.read(data, "table_in_use") == 1 and layout.read(data, "table_rows") == len(terrain_csv[1])
    assert layout.read(data, "terrain_file_hash") == fnv1a64(str(terrain_csv[0]).encode())
    assert (layout.read(data, "stop_time_defined"), layout.read(data, "stop_time")) == (0, 0.0)
    assert layout.resealed(data) == data                     # the checksum is FNV-1a 64


def test_format_version_5_carries_the_stop_time(instance, terrain_csv, layout):
    inst = instance()
    assert inst.start(terrain_file=str(terrain_csv[0]), stop_time=7.5) == OK
    data = serialized(inst)
    assert STATE_FORMAT_VERSION == 5 and layout.read(data, "version") == 5
    assert (layout.read(data, "stop_time_defined"), layout.read(data, "stop_time")) == (1, 7.5)
    status, state = deserialize(inst, layout.patched(data, "version", 4))
    assert status == ERROR and "state format version 4, this build reads version 5" in inst.log_text()


def test_a_state_of_the_other_solver_version_is_refused(instance, terrain_csv, layout):
    inst = running(instance, terrain_csv[0])
    status, state = deserialize(inst, layout.patched(serialized(inst), "solver_version", 1))
    assert status == ERROR and state.value is None
    assert "integrator dimensions 4/4, expected 6/4 for solver version 1" in inst.log_text()


@pytest.mark.parametrize("field, value", [("int_gap", -1e-9), ("int_a1_sq", math.nan)])
def test_negative_or_non_finite_integrals_are_refused(instance, terrain_csv, layout, field, value):
    inst = running(instance, terrain_csv[0])
    status, state = deserialize(inst, layout.patched(serialized(inst), field, value))
    assert status == ERROR and "objective integrals" in inst.log_text()


@pytest.mark.parametrize("field, value", [("n", 100), ("n", 7), ("n", -1), ("n_controlled", 8),
                                          ("n_controlled", 0)])
def test_changed_dimension_field_is_refused(instance, terrain_csv, layout, field, value):
    inst = running(instance, terrain_csv[0])
    status, state = deserialize(inst, layout.patched(serialized(inst), field, value))
    assert status == ERROR and state.value is None
    assert "integrator dimensions" in inst.log_text()
    assert_runs_like_a_fresh_instance(inst, instance, terrain_csv[0])


@pytest.mark.parametrize("version", [1, 2])
def test_every_bit_flip_and_byte_inversion_is_refused(instance, terrain_csv, layout, version):
    inst = running(instance, terrain_csv[0], solver_version=version)
    data = serialized(inst)
    for offset in range(len(data)):
        for mask in [1 << bit for bit in range(8)] + [0xFF]:
            corrupt = bytearray(data)
            corrupt[offset] ^= mask
            status, state = deserialize(inst, bytes(corrupt))
            assert status == ERROR and state.value is None, (offset, mask)
    assert len(inst.messages) == 9 * len(data)
    assert all(m.startswith("fmi2DeSerializeFMUstate: ") for _, _, m in inst.messages)
    assert_runs_like_a_fresh_instance(inst, instance, terrain_csv[0], solver_version=version)


STATE_SIZE = StateLayout().size


@pytest.mark.parametrize("length", [0, 8, 55, 64, STATE_SIZE - 1, STATE_SIZE + 1, 1000])
def test_wrong_lengths_are_refused(instance, terrain_csv, layout, length):
    inst = running(instance, terrain_csv[0])
    data = serialized(inst)
    status, _ = deserialize(inst, (data * 3)[:length])
    assert status == ERROR
    assert_runs_like_a_fresh_instance(inst, instance, terrain_csv[0])


NAN, INF = float("nan"), float("inf")


@pytest.mark.parametrize("field, value, reason", [
    ("phase", 0, "phase field 0"), ("phase", 3, "phase field 3"), ("phase", 256, "phase field 256"),
    ("phase", 64, "phase 64 does not belong"), ("interface", 3, "interface field 3"),
    ("me_x0", math.nan, "Model Exchange state"), ("me_rim_strikes", -1, "Model Exchange event counts"),
    ("started", 2, "started flag"), ("started", 0, "needs a started run"),
    ("start_time", INF, "start time"),
    ("k1", -1.0, "parameter k1"), ("m1", NAN, "parameter m1"), ("v_cross_C", 1.0, "parameter v_cross_C"),
    ("abs_tol", 0.0, "parameter abs_tol"), ("start_mode", 2, "parameter start_mode"),
    ("max_steps", 0, "parameter max_steps"), ("max_steps", -7, "parameter max_steps"),
    ("rtol", 1.0, "relative tolerance"), ("rtol", 0.0, "relative tolerance"), ("rtol", NAN, "relative tolerance"),
    ("table_in_use", 2, "table flag"), ("table_cursor", 10**12, "table cursor"),
    ("y_ground", NAN, "ground input"), ("input_time", -INF, "ground input"),
    ("t", INF, "integrator time"), ("y0", NAN, "state[0]"), ("y5", INF, "state[5]"),
    ("f0_3", -INF, "derivative[3]"), ("h", -1e-3, "integrator step"), ("h", NAN, "integrator step"),
    ("f0_valid", 2, "derivative flag"), ("previous_error", 0.0, "error memory"),
    ("n_accepted", -1, "step counters"), ("n_rejected", -(2**63), "step counters"),
    ("stop_time_defined", 2, "stop time flag 2"), ("stop_time", 1.0, "stop time 1 is not"),
    ("version", 1, "format version 1"), ("size", 500, "says it is 500 bytes"),
    ("guid", b"{00000000-0000-0000-0000-000000000000}", "another build"),
    ("magic", b"QBSNAP1\0", "not a state serialized by this FMU build"),
])
def test_fields_are_checked_behind_the_checksum(instance, terrain_csv, layout, field, value, reason):
    inst = running(instance, terrain_csv[0])
    status, state = deserialize(inst, layout.patched(serialized(inst), field, value))
    assert status == ERROR and state.value is None
    assert reason in inst.log_text()
    assert_runs_like_a_fresh_instance(inst, instance, terrain_csv[0])


INT64_MAX, INT64_MIN, CEILING = 2**63 - 1, -2**63, 2**53
COUNTERS = {"n_accepted": "step counters", "n_rejected": "step counters", "rim_strikes": "event counts",
            "bottom_outs": "event counts", "top_outs": "event counts",
            "me_rim_strikes": "Model Exchange event counts", "me_top_outs": "Model Exchange event counts"}


@pytest.mark.parametrize("value", [INT64_MAX, INT64_MAX - 1, CEILING + 1, INT64_MIN, INT64_MIN + 1, -1])
@pytest.mark.parametrize("field", list(COUNTERS))
def test_counters_beyond_the_ceiling_are_refused(instance, terrain_csv, layout, field, value):
    """Resealed, a counter near INT64_MAX would overflow as the run counts on (undefined
    behaviour): the state is refused, with the ceiling named."""
    inst = running(instance, terrain_csv[0])
    status, state = deserialize(inst, layout.patched(serialized(inst), field, value))
    assert status == ERROR and state.value is None
    assert f"{COUNTERS[field]} " in inst.log_text() and f"are not within 0 to {CEILING}" in inst.log_text()
    assert_runs_like_a_fresh_instance(inst, instance, terrain_csv[0])


def test_counters_at_the_ceiling_are_restored_and_count_on(instance, terrain_csv, layout):
    inst = running(instance, terrain_csv[0])
    data = layout.patched(layout.patched(serialized(inst), "n_accepted", CEILING), "top_outs", CEILING)
    status, state = deserialize(inst, data)
    assert status == OK and call(inst.slave.setFMUState, state) == OK
    assert inst.step(0.5, 0.5) == OK
    after = serialized(inst)
    assert layout.read(after, "n_accepted") > CEILING and layout.read(after, "top_outs") >= CEILING
    inst.slave.freeFMUState(state)


def test_corrupted_checksum_is_named(instance, terrain_csv, layout):
    inst = running(instance, terrain_csv[0])
    status, _ = deserialize(inst, layout.patched(serialized(inst), "k1", 5000.0, reseal=False))
    assert status == ERROR and "checksum mismatch" in inst.log_text()


def test_phase_zero_state_is_refused_and_the_instance_stays_usable(instance, terrain_csv, layout):
    inst = running(instance, terrain_csv[0])
    good = inst.slave.getFMUState()
    status, _ = deserialize(inst, layout.patched(serialized(inst), "phase", 0))
    assert status == ERROR
    assert call(inst.slave.setFMUState, good) == OK
    assert call(inst.slave.freeFMUState, good) == OK and good.value is None
    assert call(inst.slave.reset) == OK
    assert inst.start(terrain_file=str(terrain_csv[0])) == OK
    assert inst.step(0.0, 0.5) == OK


def test_state_before_initialization_round_trips(instance, layout):
    """An unstarted instance's solver is still blank (dimension 0): that state is valid."""
    inst = instance()
    assert inst.set(k1=5000.0) == OK
    data = serialized(inst)
    assert layout.read(data, "phase") == PHASE_INSTANTIATED and layout.read(data, "n") == 0
    status, state = deserialize(inst, data)
    assert status == OK
    assert call(inst.slave.setFMUState, state) == OK
    inst.slave.freeFMUState(state)
    assert inst.start() == OK and inst.get("k1") == 5000.0


def test_foreign_in_memory_states_are_refused(instance, terrain_csv):
    inst, other = running(instance, terrain_csv[0]), running(instance, terrain_csv[0])
    zeros = ctypes.create_string_buffer(4096)
    fake = fmi2FMUstate(ctypes.addressof(zeros))
    assert call(inst.slave.setFMUState, fake) == ERROR
    assert "not a live FMU state of this instance" in inst.log_text()
    assert call(inst.slave.freeFMUState, fake) == ERROR and fake.value == ctypes.addressof(zeros)
    theirs = other.slave.getFMUState()
    assert call(inst.slave.setFMUState, theirs) == ERROR
    assert call(inst.slave.freeFMUState, theirs) == ERROR
    assert "belongs to another instance" in inst.log_text()
    other.slave.freeFMUState(theirs)
    assert_runs_like_a_fresh_instance(inst, instance, terrain_csv[0])


def test_serialized_bytes_hold_no_pointers(instance, terrain_csv):
    """Two instances in the same state give the same bytes: no heap address is written."""
    a, b = running(instance, terrain_csv[0]), running(instance, terrain_csv[0])
    assert serialized(a) == serialized(b)


@pytest.mark.parametrize("which", ["same rows, other heights", "fewer rows"])
def test_state_saved_with_one_table_is_refused_with_another(instance, terrain_csv, other_tables, which):
    table_a, table_b = terrain_csv[0], other_tables[0 if which.startswith("same") else 1]
    saver = running(instance, table_a)
    state = saver.slave.getFMUState()
    data = saver.slave.serializeFMUState(state)
    reference = running(instance, table_a)
    assert reference.step(0.5, 0.5) == OK
    expected = outputs(reference)

    elsewhere = running(instance, table_b)
    status, restored = deserialize(elsewhere, data)
    assert status == OK
    assert call(elsewhere.slave.setFMUState, restored) == ERROR
    assert f"saved with a terrain table of {len(terrain_csv[1])} rows" in elsewhere.log_text()
    assert "but this instance has a table of" in elsewhere.log_text()
    elsewhere.slave.freeFMUState(restored)

    # The saving instance itself, after switching to table B.
    assert call(saver.slave.reset) == OK
    assert saver.start(terrain_file=str(table_b)) == OK
    assert call(saver.slave.setFMUState, state) == ERROR
    saver.slave.freeFMUState(state)

    same = running(instance, table_a, 0.1)
    status, restored = deserialize(same, data)
    assert call(same.slave.setFMUState, restored) == OK
    same.slave.freeFMUState(restored)
    assert same.step(0.5, 0.5) == OK and outputs(same) == expected


def test_state_is_refused_where_terrain_file_names_another_table(instance, terrain_csv, other_tables):
    """Set another terrain_file and restore an older state: the instance still holds the old
    table (the new one loads at the next start), so the ride would go on over it while
    terrain_file named the new one. The state is refused instead, and restored once
    terrain_file names its table again."""
    table_a, table_b = str(terrain_csv[0]), str(other_tables[0])
    inst = running(instance, table_a)
    state = inst.slave.getFMUState()
    reference = running(instance, table_a)
    assert reference.step(0.5, 0.5) == OK
    assert call(inst.slave.reset) == OK
    assert inst.set(terrain_file=table_b) == OK
    assert call(inst.slave.enterInitializationMode) == OK
    assert call(inst.slave.setFMUState, state) == ERROR
    assert f"another terrain_file than this instance's '{table_b}'" in inst.log_text()
    assert inst.get("terrain_file").decode() == table_b      # nothing was restored
    assert inst.set(terrain_file=table_a) == OK
    assert call(inst.slave.setFMUState, state) == OK
    assert inst.get("terrain_file").decode() == table_a
    assert inst.step(0.5, 0.5) == OK and outputs(inst) == outputs(reference)
    inst.slave.freeFMUState(state)


def test_terrain_file_compares_as_text(instance, terrain_csv, layout):
    """The same table named another way (here with a redundant ./) is another terrain_file:
    a state names the text the host set, which is what fmi2GetString reports."""
    path = terrain_csv[0]
    data = serialized(running(instance, path))
    other = running(instance, f"{path.parent}/./{path.name}")
    status, state = deserialize(other, data)
    assert status == OK and call(other.slave.setFMUState, state) == ERROR
    assert "another terrain_file" in other.log_text()
    other.slave.freeFMUState(state)


def test_state_with_a_table_is_refused_where_none_is_loaded(instance, terrain_csv):
    data = serialized(running(instance, terrain_csv[0]))
    bare = instance()
    assert bare.start() == OK
    status, restored = deserialize(bare, data)
    assert call(bare.slave.setFMUState, restored) == ERROR
    assert "but this instance has no table loaded" in bare.log_text()
    bare.slave.freeFMUState(restored)


@pytest.mark.parametrize("values, reason", [
    (dict(spring_length=1e308, tire_thickness=1e308, start_mode=1), "initial state is not finite"),
    (dict(g=1e200, start_mode=1), "initial derivative is not finite"),     # a1^2 overflows
])
def test_extreme_parameters_are_an_error_at_initialization(instance, values, reason):
    inst = instance()
    assert inst.start(**values) == ERROR
    assert reason in inst.log_text()
    assert call(inst.slave.reset) == OK
    assert inst.start() == OK and inst.step(0.0, 0.1) == OK


def test_steps_shorter_than_the_step_floor_succeed(instance, terrain_csv):
    inst = instance()
    assert inst.start(terrain_file=str(terrain_csv[0])) == OK
    assert inst.step(0.0, 1e-15) == OK                       # the first step
    assert inst.step(1e-15, 0.1) == OK                       # and a normal one after it
    t = 1e-15 + 0.1
    assert inst.step(t, 1e-16) == OK                         # mid-run
    assert inst.step(t + 1e-16, 0.1) == OK
    assert all(math.isfinite(v) for v in outputs(inst))


def ground(k: int) -> float:
    return 0.02 * math.sin(0.7 * k)


def step_with_input(inst, k: int) -> list:
    assert inst.set(y_ground=ground(k)) == OK
    assert call(inst.slave.setRealInputDerivatives, [inst.vr("y_ground")], [1], [0.1 * math.cos(k)]) == OK
    assert inst.step(k * STEP, STEP) == OK
    return outputs(inst)


@pytest.mark.parametrize("version", [1, 2])
@pytest.mark.parametrize("source", ["table", "input"])
def test_round_trip_continues_bit_identically(instance, terrain_csv, source, version):
    table = str(terrain_csv[0]) if source == "table" else ""

    def advance(inst, k):
        if source == "input":
            return step_with_input(inst, k)
        assert inst.step(k * STEP, STEP) == OK
        return outputs(inst)

    uninterrupted = instance()
    assert uninterrupted.start(terrain_file=table, solver_version=version) == OK
    expected = [advance(uninterrupted, k) for k in range(20)]
    assert expected[-1] != expected[9]

    inst = instance()
    assert inst.start(terrain_file=table, solver_version=version) == OK
    for k in range(10):
        advance(inst, k)
    state = inst.slave.getFMUState()
    data = inst.slave.serializeFMUState(state)
    for k in range(10, 15):                                  # wander off
        advance(inst, k)
    address = state.value
    assert call(inst.slave.fmi2GetFMUstate, inst.slave.component, ctypes.byref(state)) == OK
    assert state.value == address                            # a state is reused in place
    status, restored = deserialize(inst, data)
    assert status == OK
    inst.slave.deserializeFMUState(data, state)              # into the reused state as well
    inst.slave.setFMUState(state)
    assert [advance(inst, k) for k in range(10, 20)] == expected[10:]
    inst.slave.setFMUState(restored)
    assert [advance(inst, k) for k in range(10, 20)] == expected[10:]
    inst.slave.freeFMUState(state)
    inst.slave.freeFMUState(restored)


@pytest.mark.parametrize("saved_version, other_version", [(1, 2), (2, 1)])
def test_a_state_carries_its_solver_version(instance, terrain_csv, saved_version, other_version):
    """Restored into an instance running the other version, a state continues in its own."""
    saver = running(instance, terrain_csv[0], solver_version=saved_version)
    data = serialized(saver)
    assert saver.step(0.5, 0.5) == OK
    expected = outputs(saver)
    other = running(instance, terrain_csv[0], solver_version=other_version)
    assert other.step(0.5, 0.5) == OK
    assert outputs(other) != expected                       # the versions do differ here
    status, state = deserialize(other, data)
    assert status == OK and call(other.slave.setFMUState, state) == OK
    other.slave.freeFMUState(state)
    assert other.get("solver_version") == saved_version
    assert other.step(0.5, 0.5) == OK and outputs(other) == expected
