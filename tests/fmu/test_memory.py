"""Instantiate / run / fail / free the FMU's C code many times under valgrind and under
AddressSanitizer with UndefinedBehaviorSanitizer: the FMI 2.0 functions (Co-Simulation and
Model Exchange, fmi_harness.c) and the FMI 3.0 functions (fmi3_harness.c)."""
from __future__ import annotations

import math
import os
import shutil
import subprocess

import pytest

import build_fmu

pytestmark = pytest.mark.slow     # whole studies, sanitizers, valgrind, fuzzing, kill loops, Dask

HARNESSES = {2: build_fmu.ROOT / "tests" / "fmu" / "fmi_harness.c",
             3: build_fmu.ROOT / "tests" / "fmu" / "fmi3_harness.c"}
VERSIONS = sorted(HARNESSES)


SANITIZERS = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]


def build_harness(directory, extra_flags, fmi_version=2):
    build_fmu.write_guid_header(directory, build_fmu.source_guid())
    sources = [build_fmu.SOURCE_DIR / s for s in build_fmu.c_sources(fmi_version)] + [HARNESSES[fmi_version]]
    return build_fmu.compile_c(sources, directory / f"fmi{fmi_version}_harness",
                               [build_fmu.SOURCE_DIR, directory, build_fmu.fmi_headers(fmi_version)],
                               shared=False, extra_flags=["-g", "-O1", *extra_flags])


@pytest.fixture(scope="module", params=VERSIONS, ids=lambda v: f"fmi{v}")
def harness(request, tmp_path_factory):
    return build_harness(tmp_path_factory.mktemp("harness"), [], request.param)


@pytest.fixture(scope="module", params=VERSIONS, ids=lambda v: f"fmi{v}")
def sanitized_harness(request, tmp_path_factory):
    return build_harness(tmp_path_factory.mktemp("sanitized_harness"), SANITIZERS, request.param)


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    directory = tmp_path_factory.mktemp("tables")
    good, bad = directory / "good.csv", directory / "bad.csv"
    # A rough descent: a soft design strikes the rim, bottoms out, tops out and leaves the
    # ground on it within 1.5 s (the harnesses check), which runs version 2's event search.
    good.write_text("time,y_ground\n" + "".join(f"{k * 0.01:.2f},{-0.002 * k + 0.03 * math.sin(1.3 * k):.4f}\n"
                                                 for k in range(1001)))
    bad.write_text("time,y_ground\n0,0\n0.1,oops\n")
    return good, bad


@pytest.mark.slow
def test_harness_passes_without_valgrind(harness, tables):
    result = subprocess.run([str(harness), *map(str, tables), "3"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "0 unexpected results" in result.stdout


@pytest.mark.slow
def test_harness_is_clean_under_address_and_undefined_behavior_sanitizers(sanitized_harness, tables):
    environment = {**os.environ, "ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0",
                   "UBSAN_OPTIONS": "print_stacktrace=1"}
    result = subprocess.run([str(sanitized_harness), *map(str, tables), "3"], capture_output=True,
                            text=True, env=environment)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "0 unexpected results" in result.stdout
    assert "ERROR: AddressSanitizer" not in result.stderr
    assert "runtime error" not in result.stderr


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed (.ci/run installs it)")
def test_no_leaks_or_invalid_accesses_under_valgrind(harness, tables):
    # Every cycle flips each bit of a Co-Simulation and a Model Exchange state: a few
    # cycles show whatever leaks per cycle.
    result = subprocess.run(
        ["valgrind", "--leak-check=full", "--show-leak-kinds=all", "--errors-for-leak-kinds=all",
         "--error-exitcode=99", str(harness), *map(str, tables), "3"],
        capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in result.stderr
    assert "All heap blocks were freed" in result.stderr
