"""The SSP archive in the co-simulation engines users run (docs/ssp.md, "The archive in the
engines"): libcosim (libcosimpy) and ecos (ecospy) load it, apply the bound parameter set
and ride the study's ride: their GF and RC, from the FMU's int_gap and int_a1_sq after one
communication step over the whole ride, are those of the orchestrator's own ride of the
bound design on the same terrain table. fmpy's SSP reader validates it and simulate_ssp runs
it, on the FMU's default ground (it sets no String). FMI 3.0: ecos runs it; libcosim and
fmpy's simulate_ssp do not, and the tests pin down how they refuse.

The engines are imported, not probed: an engine that is not installed fails these tests."""
from __future__ import annotations

import zipfile

import pytest
from ecospy import EcosLib, EcosSimulation
from fmpy import simulate_fmu
from fmpy.ssp.simulation import simulate_ssp
from fmpy.ssp.ssd import read_ssd, read_ssv
from libcosimpy.CosimExecution import CosimExecution
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
from libcosimpy.CosimObserver import CosimObserver
from libcosimpy._internal import get_last_error_message

from helpers import run_config
from orchestrator import cli
from orchestrator.reports import ssp
from orchestrator.sim.evaluator import Evaluator
from orchestrator.sim.outcomes import objectives
from orchestrator.study.folder import StudyFolder

# A 10 s ride (the engines' one communication step) on two seeds, constants unlike the
# FMU's defaults (a set that was not applied would show), the default tolerance (the
# engines pass none: the FMU's default, 3e-5, is a new study's).
SMALL = """
[study]
name = "ssp-engines"
output_dir = "{out}"
sensitivity = false
budget = 8
optimizers = ["gps"]
fmu = "{fmu}"
trace_seed = 2

[evaluation]
seeds = [1, 2]
duration = 10.0

[model]
m1 = 55.0
travel = 0.15
"""

RIDE = 10.0
COMPONENT = ssp.COMPONENT
OTHER = "best_w0.5-0.5"       # a best, bound with --bind

log_output_level(CosimLogLevel.WARNING)
EcosLib.set_log_level("warn")


@pytest.fixture(scope="module")
def study(fmu_path, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ssp-engines")
    config = tmp / "small.toml"
    config.write_text(SMALL.format(out=tmp / "results", fmu=fmu_path))
    run_config(config)
    return tmp / "results" / "ssp-engines"


def pack(study, tmp_path_factory, *argv) -> str:
    out = tmp_path_factory.mktemp("archive") / "tunings.ssp"
    assert cli.main(["ssp", str(study), "--out", str(out), *argv]) == 0
    return str(out)


@pytest.fixture(scope="module")
def archive(study, tmp_path_factory):
    """Binds `start`, the default."""
    return pack(study, tmp_path_factory)


@pytest.fixture(scope="module")
def archive_other(study, tmp_path_factory):
    return pack(study, tmp_path_factory, "--bind", OTHER)


@pytest.fixture(scope="module")
def archive_fmi3(study, fmu3_path, tmp_path_factory):
    return pack(study, tmp_path_factory, "--fmi-version", "3", "--fmu", str(fmu3_path))


@pytest.fixture(scope="module")
def reference(study, fmu_path, tmp_path_factory):
    """GF and RC of each set's design as the orchestrator rides it: the study's evaluator on
    the trace seed's table, one ride."""
    problem = StudyFolder(study).problem
    evaluator = Evaluator(problem.settings, tmp_path_factory.mktemp("tables"), fmu_path)
    try:
        export = ssp.study_export(study)
        rides = {t.name: evaluator.ride(t.design, problem.trace_seed) for t in export.tunings}
    finally:
        evaluator.close()
    assert problem.settings.duration == RIDE
    assert all(not r.failed for r in rides.values())
    return {name: (r.ground_following, r.ride_comfort) for name, r in rides.items()}


def gf_rc(int_gap: float, int_a1_sq: float) -> tuple[float, float]:
    return objectives(int_gap, int_a1_sq, RIDE)


def assert_same_ride(got: tuple[float, float], expected: tuple[float, float]) -> None:
    for value, want in zip(got, expected):
        assert abs(value - want) <= 1e-12 * max(1.0, abs(want)), (got, expected)


def libcosim_ride(archive: str, step_size: int | None = None) -> tuple[float, float]:
    """libcosim's ride of the archive with the SSD's (first) bound set, in steps of step_size
    ns, else of the SSD's fixed-step algorithm: one step of 10 s."""
    execution = CosimExecution.from_ssp_file(archive, step_size=step_size)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    index = execution.slave_index_from_instance_name(COMPONENT)
    references = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
    assert execution.simulate_until(int(RIDE * 1e9))
    assert execution.status().current_time == int(RIDE * 1e9)
    return gf_rc(*observer.last_real_values(index, [references["int_gap"], references["int_a1_sq"]]))


def ecos_ride(archive: str, parameter_set: str | None) -> tuple[float, float]:
    """ecos's ride of the archive: one 10 s step, with the named set (None: no set)."""
    simulation = EcosSimulation(ssp_path=archive, step_size=RIDE)
    try:
        assert simulation.init(parameter_set=parameter_set)
        simulation.step_until(RIDE)
        assert simulation.get_time() == RIDE
        return gf_rc(simulation.get_real(f"{COMPONENT}::int_gap"), simulation.get_real(f"{COMPONENT}::int_a1_sq"))
    finally:
        simulation.terminate()
        simulation.free()


def bound_set(archive: str) -> str:
    (binding,) = read_ssd(archive, validate=True).system.elements[0].parameterBindings
    return read_ssv(archive, resource=binding.source, validate=True).name


# --------------------------------------------------------------------------- libcosim

@pytest.mark.slow     # a whole study
def test_libcosim_rides_the_bound_set_as_the_orchestrator(archive, archive_other, reference):
    assert bound_set(archive) == "start" and bound_set(archive_other) == OTHER
    assert_same_ride(libcosim_ride(archive), reference["start"])
    assert_same_ride(libcosim_ride(archive_other, step_size=int(RIDE * 1e9)), reference[OTHER])
    assert reference["start"] != reference[OTHER]


@pytest.mark.slow     # a whole study
def test_libcosim_refuses_the_fmi3_archive(archive_fmi3):
    """libcosim 0.0.6 runs FMI 1.0 and 2.0 FMUs only."""
    with pytest.raises(AssertionError):
        CosimExecution.from_ssp_file(archive_fmi3, step_size=int(RIDE * 1e9))
    message = get_last_error_message()
    assert message.startswith("Unsupported feature: Unsupported FMI version for FMU '")
    assert message.endswith("resources/QuarterBike.fmu'")


# --------------------------------------------------------------------------- ecos

@pytest.mark.slow     # a whole study
def test_ecos_rides_the_named_bound_set_as_the_orchestrator(archive, archive_other, reference):
    assert_same_ride(ecos_ride(archive, "start"), reference["start"])
    assert_same_ride(ecos_ride(archive_other, OTHER), reference[OTHER])


@pytest.mark.slow     # a whole study
def test_ecos_without_the_sets_name_rides_flat_ground_on_the_fmus_defaults(archive, reference):
    """ecos applies a set only when init names it; a missing or unbound name is silent."""
    for name in (None, OTHER):         # OTHER is in the archive but not bound in this SSD
        gf, rc = ecos_ride(archive, name)
        assert gf == 0.0 and rc < 1e-3 < reference["start"][1]


@pytest.mark.slow     # a whole study
def test_ecos_rides_the_fmi3_archive_as_the_orchestrator(archive_fmi3, reference):
    assert bound_set(archive_fmi3) == "start"
    with zipfile.ZipFile(archive_fmi3) as z, zipfile.ZipFile(z.open(ssp.FMU_ENTRY)) as fmu:
        assert b'fmiVersion="3.0"' in fmu.read("modelDescription.xml")
    assert_same_ride(ecos_ride(archive_fmi3, "start"), reference["start"])


# --------------------------------------------------------------------------- fmpy

@pytest.mark.slow     # a whole study
def test_fmpy_validates_and_simulate_ssp_runs_the_archive_on_default_ground(archive, fmu_path, reference):
    """simulate_ssp applies the set's numbers but cannot set terrain_file (a String), and
    nothing drives y_ground: it rides the FMU's default ground, flat, exactly as the FMU
    run directly with the same numbers. Not the study's ride."""
    ssd = read_ssd(archive, validate=True)
    assert ssd.system.connections == [] and ssd.system.connectors == []
    parameter_set = ssp.fmpy_parameter_set(archive, "start")
    ridden = simulate_ssp(archive, stop_time=RIDE, step_size=RIDE, parameter_set=parameter_set)
    assert len(ridden) == 1
    numbers = {p.name.split(".", 1)[1]: float(p.value) if p.type == "Real" else int(p.value)
               for p in parameter_set.parameters}
    direct = simulate_fmu(str(fmu_path), start_values=numbers, stop_time=RIDE, output_interval=RIDE,
                          output=["int_gap", "int_a1_sq"])
    got = gf_rc(ridden[-1][f"{COMPONENT}.int_gap"], ridden[-1][f"{COMPONENT}.int_a1_sq"])
    assert_same_ride(got, gf_rc(direct[-1]["int_gap"], direct[-1]["int_a1_sq"]))
    assert got[0] == 0.0 < reference["start"][0]


def simulate_packed_fmu(archive: str, name: str, tmp_path) -> tuple[float, float]:
    """fmpy's route to the study's ride: the packed FMU with the set as start values, String
    included, and the SSD's relativeTolerance, in one step over the ride."""
    with zipfile.ZipFile(archive) as z:
        fmu = tmp_path / "QuarterBike.fmu"
        fmu.write_bytes(z.read(ssp.FMU_ENTRY))
        root = ssp.ET.fromstring(z.read(ssp.SSD_ENTRY))
    (study,) = root.iter(ssp.tag("qb:Study"))
    typed = {"Real": float, "Integer": int, "String": str}
    values = {p.name: typed[p.type](p.value) for p in read_ssv(archive, resource=f"resources/{name}.ssv").parameters}
    result = simulate_fmu(str(fmu), start_values=values, stop_time=RIDE, output_interval=RIDE,
                          relative_tolerance=float(study.get("relativeTolerance")), output=["int_gap", "int_a1_sq"])
    return gf_rc(result[-1]["int_gap"], result[-1]["int_a1_sq"])


@pytest.mark.slow     # a whole study
def test_fmpy_simulate_fmu_rides_a_set_on_the_packed_fmu_as_the_orchestrator(archive_other, archive_fmi3,
                                                                            tmp_path_factory, reference):
    assert_same_ride(simulate_packed_fmu(archive_other, OTHER, tmp_path_factory.mktemp("fmi2")), reference[OTHER])
    assert_same_ride(simulate_packed_fmu(archive_fmi3, "start", tmp_path_factory.mktemp("fmi3")), reference["start"])


@pytest.mark.slow     # a whole study
def test_fmpy_simulate_ssp_cannot_run_the_fmi3_archive(archive_fmi3):
    """fmpy 0.3's simulate_ssp loads every component as FMI 1.0 or 2.0 (binaries/linux64)."""
    read_ssd(archive_fmi3, validate=True)
    with pytest.raises(Exception, match=r"^Cannot find shared library .*/binaries/linux64/QuarterBike\.so\.$"):
        simulate_ssp(archive_fmi3, stop_time=RIDE, step_size=RIDE,
                     parameter_set=ssp.fmpy_parameter_set(archive_fmi3, "start"))

