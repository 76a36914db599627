"""Solver versions: new studies ride version 2, a study saved before versions existed is
version 1 and reproduces bit for bit (resume, report, simulate, terrain, ssp), and
`[evaluation] solver = 1` gives a new study version 1's numbers.

tests/data/solver1_study/ is a small study made before solver versions existed (its
config.toml has no `solver` key): its CSVs, tables and the SHA-256 of its traces are the
numbers those rides must keep forever.
"""
from __future__ import annotations

import hashlib
import shutil
import tomllib
import zipfile
from pathlib import Path
from types import SimpleNamespace

import pandas as pd
import pytest

from helpers import cli
from orchestrator import terrain
from orchestrator.problem import DEFAULT_RTOL, SolverSettings
from orchestrator.sim.evaluator import solver_version_parameter
from orchestrator.study import config, results
from orchestrator.study.folder import StudyFolder

FIXTURE = Path(__file__).resolve().parent / "data" / "solver1_study"
TABLES = ("table1.csv", "table1.md", "table2.csv", "table2.md", "pareto.csv", "reweighted.csv")


def comparable(path: Path) -> pd.DataFrame:
    """A study CSV without its wall-time column, every cell as written."""
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    return table.drop(columns=[c for c in results.WALL_TIME_COLUMNS if c in table.columns])


def traces_sha256(directory: Path) -> str:
    return "".join(f"{hashlib.sha256(p.read_bytes()).hexdigest()}  {p.name}\n"
                   for p in sorted((directory / "traces").glob("*.csv")))


# ---- the config key ---------------------------------------------------------------------

def test_new_studies_ride_version_2_at_its_tolerance():
    c = config.load(None)
    assert c["evaluation"]["solver"] == 2 and c["evaluation"]["rtol"] == DEFAULT_RTOL[2] == 3e-5
    settings = config.settings_of(c)
    assert settings.solver.version == 2 and settings.terrain.table_version == 2
    assert "solver = 2\nrtol = 3e-05\n" in config.to_toml(c)


def test_version_1_takes_its_own_tolerance_unless_one_is_given():
    assert config.load(None, {"evaluation.solver": 1})["evaluation"]["rtol"] == DEFAULT_RTOL[1] == 1e-5
    given = config.load(None, {"evaluation.solver": 1, "evaluation.rtol": 1e-4})
    assert given["evaluation"]["rtol"] == 1e-4
    assert SolverSettings(version=1).rtol == 1e-5 and SolverSettings().rtol == 3e-5


def test_the_version_is_a_result_setting():
    one, two = config.load(None, {"evaluation.solver": 1}), config.load(None, {"evaluation.solver": 2,
                                                                              "evaluation.rtol": 1e-5})
    assert config.fingerprint(one) != config.fingerprint(two)
    assert "evaluation.solver 1 -> 2" in config.differences(one, two)


def test_an_unknown_version_is_refused(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[evaluation]\nsolver = 3\n")
    with pytest.raises(config.ConfigError, match=r"evaluation.solver = 3 is not allowed; choose one of 1, 2"):
        config.load(path)


def test_a_saved_study_without_the_key_is_version_1():
    assert "solver" not in tomllib.loads((FIXTURE / "config.toml").read_text())["evaluation"]
    folder = StudyFolder(FIXTURE)
    assert folder.config["evaluation"]["solver"] == 1 and folder.problem.settings.solver.version == 1
    assert folder.problem.settings.solver.rtol == 1e-5
    assert folder.problem.settings.terrain.table_version == 1
    assert config.load(FIXTURE / "config.toml")["evaluation"]["solver"] == 2     # as a new study's config


def test_the_fmu_parameter_follows_the_version():
    new, old = SimpleNamespace(variables={"solver_version": 0}, path="new.fmu"), SimpleNamespace(variables={}, path="old.fmu")
    assert solver_version_parameter(new, 1) == {"solver_version": 1}
    assert solver_version_parameter(new, 2) == {"solver_version": 2}
    assert solver_version_parameter(old, 1) == {}                  # an FMU built before versions rides 1
    with pytest.raises(RuntimeError, match=r"old.fmu has no solver_version parameter.*rebuild it"):
        solver_version_parameter(old, 2)


# ---- the saved study, bit for bit --------------------------------------------------------

@pytest.fixture(scope="module")
def resumed(tmp_path_factory):
    """The fixture as a study killed after 30 of its 48 calls (no runs.csv, no traces, no
    reports), resumed to the end and reported."""
    directory = tmp_path_factory.mktemp("resume") / "solver1_study"
    directory.mkdir()
    for name in ("config.toml", "fingerprint.json"):
        shutil.copy(FIXTURE / name, directory / name)
    rows = (FIXTURE / "evaluations.csv").read_text().splitlines(keepends=True)
    (directory / "evaluations.csv").write_text("".join(rows[:31]))
    resume = cli("run", "--resume", directory, "--no-progress", "--no-report")
    assert resume.returncode == 0, resume.stderr
    report = cli("report", directory)
    assert report.returncode == 0, report.stderr
    return directory


@pytest.mark.slow     # a whole study, resumed and reported
def test_resume_gives_the_saved_rows(resumed):
    for name in ("evaluations.csv", "runs.csv"):
        assert comparable(resumed / name).equals(comparable(FIXTURE / name)), name
    assert traces_sha256(resumed) == (FIXTURE / "traces.sha256").read_text()
    assert (resumed / "config.toml").read_bytes() == (FIXTURE / "config.toml").read_bytes()


@pytest.mark.slow     # a whole study, resumed and reported
def test_report_gives_the_saved_tables(resumed):
    for name in TABLES:
        assert (resumed / "reports" / name).read_bytes() == (FIXTURE / "reports" / name).read_bytes(), name


@pytest.mark.slow     # a whole study, resumed and reported
def test_a_new_study_with_solver_1_gives_the_saved_rows(tmp_path):
    given = tomllib.loads((FIXTURE / "config.toml").read_text())
    path = tmp_path / "solver1.toml"
    path.write_text((FIXTURE / "config.toml").read_text().replace("[evaluation]\n", "[evaluation]\nsolver = 1\n"))
    run = cli("run", "--config", path, "--out", tmp_path, "--no-progress", "--no-report")
    assert run.returncode == 0, run.stderr
    directory = tmp_path / given["study"]["name"]
    for name in ("evaluations.csv", "runs.csv"):
        assert comparable(directory / name).equals(comparable(FIXTURE / name)), name


@pytest.mark.slow     # simulate's figures
def test_simulate_scores_a_saved_best_as_its_study_did(tmp_path):
    out = tmp_path / "sim"
    result = cli("simulate", "--study", FIXTURE, "--weighting", "0,1", "--out", out, "--no-progress")
    assert result.returncode == 0, result.stderr
    assert "solver 1, rtol 1e-05" in result.stdout.splitlines()[0]
    table2 = pd.read_csv(FIXTURE / "reports" / "table2.csv")
    best = table2[(table2["w_gf"] == 0.0) & (table2["w_rc"] == 1.0)].iloc[0]
    summary = pd.read_csv(out / "summary.csv", index_col="quantity")["value"]
    assert float(summary["ride_comfort"]) == best["ride_comfort"]          # bit for bit
    assert float(summary["ground_following"]) == best["ground_following"]


def test_terrain_of_a_saved_study_is_its_version_1_table(tmp_path):
    out = tmp_path / "seed2.csv"
    assert cli("terrain", "--study", FIXTURE, "--seed", 2, "--out", out).returncode == 0
    spec = StudyFolder(FIXTURE).problem.settings.terrain
    expected = tmp_path / "expected.csv"
    terrain.write_table(expected, *terrain.table(2, spec))
    assert out.read_bytes() == expected.read_bytes()
    assert "0.009000000000000001," in out.read_text()                # i * dt, as version 1 rode it


def test_a_new_terrain_table_has_decimal_times(tmp_path):
    out = tmp_path / "seed3.csv"
    assert cli("terrain", "--seed", 3, "--out", out).returncode == 0
    times = [line.split(",")[0] for line in out.read_text().splitlines()[1:]]
    assert len(times) == 10001 and times[9] == "0.009"
    assert max(len(t.split(".")[1]) for t in times) <= 6


def test_ssp_of_a_saved_study_sets_version_1(tmp_path):
    out = tmp_path / "tunings.ssp"
    result = cli("ssp", FIXTURE, "--out", out)
    assert result.returncode == 0, result.stderr
    with zipfile.ZipFile(out) as archive:
        sets = [archive.read(n).decode() for n in archive.namelist() if n.endswith(".ssv")]
    assert sets and all('name="solver_version"' in s and '<ssv:Integer value="1"' in s for s in sets)


@pytest.mark.slow     # compare's figures
def test_compare_rescores_a_saved_study_as_it_scored(tmp_path):
    result = cli("compare", FIXTURE, "--rescore", "--seeds", "1,2", "--out", tmp_path, "--no-progress")
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(tmp_path / "comparison.csv")
    assert len(table) == 2 and (table["rescored_score"] == table["saved_score"]).all()     # bit for bit
