from __future__ import annotations

import pytest

from orchestrator import terrain

from .fmi_helpers import Unzipped


@pytest.fixture(scope="session")
def unzipped(fmu_path, tmp_path_factory) -> Unzipped:
    return Unzipped(fmu_path, tmp_path_factory.mktemp("fmu"))


@pytest.fixture
def instance(unzipped):
    made = []

    def make(**kwargs):
        made.append(unzipped.instance(**kwargs))
        return made[-1]

    yield make
    for inst in made:
        inst.free()


@pytest.fixture(scope="session")
def terrain_csv(tmp_path_factory):
    """The terrain table of seed 3 (1 ms spacing), as the FMU reads it."""
    time, height = terrain.table(3)
    path = terrain.write_table(tmp_path_factory.mktemp("terrain") / "seed3.csv", time, height)
    return path, time, height


@pytest.fixture(scope="session")
def seed1_csv(tmp_path_factory):
    """The paper's terrain table of seed 1, the one the solver version 2 counts are quoted on."""
    time, height = terrain.table(1)
    return terrain.write_table(tmp_path_factory.mktemp("terrain_seed1") / "seed1.csv", time, height)


@pytest.fixture(scope="session")
def seed1_version_1_csv(tmp_path_factory):
    """The same table as solver version 1's studies ride it (times i * dt)."""
    time, height = terrain.table(1, terrain.TerrainSpec(table_version=1))
    return terrain.write_table(tmp_path_factory.mktemp("terrain_seed1_v1") / "seed1.csv", time, height)
