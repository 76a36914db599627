"""build_fmu.py's product: a valid FMU that other FMI tools run as they are."""
from __future__ import annotations

import re
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

import build_fmu
from orchestrator.problem import DEFAULT_RTOL


@pytest.mark.slow
def test_fmpy_validation_passes(fmu_path):
    assert validate_fmu(str(fmu_path)) == []


def test_model_description_comes_from_the_variable_list(fmu_path):
    info = build_fmu.parse_variables()
    description = read_model_description(str(fmu_path))
    by_name = {v.name: v for v in description.modelVariables}
    assert [v.name for v in info.variables] == [v.name for v in description.modelVariables]
    for v in info.variables:
        assert by_name[v.name].valueReference == v.value_reference
        assert by_name[v.name].unit == v.unit
    required = {"k1", "k2", "b_RH", "b_RL", "b_CL", "b_CH", "v_cross_R", "v_cross_C", "m1", "m2", "g",
                "travel", "tire_thickness", "spring_length", "ramp_rate", "contact_steepness",
                "damping_steepness", "start_mode", "abs_tol", "max_steps", "terrain_file", "y_ground",
                "y1", "v1", "a1", "y2", "v2", "a2", "yg", "x1", "x2", "v_net", "b1", "k1_mod",
                "k2_mod", "gap", "int_gap", "int_a1_sq"}
    assert required <= set(by_name)
    assert by_name["y_ground"].causality == "input"
    assert description.coSimulation.canInterpolateInputs
    assert description.coSimulation.canGetAndSetFMUstate
    assert float(description.defaultExperiment.tolerance) == DEFAULT_RTOL[2]   # solver version 2's
    assert {u.name for u in description.unitDefinitions} >= {"m", "N/m", "N.s/m", "m2/s3"}


def test_fmu_carries_sources_resources_and_binary(fmu_path):
    names = set(zipfile.ZipFile(fmu_path).namelist())
    assert {f"sources/{s}" for s in build_fmu.C_SOURCES} <= names
    assert {"sources/variables.def", "sources/guid.h", "resources/demo_terrain.csv"} <= names
    assert any(n.startswith("binaries/") for n in names)


def exported_symbols(fmu, directory) -> set[str]:
    """What `nm -D --defined-only` lists for the FMU's binary."""
    with zipfile.ZipFile(fmu) as archive:
        (binary,) = [n for n in archive.namelist() if n.startswith("binaries/")]
        archive.extract(binary, directory)
    listing = subprocess.run(["nm", "-D", "--defined-only", str(directory / binary)], capture_output=True,
                             text=True, check=True).stdout
    return {line.split()[-1] for line in listing.splitlines() if line.strip()}


@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not installed")
@pytest.mark.parametrize("version", [2, 3])
def test_only_the_fmi_functions_are_exported(fmu_path, fmu3_path, tmp_path, version):
    """The core (instance_*, fmu_state_*, dopri5_*, ...) is hidden; every function the FMI
    header declares is exported, and nothing else."""
    exported = exported_symbols(fmu_path if version == 2 else fmu3_path, tmp_path)
    header = (build_fmu.fmi_headers(version) / f"fmi{version}Functions.h").read_text()
    declared = set(re.findall(rf"FMI{version}_Export\s+\w+TYPE\s+(fmi{version}\w+)\s*;", header))
    assert len(declared) > 40
    assert exported == declared, (sorted(exported - declared), sorted(declared - exported))


@pytest.mark.slow
def test_rebuilding_is_idempotent(tmp_path):
    first = build_fmu.build(tmp_path / "a.fmu", check=False).read_bytes()
    second = build_fmu.build(tmp_path / "b.fmu", check=False).read_bytes()
    assert first == second


@pytest.mark.slow
def test_sources_compile_on_their_own_with_fmpy(fmu_path, tmp_path):
    """What a user on another platform does: strip the binary, let `fmpy compile` rebuild it."""
    source_only = tmp_path / "source_only.fmu"
    with zipfile.ZipFile(fmu_path) as original, zipfile.ZipFile(source_only, "w") as copy:
        for item in original.infolist():
            if not item.filename.startswith("binaries/"):
                copy.writestr(item, original.read(item))
    result = fmpy_cli("compile", source_only)
    assert result.returncode == 0, result.stdout[-2000:] + result.stderr[-2000:]
    out = tmp_path / "out.csv"
    result = fmpy_cli("simulate", source_only, "--start-values", "terrain_file", "demo_terrain.csv",
                      "--stop-time", "0.5", "--output-file", out)
    assert result.returncode == 0, result.stderr
    assert np.isfinite(pd.read_csv(out)["int_a1_sq"].iloc[-1])


def test_missing_compiler_is_a_clear_error():
    with pytest.raises(build_fmu.BuildError, match="no C compiler found.*--cc"):
        build_fmu.find_compiler("no-such-compiler-xyz")


def test_build_script_reports_failure_with_exit_code(tmp_path):
    result = subprocess.run([sys.executable, str(build_fmu.ROOT / "build_fmu.py"), "--cc", "no-such-cc",
                             "--out", str(tmp_path / "x.fmu")], capture_output=True, text=True)
    assert result.returncode == 1
    assert "no C compiler found" in result.stderr


def fmpy_cli(*args):
    """The `fmpy` command installed beside this Python, as a user would type it."""
    command = Path(sys.executable).with_name("fmpy")
    assert command.exists(), f"fmpy's command-line entry point is missing at {command}"
    return subprocess.run([str(command), *map(str, args)], capture_output=True, text=True, timeout=300)


def test_fmpy_command_line_runs_the_demo_table(fmu_path, tmp_path):
    out = tmp_path / "demo.csv"
    result = fmpy_cli("simulate", fmu_path, "--start-values", "terrain_file", "demo_terrain.csv",
                      "--output-file", out)
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(out)
    assert table["time"].iloc[-1] == pytest.approx(10.0)
    assert np.isfinite(table[["y1", "a1", "int_gap", "int_a1_sq"]].to_numpy()).all()
    assert table["yg"].iloc[-1] < -1.0        # the demo terrain slopes down by ~0.2 m/m


def test_fmpy_command_line_drives_y_ground_from_an_input_csv(fmu_path, tmp_path):
    ramp = tmp_path / "bump.csv"
    t = np.linspace(0.0, 2.0, 2001)
    pd.DataFrame({"time": t, "y_ground": 0.05 * (t > 1.0)}).to_csv(ramp, index=False)
    out = tmp_path / "bump_out.csv"
    result = fmpy_cli("simulate", fmu_path, "--input-file", ramp, "--stop-time", "2",
                      "--output-interval", "0.001", "--output-file", out)
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(out)
    before, after = table[table.time < 0.99], table[table.time > 1.9]
    assert before["yg"].abs().max() == 0.0 and before["a1"].abs().max() < 1e-6  # at rest before
    assert after["yg"].iloc[-1] == pytest.approx(0.05)                         # the step arrived
    assert table["a1"].abs().max() > 1.0                                        # and shook the frame


def test_variable_documentation_is_generated_from_the_list():
    documented = (build_fmu.ROOT / "docs" / "fmu_variables.md").read_text()
    assert documented == build_fmu.variables_markdown(build_fmu.parse_variables()), \
        "docs/fmu_variables.md is stale: run `python build_fmu.py --docs docs/fmu_variables.md`"
