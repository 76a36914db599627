"""The FMI 3.0 FMU: built from the same sources and variable list as the FMI 2.0 one,
valid for fmpy, and its Co-Simulation bit for bit the FMI 2.0 Co-Simulation."""
from __future__ import annotations

import ctypes
import subprocess
import sys
import zipfile
from pathlib import Path
from xml.etree import ElementTree as ET

import numpy as np
import pandas as pd
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi3 import FMU3Model, FMU3Slave
from fmpy.validation import validate_fmu

import build_fmu

from . import fmi_runs


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    return fmi_runs.terrain_tables(tmp_path_factory.mktemp("fmi3_terrain"))


@pytest.mark.slow
def test_both_fmus_pass_fmpy_validation_and_the_schema(fmu_path, fmu3_path):
    for path, version in ((fmu_path, "2.0"), (fmu3_path, "3.0")):
        assert validate_fmu(str(path)) == []
        description = read_model_description(str(path), validate=True)
        assert description.fmiVersion == version


def test_fmi3_declares_model_exchange_and_co_simulation_with_state_handling(fmu3_path):
    description = read_model_description(str(fmu3_path))
    me, cs = description.modelExchange, description.coSimulation
    assert me.modelIdentifier == cs.modelIdentifier == build_fmu.MODEL_IDENTIFIER
    for interface in (me, cs):
        assert interface.canGetAndSetFMUstate and interface.canSerializeFMUstate
    assert cs.canHandleVariableCommunicationStepSize
    assert description.guid == build_fmu.source_guid()    # instantiationToken: the sources' GUID


def test_fmi3_variables_are_the_fmi2_variables_plus_time(fmu_path, fmu3_path):
    fmi2 = read_model_description(str(fmu_path)).modelVariables
    fmi3 = read_model_description(str(fmu3_path)).modelVariables
    independent = [v for v in fmi3 if v.causality == "independent"]
    assert [v.name for v in independent] == ["time"]
    assert independent[0].valueReference not in {v.valueReference for v in fmi2}
    rest = [v for v in fmi3 if v.causality != "independent"]
    types = {"Real": "Float64", "Integer": "Int32", "String": "String"}
    assert [(v.name, v.valueReference, types[v.type], v.causality, v.variability, v.unit, v.start)
            for v in fmi2] == \
           [(v.name, v.valueReference, v.type, v.causality, v.variability, v.unit, v.start) for v in rest]
    derivatives2 = {v.name: v.derivative.name for v in fmi2 if v.derivative}
    derivatives3 = {v.name: v.derivative.name for v in rest if v.derivative}
    assert derivatives2 == derivatives3 == {d: s for s, d in build_fmu.parse_variables().states}


def test_each_fmu_carries_its_own_layer_and_the_shared_core(fmu_path, fmu3_path):
    names2 = set(zipfile.ZipFile(fmu_path).namelist())
    names3 = set(zipfile.ZipFile(fmu3_path).namelist())
    core = {f"sources/{s}" for s in build_fmu.CORE_SOURCES}
    assert core | {"sources/fmi2_functions.c"} <= names2 and "sources/fmi3_functions.c" not in names2
    assert core | {"sources/fmi3_functions.c", "sources/buildDescription.xml"} <= names3
    assert "sources/fmi2_functions.c" not in names3
    build = ET.fromstring(zipfile.ZipFile(fmu3_path).read("sources/buildDescription.xml"))
    assert [f.get("name") for f in build.iter("SourceFile")] == build_fmu.FMI3_C_SOURCES
    assert any(n.startswith("binaries/x86_64-linux/") for n in names3)


@pytest.mark.slow
def test_fmi3_rebuild_is_byte_identical(tmp_path):
    first = build_fmu.build(tmp_path / "a.fmu", check=False, fmi_version=3).read_bytes()
    second = build_fmu.build(tmp_path / "b.fmu", check=False, fmi_version=3).read_bytes()
    assert first == second


@pytest.mark.slow
def test_build_script_writes_the_fmi3_fmu(tmp_path):
    out = tmp_path / "cli.fmu"
    result = subprocess.run([sys.executable, str(build_fmu.ROOT / "build_fmu.py"), "--fmi-version", "3",
                             "--out", str(out), "--no-validate"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert read_model_description(str(out)).fmiVersion == "3.0"


STEP_PLANS = {"one step": (fmi_runs.RUN_TIME,),
              "varying steps": (0.001, 0.25, 1.749, 3.0, 0.5, 4.5)}   # sums to 10 s


@pytest.fixture(scope="module")
def co_simulations(fmu_path, fmu3_path, tmp_path_factory):
    """One long-lived Co-Simulation instance of each FMU, reset between runs."""
    runs = {name: fmi_runs.CoSimulation(path, tmp_path_factory.mktemp(name))
            for name, path in (("fmi2", fmu_path), ("fmi3", fmu3_path))}
    yield runs
    for run in runs.values():
        run.free()


def both_fmus(co_simulations, values, steps) -> tuple[dict, dict]:
    return tuple(co_simulations[name].run(values, steps, fmi_runs.ALL_RESULTS) for name in ("fmi2", "fmi3"))


@pytest.mark.parametrize("solver_version", [1, 2])
@pytest.mark.parametrize("plan", list(STEP_PLANS))
@pytest.mark.parametrize("design_name", ["default", "best", "soft"])
@pytest.mark.parametrize("seed", fmi_runs.SEEDS)
def test_fmi3_co_simulation_is_bitwise_fmi2_co_simulation(co_simulations, tables, seed, design_name, plan,
                                                          solver_version):
    values = {**fmi_runs.start_values(design_name, tables[seed]), "solver_version": solver_version}
    fmi2, fmi3 = both_fmus(co_simulations, values, STEP_PLANS[plan])
    for name, value in fmi2.items():
        if isinstance(value, float):
            assert fmi3[name].hex() == value.hex(), name
    assert fmi3 == fmi2 and fmi2["n_steps"] > 0
    if design_name == "soft":
        assert fmi2["rim_strikes"] > 0 and fmi2["bottom_outs"] > 0      # the events are compared too


@pytest.mark.parametrize("seed", fmi_runs.SEEDS)
def test_both_fmus_ride_version_2_by_default(co_simulations, tables, seed):
    """Without solver_version set, each FMU rides version 2, not version 1 (and a reset after
    a version 1 ride restores the start value 2)."""
    values = fmi_runs.start_values("soft", tables[seed])
    version_1 = both_fmus(co_simulations, {**values, "solver_version": 1}, STEP_PLANS["one step"])
    default = both_fmus(co_simulations, values, STEP_PLANS["one step"])
    assert default == both_fmus(co_simulations, {**values, "solver_version": 2}, STEP_PLANS["one step"])
    assert version_1[0] != default[0] and version_1[1] != default[1]


@pytest.mark.parametrize("solver_version", [1, 2])
def test_fmi3_state_serialization_resumes_the_run_exactly(fmu3_path, tables, tmp_path, solver_version):
    run = fmi_runs.CoSimulation(fmu3_path, tmp_path / "fmi3")
    slave = run.slave
    try:
        run.run({**fmi_runs.start_values("soft", tables[1]), "solver_version": solver_version}, steps=(1.0,))
        live = slave.getFMUState()
        saved = slave.serializeFMUState(live)
        slave.freeFMUState(live)
        slave.doStep(1.0, 1.0)
        first = {name: run._get(name) for name in fmi_runs.ALL_RESULTS}
        assert first["rim_strikes"] > 0
        state = slave.deserializeFMUState(saved)
        slave.setFMUState(state)
        slave.doStep(1.0, 1.0)
        assert {name: run._get(name) for name in fmi_runs.ALL_RESULTS} == first
        slave.freeFMUState(state)
    finally:
        run.free()


@pytest.mark.slow
def test_fmi3_sources_compile_on_their_own_with_fmpy(fmu3_path, tmp_path):
    """A user on another platform: strip the binary, `fmpy compile` from buildDescription.xml."""
    source_only = tmp_path / "source_only.fmu"
    with zipfile.ZipFile(fmu3_path) as original, zipfile.ZipFile(source_only, "w") as copy:
        for item in original.infolist():
            if not item.filename.startswith("binaries/"):
                copy.writestr(item, original.read(item))
    fmpy = Path(sys.executable).with_name("fmpy")
    result = subprocess.run([str(fmpy), "compile", str(source_only)], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    out = tmp_path / "out.csv"
    result = subprocess.run([str(fmpy), "simulate", str(source_only), "--start-values", "terrain_file",
                             "demo_terrain.csv", "--stop-time", "0.5", "--output-file", str(out)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert np.isfinite(pd.read_csv(out)["int_a1_sq"].iloc[-1])


# ---- What a strict importer relies on, through FMI 3.0 ---------------------------------------

class Logged:
    """An FMI 3.0 instance of either interface with its log kept: (status, category, message)."""

    def __init__(self, fmu3_path, directory, interface):
        description = read_model_description(str(fmu3_path))
        self.variables = {v.name: v for v in description.modelVariables}
        self.messages = []
        kind = FMU3Model if interface == "ModelExchange" else FMU3Slave
        self.fmu = kind(guid=description.guid, unzipDirectory=extract(str(fmu3_path), str(directory)),
                        modelIdentifier="QuarterBike", instanceName="logged")
        self.fmu.instantiate(logMessage=self._log)

    def _log(self, environment, status, category, message):
        self.messages.append((status, category.decode(), message.decode()))

    def status(self, function, *args, **kwargs) -> int:
        try:
            function(*args, **kwargs)
        except FMICallException as error:
            return error.status
        return 0

    def set(self, name, value) -> int:
        v = self.variables[name]
        setter = self.fmu.setFloat64 if v.type == "Float64" else self.fmu.setInt32
        return self.status(setter, [v.valueReference], [value])

    def free(self):
        self.fmu.freeInstance()


@pytest.fixture
def logged(fmu3_path, tmp_path):
    made = []

    def make(interface="CoSimulation"):
        made.append(Logged(fmu3_path, tmp_path / f"logged{len(made)}", interface))
        return made[-1]

    yield make
    for instance in made:
        instance.free()


def test_fmi3_do_step_past_the_stop_time_is_an_error(logged):
    cs = logged()
    assert cs.status(cs.fmu.enterInitializationMode, startTime=1.0, stopTime=0.5) == 3
    assert "stop time 0.5 must be finite and not before the start time 1" in cs.messages[-1][2]
    cs.fmu.enterInitializationMode(stopTime=1.0)
    cs.fmu.exitInitializationMode()
    t = 0.0
    for _ in range(10):
        cs.fmu.doStep(t, 0.1)
        t += 0.1
    assert cs.status(cs.fmu.doStep, t, 1e-3) == 3
    assert cs.messages[-1][:2] == (3, "logStatusError") and "past the stop time 1 s" in cs.messages[-1][2]
    cs.fmu.doStep(t, 1.0 - t)                                 # the rest of the way


def test_fmi3_set_time_past_the_stop_time_is_an_error(logged):
    me = logged("ModelExchange")
    me.fmu.enterInitializationMode(stopTime=0.5)
    me.fmu.exitInitializationMode()
    me.fmu.updateDiscreteStates()
    me.fmu.enterContinuousTimeMode()
    me.fmu.setTime(0.5)
    assert me.status(me.fmu.setTime, 0.5001) == 3
    assert me.messages[-1][:2] == (3, "logStatusError")
    assert me.messages[-1][2].startswith("fmi3SetTime: time 0.5000999")


def test_fmi3_model_exchange_refuses_the_co_simulation_functions(logged):
    me = logged("ModelExchange")
    me.fmu.enterInitializationMode()
    me.fmu.exitInitializationMode()
    dll, c = me.fmu.dll, ctypes.c_void_p(me.fmu.component)
    flag, time = ctypes.c_bool(), ctypes.c_double()
    calls = {"fmi3DoStep": lambda: dll.fmi3DoStep(c, ctypes.c_double(0.0), ctypes.c_double(0.1), ctypes.c_bool(True),
                                                  *[ctypes.byref(flag)] * 3, ctypes.byref(time)),
             "fmi3EnterStepMode": lambda: dll.fmi3EnterStepMode(c),
             "fmi3GetOutputDerivatives": lambda: dll.fmi3GetOutputDerivatives(c, None, ctypes.c_size_t(0), None,
                                                                              None, ctypes.c_size_t(0))}
    for name, function in calls.items():
        assert function() == 3, name
        assert me.messages[-1] == (3, "logStatusError",
                                   f"{name}: a Co-Simulation function, but this instance is Model Exchange")


def test_fmi3_every_declared_bound_is_accepted_and_the_value_just_outside_refused(fmu3_path, logged):
    from .test_interface import bound_cases
    cs = logged()
    cases = list(bound_cases(fmu3_path))
    assert len(cases) >= 20
    for name, key, text, bound, outside in cases:
        assert cs.set(name, bound) == 0, (name, key, text)
        if outside is not None:
            assert cs.set(name, outside) == 3, (name, key, outside)
            assert text in cs.messages[-1][2]


def test_fmi3_y_ground_names_no_fmi2_function(fmu_path, fmu3_path):
    fmi2 = {v.name: v.description for v in read_model_description(str(fmu_path)).modelVariables}
    fmi3 = {v.name: v.description for v in read_model_description(str(fmu3_path)).modelVariables}
    assert "fmi2SetRealInputDerivatives" in fmi2["y_ground"]
    assert "fmi2" not in fmi3["y_ground"] and "held over each step" in fmi3["y_ground"]
    assert not any("fmi2" in text for text in fmi3.values())
    assert {n: t for n, t in fmi3.items() if n != "y_ground" and n in fmi2} == \
           {n: t for n, t in fmi2.items() if n != "y_ground"}
