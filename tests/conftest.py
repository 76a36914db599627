"""Shared fixtures: the FMU is built once per test session from the working tree."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import build_fmu  # noqa: E402


@pytest.fixture(scope="session")
def fmu_path() -> Path:
    """A freshly built and validated FMU at the project's default location."""
    return build_fmu.build(build_fmu.DEFAULT_OUTPUT)


@pytest.fixture(scope="session")
def fmu3_path(tmp_path_factory) -> Path:
    """A freshly built and validated FMI 3.0 FMU, in a temporary folder."""
    return build_fmu.build(tmp_path_factory.mktemp("fmu3") / "QuarterBike-fmi3.fmu", fmi_version=3)
