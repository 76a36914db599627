"""The FMU as a library: state machine, argument checks, terrain table errors, FMU state,
independent instances. Every misuse must return fmi2Error with a message, never crash."""
from __future__ import annotations

import ctypes
import math
import os
import zipfile
from xml.etree import ElementTree as ET

import pytest
from fmpy.fmi2 import FMU2Slave, fmi2CallbackFunctions

from .fmi_helpers import DISCARD, ERROR, OK, call


def test_calls_in_the_wrong_state_are_errors(instance):
    inst = instance()
    assert inst.step(0.0, 0.1) == ERROR                      # before initialization
    assert "fmi2DoStep must not be called" in inst.log_text()
    assert inst.start() == OK
    assert inst.set(k1=5000.0) == ERROR                      # fixed parameter after init
    assert "k1" in inst.messages[-1][2]
    assert call(inst.slave.setupExperiment, tolerance=1e-4) == ERROR
    assert call(inst.slave.terminate) == OK
    assert inst.step(0.0, 0.1) == ERROR                      # after terminate


def test_unknown_value_references_and_null_pointers_are_errors(instance):
    inst = instance()
    assert inst.start() == OK
    slave, c = inst.slave, inst.slave.component
    value = (ctypes.c_double * 1)()
    vr = (ctypes.c_uint * 1)(9999)
    assert call(slave.fmi2GetReal, c, vr, 1, value) == ERROR
    assert "value reference 9999" in inst.log_text()
    vr[0] = inst.vr("n_steps")                               # an Integer asked for as Real
    assert call(slave.fmi2GetReal, c, vr, 1, value) == ERROR
    assert call(slave.fmi2GetReal, c, None, 1, value) == ERROR
    assert call(slave.fmi2GetReal, c, vr, 1, None) == ERROR
    assert "null array" in inst.log_text()
    assert call(slave.fmi2GetReal, None, vr, 1, value) == ERROR
    assert call(slave.fmi2GetReal, c, None, 0, None) == OK    # nothing asked, nothing read


@pytest.mark.parametrize("name, value", [("m1", 0.0), ("m2", -5.0), ("travel", 0.0), ("k1", -1.0),
                                         ("b_RL", -0.1), ("v_cross_C", 1.0), ("v_cross_R", 0.0),
                                         ("tire_thickness", float("nan")), ("abs_tol", 0.0),
                                         ("k2", float("inf"))])
def test_unphysical_or_non_finite_parameters_are_rejected(instance, name, value):
    inst = instance()
    assert inst.set(**{name: value}) == ERROR
    assert f"parameter {name}" in inst.log_text()
    assert inst.start() == OK                                # the instance is still usable


@pytest.mark.parametrize("name, value", [("start_mode", 2), ("max_steps", 0)])
def test_out_of_range_integers_are_rejected(instance, name, value):
    inst = instance()
    assert inst.set(**{name: value}) == ERROR
    assert f"parameter {name}" in inst.log_text()


def test_bad_tolerance_and_step_size_are_errors(instance):
    inst = instance()
    assert call(inst.slave.setupExperiment, tolerance=-1.0) == ERROR
    assert inst.start() == OK
    assert inst.step(0.0, 0.0) == ERROR
    assert inst.step(0.5, 0.1) == ERROR                      # not the FMU's current time
    assert "differs from the FMU's time" in inst.log_text()


@pytest.mark.parametrize("content, problem", [
    (None, "cannot open terrain table"),
    ("", "has 0 data rows"),
    ("time,y_ground\n", "has 0 data rows"),
    ("time,y_ground\n0,0\n", "has 1 data rows"),
    ("time,y_ground\n0,0\n0.001,0.1\n0.002,abc\n", "line 4: expected two finite numbers"),
    ("time,y_ground\n0,0\n0.002,0.1\n0.001,0.2\n", "line 4: time 0.001 does not increase"),
    ("0,0\n0.001,0.1\n0.001,0.2\n", "line 3: time 0.001 does not increase"),
    ("time,y_ground\n0,0\n0.001,0.1,7\n", "line 3: expected two finite numbers"),
    ("time,y_ground\n0,0\n0.001,nan\n", "line 3: expected two finite numbers"),
])
def test_malformed_terrain_tables_name_the_file_and_line(instance, tmp_path, content, problem):
    path = tmp_path / "terrain.csv"
    if content is not None:
        path.write_text(content)
    inst = instance()
    assert inst.start(terrain_file=str(path)) == ERROR
    assert problem in inst.log_text()
    assert str(path) in inst.log_text()
    assert call(inst.slave.reset) == OK                      # recoverable: reset and start again
    assert inst.start() == OK


def test_relative_terrain_file_resolves_against_resources(instance):
    inst = instance()
    assert inst.start(terrain_file="demo_terrain.csv") == OK
    assert inst.step(0.0, 1.0) == OK
    assert inst.get("yg") != 0.0


def test_table_is_parsed_once_while_the_file_is_unchanged(instance, tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("time,y_ground\n0,0\n10,-1\n")
    before = path.stat()
    inst = instance()
    assert inst.start(terrain_file=str(path)) == OK
    # Same inode, size and mtime: the file counts as unchanged, so the cached table is
    # used; parsing this text again would fail.
    path.write_text("x" * (before.st_size - 1) + "\n")
    os.utime(path, ns=(before.st_atime_ns, before.st_mtime_ns))
    assert call(inst.slave.reset) == OK
    assert inst.start(terrain_file=str(path)) == OK
    assert inst.step(0.0, 1.0) == OK
    assert inst.get("yg") == pytest.approx(-0.1)


def test_reset_restores_start_values(instance, terrain_csv):
    inst = instance()
    assert inst.start(k1=4400.0, start_mode=1, terrain_file=str(terrain_csv[0])) == OK
    assert inst.step(0.0, 1.0) == OK
    assert call(inst.slave.reset) == OK
    assert call(inst.slave.setupExperiment) == OK
    assert call(inst.slave.enterInitializationMode) == OK
    assert inst.get("k1") == 6000.0 and inst.get("start_mode") == 0
    assert inst.get("terrain_file") == b""
    assert inst.get("int_a1_sq") == 0.0 and inst.get("n_steps") == 0


def test_instances_are_independent(unzipped, terrain_csv):
    path = str(terrain_csv[0])

    def alone(k1):
        inst = unzipped.instance()
        inst.start(k1=k1, terrain_file=path)
        for k in range(10):
            inst.step(k * 0.1, 0.1)
        result = inst.get("y1", "int_a1_sq")
        inst.free()
        return result

    a, b = unzipped.instance("a"), unzipped.instance("b")
    a.start(k1=5000.0, terrain_file=path)
    b.start(k1=8000.0, start_mode=1)
    for k in range(10):                                      # interleaved
        assert a.step(k * 0.1, 0.1) == OK
        assert b.step(k * 0.1, 0.1) == OK
    interleaved = a.get("y1", "int_a1_sq")
    a.free(), b.free()
    assert interleaved == alone(5000.0)


def test_fmu_state_get_set_and_serialize_restore_the_run_exactly(instance, terrain_csv):
    inst = instance()
    assert inst.start(terrain_file=str(terrain_csv[0])) == OK
    assert inst.step(0.0, 2.0) == OK
    state = inst.slave.getFMUState()
    serialized = inst.slave.serializeFMUState(state)
    assert inst.step(2.0, 3.0) == OK
    first = inst.get("y1", "v2", "int_gap", "int_a1_sq", "n_steps")

    inst.slave.setFMUState(state)
    assert inst.step(2.0, 3.0) == OK
    assert inst.get("y1", "v2", "int_gap", "int_a1_sq", "n_steps") == first

    other = instance()
    assert other.start(terrain_file=str(terrain_csv[0])) == OK
    restored = other.slave.deserializeFMUState(serialized)
    other.slave.setFMUState(restored)
    assert other.step(2.0, 3.0) == OK
    assert other.get("y1", "v2", "int_gap", "int_a1_sq", "n_steps") == first
    inst.slave.freeFMUState(state)
    other.slave.freeFMUState(restored)


def test_corrupt_serialized_state_is_rejected(instance):
    inst = instance()
    assert inst.start() == OK
    with pytest.raises(Exception):
        inst.slave.deserializeFMUState(b"not a state at all")
    assert "not a state serialized by this FMU build" in inst.log_text()


def test_integrator_failure_is_a_discard_with_reason_and_time(instance, terrain_csv):
    inst = instance()
    assert inst.start(max_steps=10, terrain_file=str(terrain_csv[0])) == OK
    assert inst.step(0.0, 10.0) == DISCARD
    assert "max_steps" in inst.log_text() and "stopped at t = " in inst.log_text()
    reached = inst.slave.getRealStatus(2)                    # fmi2LastSuccessfulTime
    assert 0.0 < reached < 10.0
    assert inst.get("n_steps") + inst.get("n_rejected") == 10
    assert inst.step(reached, 1.0) == ERROR                  # a failed step cannot go on
    assert call(inst.slave.reset) == OK
    assert inst.start(terrain_file=str(terrain_csv[0])) == OK
    assert inst.step(0.0, 1.0) == OK


def test_pathological_design_fails_quickly_not_hangs(instance, terrain_csv):
    """Almost no damping on a very stiff tire: the run must end with a reason, not hang."""
    inst = instance()
    assert inst.start(b_RH=1e-3, b_RL=1e-3, b_CL=1e-3, b_CH=1e-3, k2=5e9, k1=50.0,
                      max_steps=200000, terrain_file=str(terrain_csv[0])) == OK
    status = inst.step(0.0, 10.0)
    assert status == DISCARD
    assert "stopped at t = " in inst.log_text()


def test_wrong_guid_is_refused(unzipped):
    slave = FMU2Slave(guid="{00000000-0000-0000-0000-000000000000}", unzipDirectory=unzipped.directory,
                      modelIdentifier="QuarterBike", instanceName="wrong")
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave.instantiate()
    slave.freeLibrary()


def test_missing_memory_callbacks_are_refused(unzipped):
    slave = FMU2Slave(guid=unzipped.description.guid, unzipDirectory=unzipped.directory,
                      modelIdentifier="QuarterBike", instanceName="nocallbacks")
    with pytest.raises(Exception, match="Failed to instantiate"):
        slave.instantiate(callbacks=fmi2CallbackFunctions())
    slave.freeLibrary()


# ---- What a strict importer relies on ---------------------------------------------------

def test_do_step_past_the_stop_time_is_an_error_with_a_message(instance):
    inst = instance()
    assert inst.start(stop_time=1.0) == OK
    t = 0.0
    for _ in range(10):                                      # the master sums its steps
        assert inst.step(t, 0.1) == OK
        t += 0.1
    assert t != 1.0                                          # and the sum rounds
    assert inst.step(t, 1e-3) == ERROR
    status, category, message = inst.messages[-1]
    assert (status, category) == (ERROR, "logStatusError")
    assert message.startswith("fmi2DoStep: the step ends at 1.00099") and "past the stop time 1 s" in message
    assert inst.step(t, 1.0 + 2e-8 - t) == ERROR            # just beyond the slack
    assert inst.step(t, 1.0 + 5e-9 - t) == OK               # within it: the rest of the way
    assert inst.slave.getRealStatus(2) == pytest.approx(1.0, abs=1e-8)


def test_a_stop_time_before_the_start_time_is_refused(instance):
    inst = instance()
    assert call(inst.slave.setupExperiment, startTime=1.0, stopTime=0.5) == ERROR
    assert "stop time 0.5 must be finite and not before the start time 1" in inst.log_text()
    assert call(inst.slave.setupExperiment, startTime=1.0, stopTime=1.0) == OK   # an empty run


def test_without_a_stop_time_nothing_changes(instance, terrain_csv):
    """The orchestrator's setup (stopTimeDefined false) steps past any time; a defined stop
    time changes no number of the steps before it."""
    table = str(terrain_csv[0])
    free, bounded = instance(), instance()
    assert free.start(terrain_file=table) == OK and bounded.start(terrain_file=table, stop_time=10.0) == OK
    for k in range(4):
        assert free.step(2.5 * k, 2.5) == OK and bounded.step(2.5 * k, 2.5) == OK
    names = ("int_gap", "int_a1_sq", "n_steps", "rim_strikes", "y1")
    assert free.get(*names) == bounded.get(*names)
    assert free.step(10.0, 2.0) == OK and bounded.step(10.0, 2.0) == ERROR


def test_set_time_past_the_stop_time_is_an_error_in_model_exchange(instance):
    inst = instance(model_exchange=True)
    assert inst.start(stop_time=0.5) == OK
    inst.slave.newDiscreteStates()
    inst.slave.enterContinuousTimeMode()
    assert call(inst.slave.setTime, 0.5) == OK
    assert call(inst.slave.setTime, 0.5 + 5e-9) == OK        # within the slack
    assert call(inst.slave.setTime, 0.5001) == ERROR
    assert "fmi2SetTime: time 0.5000999" in inst.log_text() and "past the stop time 0.5 s" in inst.log_text()
    assert inst.messages[-1][1] == "logStatusError"
    assert call(inst.slave.setTime, 0.25) == OK             # the instance goes on


def _status_call(function, result_type):
    return lambda f, c: f(c, ctypes.c_int(function), ctypes.byref(result_type()))


VR_Y_GROUND, VR_Y1 = 21, 22
CO_SIMULATION_ONLY = {
    "fmi2GetStatus": _status_call(0, ctypes.c_int),               # fmi2DoStepStatus
    "fmi2GetRealStatus": _status_call(2, ctypes.c_double),        # fmi2LastSuccessfulTime
    "fmi2GetIntegerStatus": _status_call(0, ctypes.c_int),
    "fmi2GetBooleanStatus": _status_call(3, ctypes.c_int),        # fmi2Terminated
    "fmi2GetStringStatus": _status_call(1, ctypes.c_char_p),      # fmi2PendingStatus
    "fmi2DoStep": lambda f, c: f(c, ctypes.c_double(0.0), ctypes.c_double(0.1), ctypes.c_int(1)),
    "fmi2CancelStep": lambda f, c: f(c),
    "fmi2SetRealInputDerivatives": lambda f, c: f(c, ctypes.byref(ctypes.c_uint(VR_Y_GROUND)), ctypes.c_size_t(1),
                                                  ctypes.byref(ctypes.c_int(1)), ctypes.byref(ctypes.c_double(0.1))),
    "fmi2GetRealOutputDerivatives": lambda f, c: f(c, ctypes.byref(ctypes.c_uint(VR_Y1)), ctypes.c_size_t(1),
                                                   ctypes.byref(ctypes.c_int(1)), ctypes.byref(ctypes.c_double())),
}


@pytest.mark.parametrize("name", list(CO_SIMULATION_ONLY))
def test_a_model_exchange_instance_refuses_the_co_simulation_functions(instance, name):
    assert (VR_Y_GROUND, VR_Y1) == (instance().vr("y_ground"), instance().vr("y1"))
    me = instance(model_exchange=True)
    assert me.start() == OK                                  # Event Mode after initialization
    assert CO_SIMULATION_ONLY[name](getattr(me.slave.dll, name), ctypes.c_void_p(me.slave.component)) == ERROR
    assert me.messages[-1] == (ERROR, "logStatusError",
                               f"{name}: a Co-Simulation function, but this instance is Model Exchange")
    cs = instance()
    assert cs.start() == OK
    CO_SIMULATION_ONLY[name](getattr(cs.slave.dll, name), ctypes.c_void_p(cs.slave.component))
    assert "this instance is Model Exchange" not in cs.log_text()


def declared_bounds(fmu_path) -> list[tuple[str, str, str, str]]:
    """(name, type, 'min' or 'max', the bound's text) of every bound modelDescription.xml declares."""
    root = ET.fromstring(zipfile.ZipFile(fmu_path).read("modelDescription.xml"))
    bounds = []
    for variable in root.find("ModelVariables"):
        typed = variable[0] if variable.tag == "ScalarVariable" else variable    # FMI 2.0 nests the type
        kind = {"Real": "Real", "Float64": "Real", "Integer": "Integer", "Int32": "Integer"}.get(typed.tag)
        bounds += [(variable.get("name"), kind, key, typed.get(key)) for key in ("min", "max") if key in typed.attrib]
    return bounds


INT32 = (-2**31, 2**31 - 1)


def bound_cases(fmu_path):
    """Each declared bound: the bound (accepted) and the value just outside it (refused)."""
    for name, kind, key, text in declared_bounds(fmu_path):
        inward = -math.inf if key == "min" else math.inf
        if kind == "Real":
            yield name, key, text, float(text), math.nextafter(float(text), inward)
        else:
            outside = int(text) - 1 if key == "min" else int(text) + 1
            yield name, key, text, int(text), outside if INT32[0] <= outside <= INT32[1] else None


def test_every_declared_bound_is_accepted_and_the_value_just_outside_refused(fmu_path, instance):
    inst = instance()
    cases = list(bound_cases(fmu_path))
    assert len(cases) >= 20                                  # every parameter declares a bound
    problems = []
    for name, key, text, bound, outside in cases:
        if inst.set(**{name: bound}) != OK:
            problems.append(f"{name} = its {key} {text} refused")
        if outside is None:
            continue
        before = len(inst.messages)
        if inst.set(**{name: outside}) != ERROR:
            problems.append(f"{name} = {outside!r}, outside its {key} {text}, accepted")
        elif text not in inst.messages[before][2]:
            problems.append(f"the refusal of {name} = {outside!r} does not name {key} {text}: "
                            f"{inst.messages[before][2]}")
    assert problems == []


def test_zero_is_accepted_where_the_minimum_is_zero(fmu_path, instance, terrain_csv):
    zero_allowed = {name for name, kind, key, text in declared_bounds(fmu_path) if key == "min" and text == "0"}
    assert zero_allowed == {"b_RH", "b_RL", "b_CL", "b_CH", "g", "spring_length", "start_mode"}
    inst = instance()
    assert inst.start(terrain_file=str(terrain_csv[0]), spring_length=0.0, b_RL=0.0, b_CH=0.0) == OK
    assert inst.step(0.0, 1.0) == OK and math.isfinite(inst.get("int_a1_sq"))
