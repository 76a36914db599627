"""One study, one problem: every command given a study scores a design exactly as it did.

A study's reports/table2.csv row, simulated through `simulate --study DIR --weighting W` or
`simulate --from-csv DIR/reports/table2.csv --weighting W`, reproduces the row's score, GF,
RC and penalty; `terrain --study` writes the very table the study scored on; `report DIR`
redraws every figure from the folder alone, without fmpy.
"""
from __future__ import annotations

import math
import shutil
import subprocess
import sys

import pandas as pd
import pytest

from orchestrator import cli
from orchestrator.files import read_csv_exact
from orchestrator.study import config
from orchestrator.study.folder import StudyFolder, find_study

pytestmark = pytest.mark.slow     # whole studies, sanitizers, valgrind, fuzzing, kill loops, Dask

TINY = """
[study]
name = "{name}"
output_dir = "{out}"
budget = 8
optimizers = ["gps", "nms"]
fmu = "{fmu}"

[evaluation]
seeds = [2, 3]
"""

REALISTIC_LIMITS = """
[constraints]
bounds.k2 = [46.0, 131.0]
sag_percent = [25.0, 35.0]
max_tire_compression_percent = 25.0
"""


def run(capsys, *argv):
    status = cli.main([str(a) for a in argv])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def make_study(tmp_path, fmu_path, name, extra=""):
    path = tmp_path / f"{name}.toml"
    path.write_text(TINY.format(name=name, out=tmp_path / "results", fmu=fmu_path) + extra)
    done = subprocess.run([sys.executable, "-m", "orchestrator", "run", "--config", str(path), "--no-progress"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    return tmp_path / "results" / name


@pytest.fixture(scope="module")
def studies(fmu_path, tmp_path_factory):
    """A paper study and a constrained one, each small: 2 optimizers x 3 weightings x 8 calls."""
    tmp_path = tmp_path_factory.mktemp("problem")
    return {"paper": make_study(tmp_path, fmu_path, "tiny"),
            "constrained": make_study(tmp_path, fmu_path, "tiny-limits", REALISTIC_LIMITS)}


def simulated_summary(out) -> pd.Series:
    table = pd.read_csv(out / "summary.csv")
    return table.set_index("quantity")["value"]


def assert_reproduces(summary: pd.Series, row: pd.Series) -> None:
    score = float(summary[f"score_{row['w_gf']:g}_{row['w_rc']:g}"])
    assert math.isclose(score, row["score"], rel_tol=1e-12)
    for column in ("ground_following", "ride_comfort", "penalty"):
        assert math.isclose(float(summary[column]), row[column], rel_tol=1e-12, abs_tol=0.0) or \
            float(summary[column]) == row[column] == 0.0, column


def scored_as_the_command_scores(argv, terrain_dir):
    """The point `simulate ARGV` scores, by the command's own steps (its design, its problem),
    without the traces and figures it would also draw."""
    from orchestrator.analysis import simulate
    args = cli.build_parser().parse_args(["simulate", *map(str, argv)])
    return simulate.simulate_design(cli._design(args), cli._problem(args), terrain_dir, [], 1e-3).point


@pytest.mark.parametrize("kind", ["paper", "constrained"])
def test_every_table2_row_is_reproduced_from_the_study_and_from_its_csv(studies, kind, tmp_path):
    directory = studies[kind]
    table2 = read_csv_exact(directory / "reports" / "table2.csv")
    assert len(table2) == 3
    for _, row in table2.iterrows():
        weighting = f"{row['w_gf']:g},{row['w_rc']:g}"
        for source in (["--study", directory], ["--from-csv", directory / "reports" / "table2.csv"]):
            point = scored_as_the_command_scores([*source, "--weighting", weighting], tmp_path / "terrain")
            assert math.isclose(point.score((row["w_gf"], row["w_rc"])), row["score"], rel_tol=1e-12)
            assert (point.ground_following, point.ride_comfort, point.penalty) == \
                (row["ground_following"], row["ride_comfort"], row["penalty"])


@pytest.mark.parametrize("kind", ["paper", "constrained"])
def test_simulate_of_a_study_prints_and_writes_the_studys_numbers(studies, kind, tmp_path, capsys):
    directory = studies[kind]
    table2 = read_csv_exact(directory / "reports" / "table2.csv")
    row = table2.iloc[1]
    status, printed, err = run(capsys, "simulate", "--study", directory, "--weighting", "0.5,0.5",
                               "--out", tmp_path / "out")
    assert status == 0, err
    assert printed.splitlines()[0].startswith("problem: terrain seeds 2, 3,")
    summary = simulated_summary(tmp_path / "out")
    assert_reproduces(summary, row)
    assert summary["plausible"] == str(row["plausible"])
    assert summary["active_limits"] if kind == "constrained" else pd.isna(summary["active_limits"])


def test_a_design_from_the_studys_evaluations_is_scored_on_the_studys_problem(studies, tmp_path, capsys):
    directory = studies["constrained"]
    evaluations = read_csv_exact(directory / "evaluations.csv")
    number = int(evaluations.index[evaluations["w_gf"] == 0.5][3])     # --row counts from 0
    row = evaluations.iloc[number]
    status, printed, err = run(capsys, "simulate", "--from-csv", directory / "evaluations.csv", "--row", number,
                               "--out", tmp_path / "row")
    assert status == 0, err
    assert "limits: k2 in [46, 131] kN/m, sag in [25, 35] %" in printed.splitlines()[0]
    assert_reproduces(simulated_summary(tmp_path / "row"), row)


def test_best_of_several_weightings_is_refused_with_the_weightings_named(studies, capsys):
    table2 = studies["paper"] / "reports" / "table2.csv"
    status, _, err = run(capsys, "simulate", "--from-csv", table2, "--row", "best")
    assert status == 2
    assert err.strip() == (f"error: '{table2}' holds tunings of several weightings (1,0, 0.5,0.5, 0,1): their "
                           "scores do not compare; choose one with --weighting, e.g. --weighting 0.5,0.5")


def test_a_csv_outside_any_study_uses_the_default_problem(studies, tmp_path, capsys):
    csv = tmp_path / "mine.csv"
    shutil.copy(studies["paper"] / "reports" / "table2.csv", csv)
    assert find_study(csv) is None and find_study(studies["paper"] / "reports" / "table2.csv") is not None
    status, printed, err = run(capsys, "simulate", "--from-csv", csv, "--weighting", "1,0", "--seeds", "1",
                               "--out", tmp_path / "out")
    assert status == 0, err
    assert printed.splitlines()[0].startswith("problem: terrain seeds 1, the paper's terrain")
    assert "limits: damping ratios only" in printed.splitlines()[0]


def test_the_terrain_of_a_study_is_the_table_it_scored_on(studies, tmp_path, capsys):
    directory = studies["paper"]
    [used] = (directory / "terrain").glob("terrain-*/seed_0003.csv")
    status, _, err = run(capsys, "terrain", "--study", directory, "--seed", 3, "--out", tmp_path / "t.csv")
    assert status == 0, err
    assert (tmp_path / "t.csv").read_bytes() == used.read_bytes()


def test_report_redraws_every_figure_from_the_folder_without_fmpy(studies, tmp_path):
    directory = tmp_path / "copy"
    shutil.copytree(studies["paper"], directory)
    before = sorted(p.relative_to(directory) for p in directory.rglob("*.png"))
    assert any(p.parts[0] == "telemetry" for p in before) and any(p.parts[0] == "reports" for p in before)
    for png in directory.rglob("*.png"):
        png.unlink()
    shutil.rmtree(directory / "telemetry")
    blocked = ("import sys\n"
               "class NoFmpy:\n"
               "    def find_spec(self, name, path=None, target=None):\n"
               "        if name == 'fmpy' or name.startswith('fmpy.'):\n"
               "            raise ImportError('fmpy is not available to the reports')\n"
               "sys.meta_path.insert(0, NoFmpy())\n"
               "from orchestrator.reports import write_reports\n"
               f"write_reports({str(directory)!r})\n"
               "assert not any(m == 'fmpy' or m.startswith('fmpy.') for m in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", blocked], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    assert sorted(p.relative_to(directory) for p in directory.rglob("*.png")) == before


def test_the_folder_is_the_one_reader_of_a_studys_config(studies):
    folder = StudyFolder(studies["constrained"])
    assert folder.config == config.load(studies["constrained"] / "config.toml")
    assert folder.problem.constrained and folder.problem.settings.seeds == (2, 3)
    assert folder.problem.weightings == ((1.0, 0.0), (0.5, 0.5), (0.0, 1.0))


def test_compare_rescored_on_a_studys_config_scores_as_the_study_did(studies, tmp_path, capsys):
    directory = studies["constrained"]
    status, _, err = run(capsys, "compare", directory, "--rescore", "--config", directory / "config.toml",
                         "--out", tmp_path / "cmp")
    assert status == 0, err
    table = read_csv_exact(tmp_path / "cmp" / "comparison.csv")
    assert len(table) == 3
    for _, row in table.iterrows():
        assert math.isclose(row["rescored_score"], row["saved_score"], rel_tol=1e-12)
    assert table["active_limits"].notna().any()      # judged by the config's [constraints]
