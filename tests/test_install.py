"""Where the FMU comes from, and the package installed as a wheel: in a fresh venv outside the
checkout, `pip install <checkout>` gives an orchestrator that builds its FMU from the C sources
it ships and runs the quick study (the slow tests; the venv installs the dependencies from the
package registry, as a user's would)."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from orchestrator.sim import fmu_build
from orchestrator.sim.fmu import FMU_VARIABLE, FmuNotFound, locate_fmu

CHECKOUT = Path(__file__).resolve().parent.parent


def run(command, cwd, env, timeout=900):
    done = subprocess.run(command, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    assert done.returncode == 0, f"{' '.join(map(str, command))}\n{done.stdout[-3000:]}\n{done.stderr[-3000:]}"
    return done


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    """(python of the venv, a working folder outside the checkout, the environment to run in)."""
    root = tmp_path_factory.mktemp("installed")
    venv, work = root / "venv", root / "work"
    work.mkdir()
    env = {k: v for k, v in os.environ.items() if k not in {FMU_VARIABLE, "PYTHONPATH", "VIRTUAL_ENV"}}
    env["XDG_CACHE_HOME"] = str(root / "cache")
    run([sys.executable, "-m", "venv", str(venv)], work, env)
    python = venv / "bin" / "python"
    run([python, "-m", "pip", "install", "-q", str(CHECKOUT)], work, env)
    return python, work, env


@pytest.mark.slow
def test_the_installed_package_is_not_the_checkout(installed):
    python, work, env = installed
    done = run([python, "-c", "import orchestrator, orchestrator.sim.fmu_build as b; "
                              "print(orchestrator.__file__); print(b.source_root())"], work, env)
    package, sources = done.stdout.split()
    assert CHECKOUT not in Path(package).parents
    assert Path(sources) == Path(package).parent / "model"
    assert (Path(sources) / "fmu_src" / "variables.def").read_bytes() == (CHECKOUT / "fmu_src" / "variables.def").read_bytes()


@pytest.mark.slow
def test_the_installed_package_runs_the_quick_study(installed):
    python, work, env = installed
    done = run([python, "-m", "orchestrator", "run", "--quick", "--no-progress"], work, env)
    assert "first use" in done.stderr
    built = list((Path(env["XDG_CACHE_HOME"]) / "quarterbike-tuning").glob("fmu-*/QuarterBike.fmu"))
    assert len(built) == 1
    assert (work / "results" / "quick" / "evaluations.csv").is_file()
    assert (work / "results" / "quick" / "reports" / "table2.md").is_file()


@pytest.mark.slow
def test_build_fmu_from_the_installed_package_is_the_checkouts_fmu(installed, fmu_path, tmp_path):
    python, work, env = installed
    out = tmp_path / "installed.fmu"
    done = run([python, "-m", "orchestrator", "build-fmu", "--out", str(out)], work, env)
    assert done.stdout.strip() == f"built and validated {out}"
    assert out.read_bytes() == fmu_path.read_bytes()


def test_in_a_checkout_the_fmu_lives_in_its_build_folder():
    assert fmu_build.is_checkout() and fmu_build.source_root() == CHECKOUT
    assert fmu_build.default_fmu(2) == CHECKOUT / "build" / "QuarterBike.fmu"
    assert fmu_build.default_fmu(3) == CHECKOUT / "build" / "QuarterBike-fmi3.fmu"


def test_installed_the_fmu_lives_in_a_cache_folder_named_by_the_sources(monkeypatch, tmp_path):
    monkeypatch.setattr(fmu_build, "is_checkout", lambda: False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    guid = fmu_build.builder().source_guid().strip("{}")
    assert fmu_build.default_fmu(3) == tmp_path / "quarterbike-tuning" / f"fmu-{guid}" / "QuarterBike-fmi3.fmu"
    monkeypatch.setattr(fmu_build, "PACKAGE_DATA", tmp_path / "nothing")
    with pytest.raises(fmu_build.FmuBuildError, match="the model's sources are missing.*reinstall the package"):
        fmu_build.source_root()


def test_the_fmu_named_by_the_variable_is_built_there_on_first_use(monkeypatch, tmp_path, fmu_path):
    target = tmp_path / "mine" / "QuarterBike.fmu"
    monkeypatch.setenv(FMU_VARIABLE, str(target))
    assert locate_fmu() == target
    assert target.read_bytes() == fmu_path.read_bytes()
    with pytest.raises(FmuNotFound, match="does not exist; build it with `python -m orchestrator build-fmu"):
        locate_fmu(tmp_path / "typo.fmu")       # a path given by name is never built: it may be a typo


def test_build_fmu_builds_the_fmi3_fmu_on_request(tmp_path, fmu3_path):
    out = tmp_path / "three.fmu"
    done = subprocess.run([sys.executable, "-m", "orchestrator", "build-fmu", "--fmi-version", "3",
                           "--out", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"built and validated {out}"
    assert out.read_bytes() == fmu3_path.read_bytes()
