"""Instantiate / run / fail / free the FMU's C code many times under valgrind."""
from __future__ import annotations

import shutil
import subprocess

import pytest

import build_fmu

HARNESS = build_fmu.ROOT / "tests" / "fmu" / "fmi_harness.c"


@pytest.fixture(scope="module")
def harness(tmp_path_factory):
    directory = tmp_path_factory.mktemp("harness")
    build_fmu.write_guid_header(directory, build_fmu.source_guid())
    sources = [build_fmu.SOURCE_DIR / s for s in build_fmu.C_SOURCES] + [HARNESS]
    return build_fmu.compile_c(sources, directory / "fmi_harness",
                               [build_fmu.SOURCE_DIR, directory, build_fmu.fmi_headers()],
                               shared=False, extra_flags=["-g", "-O1"])


@pytest.fixture(scope="module")
def tables(tmp_path_factory):
    directory = tmp_path_factory.mktemp("tables")
    good, bad = directory / "good.csv", directory / "bad.csv"
    good.write_text("time,y_ground\n" + "".join(f"{k * 0.01:.2f},{-0.002 * k:.4f}\n" for k in range(1001)))
    bad.write_text("time,y_ground\n0,0\n0.1,oops\n")
    return good, bad


def test_harness_passes_without_valgrind(harness, tables):
    result = subprocess.run([str(harness), *map(str, tables), "3"], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert "0 unexpected results" in result.stdout


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind is not installed (.ci/run installs it)")
def test_no_leaks_or_invalid_accesses_under_valgrind(harness, tables):
    result = subprocess.run(
        ["valgrind", "--leak-check=full", "--show-leak-kinds=all", "--errors-for-leak-kinds=all",
         "--error-exitcode=99", str(harness), *map(str, tables), "20"],
        capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in result.stderr
    assert "All heap blocks were freed" in result.stderr
