"""The orchestrator drives the FMI 2.0 and the FMI 3.0 FMU through one interface, and a study
scored with either writes the same rows (`run --fmu`)."""
from __future__ import annotations

import csv
import re
import subprocess
import sys
import zipfile

import pytest

from orchestrator import terrain
from orchestrator.sim.fmu import FmuUnsupported, QuarterBikeFmu


def rows_without_wall_time(path) -> list[list[str]]:
    """The CSV's text, field for field, with the columns that time the machine left out."""
    with open(path, newline="") as handle:
        table = list(csv.reader(handle))
    keep = [i for i, name in enumerate(table[0]) if "wall_time" not in name]
    return [[row[i] for i in keep] for row in table]


def quick_study(out, name, fmu):
    done = subprocess.run([sys.executable, "-m", "orchestrator", "run", "--quick", "--budget", "8",
                           "--out", str(out), "--name", name, "--fmu", str(fmu), "--no-report", "--no-progress"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return out / name


@pytest.fixture(scope="module")
def seed1_table(tmp_path_factory):
    time, height = terrain.table(1)
    return str(terrain.write_table(tmp_path_factory.mktemp("terrain") / "seed1.csv", time, height))


@pytest.mark.parametrize("parameters", [{}, {"b_RL": 1e9, "b_CL": 1e9}], ids=["calm", "fails"])
def test_a_ride_is_the_same_in_both_versions(fmu_path, fmu3_path, seed1_table, parameters):
    fmi2, fmi3 = QuarterBikeFmu(fmu_path), QuarterBikeFmu(fmu3_path)
    assert (fmi2.fmi_major, fmi3.fmi_major) == ("2", "3")
    rides = [fmu.instance().ride(parameters, {"solver_version": 2}, seed1_table, 2.0, 3e-5)
             for fmu in (fmi2, fmi3)]
    first, second = ({k: v for k, v in vars(r).items() if k != "wall_time"} for r in rides)
    assert first == second
    assert rides[0].failed == bool(parameters)
    if parameters:       # the reason and the time reached come from each version's own status calls
        assert "max_steps" in rides[1].reason and 0 < rides[1].time_reached < 2.0


def test_traces_are_the_same_in_both_versions(fmu_path, fmu3_path, seed1_table):
    traces = [QuarterBikeFmu(f).instance().ride({}, {}, seed1_table, 0.5, 3e-5, trace_interval=0.01).trace
              for f in (fmu_path, fmu3_path)]
    assert len(traces[0]) == 51 and traces[0].equals(traces[1])


def test_run_with_the_fmi3_fmu_writes_the_fmi2_rows(fmu_path, fmu3_path, tmp_path):
    fmi2 = quick_study(tmp_path, "fmi2", fmu_path)
    fmi3 = quick_study(tmp_path, "fmi3", fmu3_path)
    for name in ("evaluations.csv", "runs.csv"):
        assert rows_without_wall_time(fmi3 / name) == rows_without_wall_time(fmi2 / name), name
    assert f'fmu = "{fmu3_path}"' in (fmi3 / "config.toml").read_text()


def test_an_fmu_without_co_simulation_is_refused(tmp_path, fmu_path):
    broken = tmp_path / "me_only.fmu"
    with zipfile.ZipFile(fmu_path) as source, zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "modelDescription.xml":
                data = re.sub(rb"<CoSimulation.*?</CoSimulation>", b"", data, flags=re.DOTALL)
            target.writestr(item, data)
    with pytest.raises(FmuUnsupported, match="without Co-Simulation; the orchestrator drives"):
        QuarterBikeFmu(broken)
