"""`python -m orchestrator ssp`: an SSP 1.0 archive of a study's tunings that fmpy's SSP
reader validates, whose parameter sets are Table 2's designs in SI units with the study's
constants, solver parameters and terrain, each carrying the study's plausibility verdict,
and that fmpy's simulate_ssp runs with each set (docs/ssp.md)."""
from __future__ import annotations

import io
import zipfile

import numpy as np
import pandas as pd
import pytest
from fmpy import simulate_fmu
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv

from helpers import run_config
from orchestrator import cli, design, terrain
from orchestrator.reports import load_study, table2
from orchestrator.reports import ssp
from orchestrator.study.folder import StudyFolder
from test_cli_errors import one_error_line

# Unusual constants and solver settings, so that a set that forgot them would show.
TINY = """
[study]
name = "ssp-tiny"
output_dir = "{out}"
sensitivity = false
budget = 8
optimizers = ["gps"]
fmu = "{fmu}"
trace_seed = 3

[evaluation]
seeds = [2, 3]
duration = 2.0
abs_tol = 2e-6
max_steps = 400000

[model]
m1 = 55.0
travel = 0.15

[constraints]
max_tire_compression_percent = 25.0
"""

STEP = 2.0 ** -10          # exact in binary: fmpy's summed times and the direct run's agree
STOP = 0.5


@pytest.fixture(scope="module")
def study(fmu_path, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ssp")
    config = tmp / "tiny.toml"
    config.write_text(TINY.format(out=tmp / "results", fmu=fmu_path))
    run_config(config)
    return tmp / "results" / "ssp-tiny"


@pytest.fixture(scope="module")
def archive(study, tmp_path_factory):
    out = tmp_path_factory.mktemp("archive") / "tunings.ssp"
    assert cli.main(["ssp", str(study), "--out", str(out)]) == 0
    return out


def set_names(path) -> list[str]:
    with zipfile.ZipFile(path) as z:
        return sorted(n[len("resources/"):-len(".ssv")] for n in z.namelist() if n.endswith(".ssv"))


def values_of(parameter_set) -> dict:
    typed = {"Real": float, "Integer": int, "String": str}
    return {p.name: typed[p.type](p.value) for p in parameter_set.parameters}


def packed_fmu(archive, tmp_path):
    path = tmp_path / "packed.fmu"
    with zipfile.ZipFile(archive) as z:
        path.write_bytes(z.read(ssp.FMU_ENTRY))
    return path


@pytest.mark.slow     # a whole study
def test_fmpy_validates_the_system_and_every_parameter_set(archive):
    ssd = read_ssd(str(archive), validate=True)
    (component,) = ssd.system.elements
    assert component.source == "resources/QuarterBike.fmu"
    # the form every engine loads (docs/ssp.md): no system connectors, no connections, the
    # component's outputs and parameters as its connectors, its y_ground input unlisted
    assert ssd.system.connectors == [] and ssd.system.connections == []
    kinds = {c.name: c.kind for c in component.connectors}
    assert kinds["int_gap"] == "output" and kinds["k1"] == "parameter" and kinds["terrain_file"] == "parameter"
    assert "y_ground" not in kinds
    (binding,) = component.parameterBindings
    assert binding.source == "resources/start.ssv"
    assert set_names(archive) == ["best_w0-1", "best_w0.5-0.5", "best_w1-0", "start"]
    for name in set_names(archive):
        assert read_ssv(str(archive), resource=f"resources/{name}.ssv", validate=True).name == name


@pytest.mark.slow     # a whole study
def test_each_set_is_table2s_design_in_si_units_with_the_studys_constants(study, archive):
    problem = StudyFolder(study).problem
    bests = table2(load_study(study))
    for _, row in bests.iterrows():
        name = f"best_w{row['w_gf']:g}-{row['w_rc']:g}"
        values = values_of(read_ssv(str(archive), resource=f"resources/{name}.ssv"))
        x = row[list(design.NAMES)].to_numpy(dtype=float)
        assert {n: values[n] for n in design.NAMES} == design.to_fmu_parameters(x)
        assert values["m1"] == 55.0 and values["travel"] == 0.15 and values["abs_tol"] == 2e-6
        assert values["max_steps"] == 400000 and values["start_mode"] == 0
        assert values["terrain_file"] == "terrain_seed3.csv"
    start = values_of(read_ssv(str(archive), resource="resources/start.ssv"))
    assert {n: start[n] for n in design.NAMES} == design.to_fmu_parameters(problem.start)


@pytest.mark.slow     # a whole study
def test_the_verdict_of_each_design_is_in_its_sets_description_and_annotation(study, archive):
    bests = table2(load_study(study))
    with zipfile.ZipFile(archive) as z:
        for _, row in bests.iterrows():
            xml = z.read(f"resources/best_w{row['w_gf']:g}-{row['w_rc']:g}.ssv").decode()
            expected = "plausible" if row["plausible"] else f"IMPLAUSIBLE: {row['implausible_reasons']}"
            root = ssp.ET.fromstring(xml)
            assert root.get("description").startswith(expected)
            (tuning,) = root.iter(ssp.tag("qb:Tuning"))
            assert tuning.get("plausible") == str(bool(row["plausible"])).lower()
            assert tuning.get("run_id") == row["run_id"]


@pytest.mark.slow     # a whole study
def test_the_terrain_resource_is_the_trace_seeds_table(study, archive):
    settings = StudyFolder(study).problem.settings
    with zipfile.ZipFile(archive) as z:
        table = np.loadtxt(io.BytesIO(z.read("resources/terrain_seed3.csv")), delimiter=",", skiprows=1)
        with zipfile.ZipFile(io.BytesIO(z.read(ssp.FMU_ENTRY))) as fmu:
            assert fmu.read("resources/terrain_seed3.csv") == z.read("resources/terrain_seed3.csv")
    time, height = terrain.table(3, settings.terrain)
    assert np.array_equal(table[:, 0], time) and np.array_equal(table[:, 1], height)


@pytest.mark.slow     # a whole study
def test_the_packed_fmu_is_the_built_one_plus_the_table(fmu_path, archive):
    with zipfile.ZipFile(fmu_path) as built, zipfile.ZipFile(archive) as z:
        with zipfile.ZipFile(io.BytesIO(z.read(ssp.FMU_ENTRY))) as packed:
            assert set(packed.namelist()) == set(built.namelist()) | {"resources/terrain_seed3.csv"}
            assert all(packed.read(n) == built.read(n) for n in built.namelist())


@pytest.mark.slow     # a whole study
def test_the_same_study_gives_a_byte_identical_archive(study, archive, tmp_path):
    again = tmp_path / "again.ssp"
    assert cli.main(["ssp", str(study), "--out", str(again)]) == 0
    assert again.read_bytes() == archive.read_bytes()


@pytest.mark.slow     # a whole study
def test_the_terrain_file_binding_rides_the_studys_table(study, archive, fmu_path, tmp_path):
    """The set as written, String included, run by fmpy's simulate_fmu on the packed FMU: the
    relative terrain_file resolves in its resources and rides exactly as the study's table."""
    settings = StudyFolder(study).problem.settings
    table = terrain.write_table(tmp_path / "seed3.csv", *terrain.table(3, settings.terrain))
    fmu = packed_fmu(archive, tmp_path)
    for name in set_names(archive):
        values = values_of(read_ssv(str(archive), resource=f"resources/{name}.ssv"))
        from_archive = simulate_fmu(str(fmu), start_values=values, stop_time=STOP, output_interval=STEP,
                                    output=["int_gap", "int_a1_sq"])
        direct = simulate_fmu(str(fmu_path), start_values={**values, "terrain_file": str(table)},
                              stop_time=STOP, output_interval=STEP, output=["int_gap", "int_a1_sq"])
        assert from_archive[-1]["int_gap"] == direct[-1]["int_gap"]
        assert from_archive[-1]["int_a1_sq"] == direct[-1]["int_a1_sq"] > 0


@pytest.mark.slow     # a whole study
def test_simulate_ssp_runs_each_set_as_the_fmu_runs_directly(archive, fmu_path):
    """fmpy's simulate_ssp sets no String parameter, so terrain_file cannot reach the FMU, and
    the SSD connects nothing to y_ground: the FMU rides on its default ground (y_ground 0,
    flat). It does apply the numbers of each set: the ride is the direct run's with them."""
    results = {}
    for name in set_names(archive):
        parameter_set = ssp.fmpy_parameter_set(archive, name)
        ridden = simulate_ssp(str(archive), stop_time=STOP, step_size=STEP, parameter_set=parameter_set)
        start = {p.name.split(".", 1)[1]: float(p.value) if p.type == "Real" else int(p.value)
                 for p in parameter_set.parameters}
        direct = simulate_fmu(str(fmu_path), start_values=start, stop_time=STOP, output_interval=STEP,
                              output=["int_gap", "int_a1_sq"])
        # simulate_ssp labels each row with the time its step began
        assert ridden[-1]["QuarterBike.int_gap"] == direct[-1]["int_gap"]
        assert ridden[-1]["QuarterBike.int_a1_sq"] == direct[-1]["int_a1_sq"] > 0
        results[name] = ridden[-1]["QuarterBike.int_a1_sq"]
    assert len(set(results.values())) > 1, "the sets differ, so must the rides"


@pytest.mark.slow     # a whole study
def test_bind_chooses_the_set_the_ssd_binds(study, archive, tmp_path):
    for name in set_names(archive):
        out = tmp_path / f"{name}.ssp"
        assert cli.main(["ssp", str(study), "--bind", name, "--out", str(out)]) == 0
        (binding,) = read_ssd(str(out), validate=True).system.elements[0].parameterBindings
        assert binding.source == f"resources/{name}.ssv"
        assert set_names(out) == set_names(archive)
        with zipfile.ZipFile(out) as z, zipfile.ZipFile(archive) as default:
            assert all(z.read(f"resources/{n}.ssv") == default.read(f"resources/{n}.ssv") for n in set_names(out))
    assert (tmp_path / "start.ssp").read_bytes() == archive.read_bytes()


@pytest.mark.slow     # a whole study
def test_designs_exports_each_row_named_by_run_id_or_row(study, tmp_path):
    out = tmp_path / "runs.ssp"
    assert cli.main(["ssp", "--designs", str(study / "runs.csv"), "--out", str(out)]) == 0
    runs = pd.read_csv(study / "runs.csv")
    assert set_names(out) == sorted(runs["run_id"])
    read_ssd(str(out), validate=True)
    hand = tmp_path / "hand.csv"
    pd.DataFrame([dict(zip(design.NAMES, design.DEFAULT))] * 2).to_csv(hand, index=False)
    assert cli.main(["ssp", "--designs", str(hand), "--out", str(tmp_path / "hand.ssp")]) == 0
    assert set_names(tmp_path / "hand.ssp") == ["hand_row_0", "hand_row_1"]
    xml = zipfile.ZipFile(tmp_path / "hand.ssp").read("resources/hand_row_0.ssv").decode()
    assert "not judged" in xml


@pytest.mark.slow     # a whole study
def test_fmi_version_3_packs_the_fmi3_fmu(study, fmu3_path, tmp_path):
    out = tmp_path / "fmi3.ssp"
    assert cli.main(["ssp", str(study), "--fmi-version", "3", "--fmu", str(fmu3_path), "--out", str(out)]) == 0
    read_ssd(str(out), validate=True)
    with zipfile.ZipFile(out) as z:
        fmu = zipfile.ZipFile(io.BytesIO(z.read(ssp.FMU_ENTRY)))
        assert b'fmiVersion="3.0"' in fmu.read("modelDescription.xml")
        for name in set_names(out):
            read_ssv(str(out), resource=f"resources/{name}.ssv", validate=True)


@pytest.mark.slow     # a whole study
def test_errors_are_one_line(study, tmp_path, capsys, fmu3_path):
    assert "not a study folder" in one_error_line(capsys, "ssp", tmp_path, "--out", tmp_path / "x.ssp")
    unreported = tmp_path / "unreported"
    unreported.mkdir()
    (unreported / "config.toml").write_bytes((study / "config.toml").read_bytes())
    assert f"report {unreported}" in one_error_line(capsys, "ssp", unreported, "--out", tmp_path / "x.ssp")
    assert "does not exist" in one_error_line(capsys, "ssp", study, "--fmu", tmp_path / "none.fmu",
                                              "--out", tmp_path / "x.ssp")
    assert "is FMI 3.0" in one_error_line(capsys, "ssp", study, "--fmu", fmu3_path, "--fmi-version", "2",
                                          "--out", tmp_path / "x.ssp")
    assert "--designs" in one_error_line(capsys, "ssp", "--out", tmp_path / "x.ssp")
    unknown = one_error_line(capsys, "ssp", study, "--bind", "best", "--out", tmp_path / "x.ssp")
    assert "--bind best" in unknown and "best_w0.5-0.5, best_w0-1, start" in unknown
    assert not (tmp_path / "x.ssp").exists()


def test_a_verdict_never_passes_an_unjudged_or_implausible_design_for_plausible():
    assert ssp.verdict_of(False, "time on the rim 84 %")[1] == "IMPLAUSIBLE: time on the rim 84 %"
    assert ssp.verdict_of("False", "")[0] is False
    assert ssp.verdict_of(float("nan"), "")[0] is None
    assert ssp.verdict_of("", "")[1].startswith("not judged")
    assert ssp.verdict_of(True, "", "sag 25 %") == (True, "plausible; on the [constraints] limits sag 25 %")
