"""Model Exchange beside Co-Simulation, in the FMI 2.0 FMU and the FMI 3.0 one: what the
model description declares, and that a run under fmpy's CVode reads the same objectives
and event counts as Co-Simulation."""
from __future__ import annotations

import zipfile
from xml.etree import ElementTree as ET

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi2 import FMU2Model
from fmpy import extract

import build_fmu

from . import fmi_runs


@pytest.fixture(params=[2, 3], ids=["fmi2", "fmi3"])
def any_fmu(request, fmu_path, fmu3_path):
    return fmu_path if request.param == 2 else fmu3_path


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    return fmi_runs.terrain_tables(tmp_path_factory.mktemp("me_terrain"))


def test_fmi2_fmu_declares_model_exchange_beside_co_simulation(fmu_path):
    description = read_model_description(str(fmu_path), validate=True)
    assert description.modelExchange is not None and description.coSimulation is not None
    for interface in (description.modelExchange, description.coSimulation):
        assert interface.modelIdentifier == build_fmu.MODEL_IDENTIFIER
        assert interface.canGetAndSetFMUstate and interface.canSerializeFMUstate
    # Each interface lists the sources that build it (fmpy merges the lists; read the XML).
    root = ET.fromstring(zipfile.ZipFile(fmu_path).read("modelDescription.xml"))
    for tag in ("ModelExchange", "CoSimulation"):
        listed = [f.get("name") for f in root.find(tag).find("SourceFiles")]
        assert listed == build_fmu.C_SOURCES


def test_states_derivatives_and_event_indicators_come_from_the_variable_list(any_fmu):
    info = build_fmu.parse_variables()
    description = read_model_description(str(any_fmu))
    assert [(d.variable.derivative.name, d.variable.name) for d in description.derivatives] == info.states
    assert description.numberOfContinuousStates == 9
    assert [s for s, _ in info.states] == ["y1", "v1", "y2", "v2", "int_gap", "int_a1_sq", "rim_time",
                                           "bottom_time", "airborne_time"]
    assert description.numberOfEventIndicators == len(info.event_indicators) == 4
    if description.fmiVersion.startswith("3"):
        assert [e.variable.name for e in description.eventIndicators] == info.event_indicators


def test_model_exchange_at_rest_on_flat_ground_stays_in_equilibrium(any_fmu):
    """The y_ground input (no table): the static equilibrium start is a fixed point."""
    result = simulate_fmu(str(any_fmu), fmi_type="ModelExchange", stop_time=1.0, output_interval=0.1,
                          relative_tolerance=1e-8, **fmi_runs.ME_UNDER_FMPY,
                          output=["y1", "y2", "a1", "int_gap", "int_a1_sq", "x1", "x2", "rim_strikes"])
    assert np.ptp(result["y1"]) < 1e-9 and np.ptp(result["y2"]) < 1e-9
    assert np.abs(result["a1"]).max() < 1e-6 and result["int_a1_sq"][-1] < 1e-12
    assert result["int_gap"][-1] == 0.0 and result["rim_strikes"][-1] == 0
    assert -1.0 < result["x1"][0] < 0.0 and 0.0 < result["x2"][0] < 1.0


@pytest.mark.slow
def test_model_exchange_follows_the_y_ground_input_like_co_simulation(any_fmu):
    """A smooth bump fed through the input: both interfaces shake the frame alike."""
    t = np.linspace(0.0, 2.0, 2001)
    bump = np.array(list(zip(t, 0.03 * np.sin(np.pi * np.clip(t - 0.5, 0.0, 0.5) / 0.5) ** 2)),
                    dtype=[("time", float), ("y_ground", float)])
    common = dict(stop_time=2.0, output_interval=1e-3, input=bump, output=["int_a1_sq", "yg"])
    cs = simulate_fmu(str(any_fmu), fmi_type="CoSimulation", **common)
    me = simulate_fmu(str(any_fmu), fmi_type="ModelExchange", relative_tolerance=1e-8, **common,
                      **fmi_runs.ME_UNDER_FMPY)
    assert np.abs(me["yg"]).max() == pytest.approx(0.03, rel=1e-3)
    assert cs["int_a1_sq"][-1] > 1.0
    assert me["int_a1_sq"][-1] == pytest.approx(cs["int_a1_sq"][-1], rel=2e-2)


@pytest.mark.slow
@pytest.mark.parametrize("design_name", list(fmi_runs.DESIGNS))
@pytest.mark.parametrize("seed", fmi_runs.SEEDS)
def test_model_exchange_under_cvode_agrees_with_co_simulation(any_fmu, tables, seed, design_name, tmp_path):
    values = fmi_runs.start_values(design_name, tables[seed])
    co_simulation = fmi_runs.CoSimulation(any_fmu, tmp_path / "cs")
    try:
        cs = co_simulation.run(values)
    finally:
        co_simulation.free()
    me = fmi_runs.model_exchange(any_fmu, values)
    gf_cs, rc_cs = fmi_runs.objectives(cs["int_gap"], cs["int_a1_sq"])
    gf_me, rc_me = fmi_runs.objectives(me["int_gap"][-1], me["int_a1_sq"][-1])
    assert gf_me == pytest.approx(gf_cs, rel=1e-3)
    assert rc_me == pytest.approx(rc_cs, rel=1e-3)
    assert me["n_steps"][-1] == 0               # the host integrates
    # Counts agree where no two zone crossings are within 1 ms (Co-Simulation counts on
    # accepted steps of about 4 ms and misses shorter excursions).
    crossings = fmi_runs.zone_crossings(me)
    if crossings.size < 2 or np.diff(crossings).min() >= 1e-3:
        assert [me[name][-1] for name in fmi_runs.COUNTS] == [cs[name] for name in fmi_runs.COUNTS]
    # Every counted entry is a crossing the event indicators stopped at.
    assert sum(me[name][-1] for name in fmi_runs.COUNTS) <= crossings.size + 1


def test_model_exchange_fmu_state_round_trip(fmu_path, terrain_csv, tmp_path):
    """Save at 0.5 s, serialize and deserialize, run on, restore: the same states again."""
    description = read_model_description(str(fmu_path))
    model = FMU2Model(guid=description.guid, unzipDirectory=extract(str(fmu_path), str(tmp_path)),
                      modelIdentifier="QuarterBike", instanceName="me")
    vr = {v.name: v.valueReference for v in description.modelVariables}
    model.instantiate()
    model.setString([vr["terrain_file"]], [str(terrain_csv[0])])
    model.setupExperiment(startTime=0.0)
    model.enterInitializationMode()
    model.exitInitializationMode()
    model.newDiscreteStates()
    model.enterContinuousTimeMode()
    n = description.numberOfContinuousStates

    def euler(t, steps, h=1e-4):
        for _ in range(steps):
            x = model_states(model, n) + h * model_derivatives(model, n)
            t += h
            model.setTime(t)
            model.setContinuousStates(np.ctypeslib.as_ctypes(x), n)
        return t

    t = euler(0.0, 500)
    state = model.deSerializeFMUstate(model.serializeFMUstate(model.getFMUstate()))
    saved = model_states(model, n)
    euler(t, 200)
    model.setFMUstate(state)
    assert np.array_equal(model_states(model, n), saved)
    assert model.getReal([vr["int_a1_sq"]])[0] == saved[5]
    model.freeFMUstate(state)
    model.terminate()
    model.freeInstance()


def model_states(model, n):
    x = np.zeros(n)
    model.getContinuousStates(np.ctypeslib.as_ctypes(x), n)
    return x


def model_derivatives(model, n):
    dx = np.zeros(n)
    model.getDerivatives(np.ctypeslib.as_ctypes(dx), n)
    return dx


@pytest.mark.slow
def test_unloaded_start_on_an_edge_counts_like_finely_stepped_co_simulation(any_fmu):
    """start_mode 1 starts at rest exactly on two zone edges (x1 = 0, x2 = 1), where the
    root finder reports no crossing when the suspension leaves x1 = 0. Undamped on flat
    ground it springs back past full extension: those top-outs must count too."""
    values = {"start_mode": 1, "b_RH": 0.0, "b_RL": 0.0, "b_CL": 0.0, "b_CH": 0.0}
    common = dict(stop_time=3.0, start_values=values, output=[*fmi_runs.COUNTS, "x1"])
    cs = simulate_fmu(str(any_fmu), fmi_type="CoSimulation", output_interval=1e-3, **common)
    me = simulate_fmu(str(any_fmu), fmi_type="ModelExchange", relative_tolerance=1e-8, output_interval=1e-3,
                      **common, **fmi_runs.ME_UNDER_FMPY)
    assert me["top_outs"][0] == cs["top_outs"][0] == 1          # the start is a top-out
    assert me["x1"][1] < 0.0 and me["x1"][1:].max() > 0.0        # it leaves the zone and comes back
    assert [me[name][-1] for name in fmi_runs.COUNTS] == [cs[name][-1] for name in fmi_runs.COUNTS]
