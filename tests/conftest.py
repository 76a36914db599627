"""Shared fixtures: the FMU is built once per test session from the working tree, into a
temporary folder (never the user's build/), and every command the tests run uses it."""
from __future__ import annotations

import os
from pathlib import Path

import pytest

from orchestrator.sim.fmu_build import builder

# The build script the installed package uses (the checkout's, in an editable install); the
# tests' `import build_fmu` finds this module.
build_fmu = builder()


@pytest.fixture(scope="session", autouse=True)
def fmu_path(tmp_path_factory) -> Path:
    """A freshly built and validated FMU in a temporary folder; commands that name no FMU (in
    this process and in the ones it starts) find it through $QUARTERBIKE_FMU."""
    from orchestrator.sim.fmu import FMU_VARIABLE
    path = build_fmu.build(tmp_path_factory.mktemp("fmu") / "QuarterBike.fmu")
    os.environ[FMU_VARIABLE] = str(path)
    return path


@pytest.fixture(scope="session")
def fmu3_path(tmp_path_factory) -> Path:
    """A freshly built and validated FMI 3.0 FMU, in a temporary folder."""
    return build_fmu.build(tmp_path_factory.mktemp("fmu3") / "QuarterBike-fmi3.fmu", fmi_version=3)
