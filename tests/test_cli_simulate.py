"""`simulate` and `terrain` from the command line, as a user runs them."""
from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from helpers import cli
from orchestrator import design, terrain


# The per-seed table's ride-event columns and the summary's ride-event quantities.
EVENT_COLUMNS = ["rim_strikes", "rim_time", "bottom_outs", "bottom_time", "top_outs", "airborne_time",
                 "min_x1", "min_x2"]
EXPECTED_EVENTS = {"event_seeds", "rim_strikes", "rim_time", "rim_time_percent", "bottom_outs",
                   "top_outs", "airborne_time", "airborne_percent", "max_travel_used_percent",
                   "max_tire_compression_percent"}


@pytest.mark.slow
def test_simulate_writes_scores_traces_figures_and_summary(fmu_path, tmp_path):
    out = tmp_path / "sim"
    result = cli("simulate", "--design", "k1=4.4,b_RL=0.24", "--seeds", "1-3", "--trace-seeds", "2",
                 "--out", out, "--fmu", fmu_path)
    assert result.returncode == 0, result.stderr
    assert "mean over 3 seeds" in result.stdout and "sag" in result.stdout
    for label in ("rim strikes", "time on the rim", "bottom-outs", "time airborne"):
        assert label in result.stdout, label
    scores = pd.read_csv(out / "scores.csv")
    assert scores["seed"].tolist() == [1, 2, 3] and not scores["failed"].any()
    assert set(EVENT_COLUMNS) <= set(scores.columns)
    summary = dict(pd.read_csv(out / "summary.csv").values)
    assert float(summary["k1"]) == 4.4 and float(summary["b_RL"]) == 0.24
    assert float(summary["ground_following"]) == pytest.approx(scores["ground_following"].mean(), rel=1e-12)
    assert 0 < float(summary["sag_percent"]) < 100
    assert float(summary["zeta_RL"]) == pytest.approx(design.damping_ratios(design.parse("k1=4.4,b_RL=0.24"))["b_RL"])
    trace = pd.read_csv(out / "traces" / "seed_0002.csv")
    assert len(trace) == 10001 and {"time", "y1", "x2", "b1", "int_a1_sq"} <= set(trace.columns)
    for kind in ("positions", "travel", "damping"):
        png = out / "figures" / f"seed_0002_{kind}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def printed(stdout: str, label: str, unit: str) -> float:
    """The value of the summary line 'label ... value unit'."""
    match = re.search(rf"^\s+{re.escape(label)}\s+(\S+) {re.escape(unit)}$", stdout, re.MULTILINE)
    assert match, f"no line '{label} ... {unit}' in\n{stdout}"
    return float(match.group(1))


@pytest.mark.slow
def test_simulate_reports_the_ride_events_of_every_seed(fmu_path, tmp_path):
    """A tire so soft the rim rides on the ground: the summary says so, from every scored
    seed (one is traced), and agrees with the per-seed table."""
    out = tmp_path / "rim"
    result = cli("simulate", "--design", "k1=3.6,k2=0.07", "--seeds", "1-3", "--trace-seeds", "2",
                 "--trace-interval", "0.01", "--out", out, "--fmu", fmu_path)
    assert result.returncode == 0, result.stderr
    stdout = result.stdout
    assert "ride events, mean per run over 3 seeds" in stdout
    assert "over the traced seed 2:" in stdout
    scores = pd.read_csv(out / "scores.csv")
    assert set(EVENT_COLUMNS) <= set(scores.columns) and scores["seed"].tolist() == [1, 2, 3]
    assert (scores["rim_strikes"] >= 1).all() and (scores["min_x2"] < 0).all()
    summary = {k: float(v) for k, v in pd.read_csv(out / "summary.csv").values if k in EXPECTED_EVENTS}
    assert summary.keys() == EXPECTED_EVENTS
    assert summary["event_seeds"] == 3
    # Most of the run on the rim.
    assert summary["rim_strikes"] >= 1 and summary["rim_time_percent"] > 50
    # Means over the seeds of the per-seed table, which the printed lines repeat.
    for name in ("rim_strikes", "rim_time", "bottom_outs", "top_outs", "airborne_time"):
        assert summary[name] == pytest.approx(scores[name].mean(), rel=1e-9), name
    assert summary["rim_time_percent"] == pytest.approx(10.0 * scores["rim_time"].mean(), rel=1e-9)
    assert summary["airborne_percent"] == pytest.approx(10.0 * scores["airborne_time"].mean(), rel=1e-9)
    assert summary["max_travel_used_percent"] == pytest.approx(-100.0 * scores["min_x1"].min())
    assert summary["max_tire_compression_percent"] == pytest.approx(100.0 * (1 - scores["min_x2"].min()))
    lines = {("rim strikes (tire fully compressed)", "per run"): "rim_strikes",
             ("time on the rim", "s per run"): "rim_time",
             ("time on the rim", "% of the run"): "rim_time_percent",
             ("bottom-outs (past full compression)", "per run"): "bottom_outs",
             ("time airborne", "s per run"): "airborne_time",
             ("time airborne", "% of the run"): "airborne_percent"}
    for (label, unit), name in lines.items():
        assert printed(stdout, label, unit) == pytest.approx(summary[name], abs=5e-4), name


@pytest.mark.slow
def test_simulate_takes_a_design_from_a_results_csv(fmu_path, tmp_path):
    rows = pd.DataFrame([dict(zip(design.NAMES, design.DEFAULT), score=5.0),
                         dict(zip(design.NAMES, design.parse("k1=4.4")), score=4.0)])
    rows.to_csv(tmp_path / "results.csv", index=False)
    result = cli("simulate", "--from-csv", tmp_path / "results.csv", "--row", "best", "--seeds", "1",
                 "--out", tmp_path / "sim", "--fmu", fmu_path)
    assert result.returncode == 0, result.stderr
    assert "k1=4.4 kN/m" in result.stdout


@pytest.mark.slow
def test_simulate_records_an_unstable_design_as_a_result(fmu_path, tmp_path):
    result = cli("simulate", "--design", "k2=1e8", "--seeds", "1", "--trace-seeds", "1",
                 "--trace-interval", "0.01", "--out", tmp_path / "sim", "--fmu", fmu_path)
    assert result.returncode == 0, result.stderr
    assert "FAILED" in result.stdout and "max_steps" in result.stdout
    assert pd.read_csv(tmp_path / "sim" / "scores.csv")["failed"].tolist() == [True]


@pytest.mark.parametrize("args, message", [
    (["--design", "k9=1"], "unknown parameter 'k9'"),
    (["--seeds", "5-1"], "not a seed list"),
    (["--fmu", "/nonexistent/QuarterBike.fmu"], "does not exist"),
    (["--from-csv", "/nonexistent.csv"], "'/nonexistent.csv': No such file or directory"),
])
@pytest.mark.slow
def test_simulate_bad_input_names_the_problem(tmp_path, args, message):
    result = cli("simulate", "--seeds", "1", "--out", tmp_path, *args)  # a later --seeds wins
    assert result.returncode != 0
    assert message in result.stderr


@pytest.mark.slow
def test_terrain_export_matches_the_generator_and_runs_in_the_fmu(fmu_path, tmp_path):
    out = tmp_path / "seed7.csv"
    result = cli("terrain", "--seed", "7", "--out", out)
    assert result.returncode == 0, result.stderr
    table = pd.read_csv(out)
    assert list(table.columns) == ["time", "y_ground"]
    assert np.array_equal(table["y_ground"].to_numpy(), terrain.table(7)[1])
    # Any FMI tool can use it: here fmpy, through the FMU's terrain_file parameter.
    from fmpy import simulate_fmu
    run = simulate_fmu(str(fmu_path), stop_time=2.0, start_values={"terrain_file": str(out)})
    assert run["yg"][-1] == pytest.approx(np.interp(2.0, table["time"], table["y_ground"]), abs=1e-12)


@pytest.mark.slow
def test_simulate_rides_the_terrain_of_its_config_and_flags_override_it(fmu_path, tmp_path):
    from orchestrator.study import config
    from orchestrator.sim.evaluator import Evaluator
    study = tmp_path / "iso.toml"
    study.write_text('[terrain]\nsource = "iso8608"\niso_class = "E"\n[evaluation]\nseeds = "4-9"\n')
    out = tmp_path / "sim"
    result = cli("simulate", "--config", study, "--seeds", "4-5", "--out", out, "--fmu", fmu_path)
    assert result.returncode == 0, result.stderr
    scores = pd.read_csv(out / "scores.csv")
    assert scores["seed"].tolist() == [4, 5]                     # --seeds over the config's 4-9
    settings = config.settings_of(config.load(study))
    evaluator = Evaluator(settings, tmp_path / "terrain", fmu_path)
    try:
        for seed, rc in zip(scores["seed"], scores["ride_comfort"]):
            assert rc == evaluator.ride(design.DEFAULT, int(seed)).ride_comfort
    finally:
        evaluator.close()
    paper = cli("simulate", "--seeds", "4-5", "--out", tmp_path / "paper", "--fmu", fmu_path)
    assert paper.returncode == 0, paper.stderr
    assert (pd.read_csv(tmp_path / "paper" / "scores.csv")["ride_comfort"] != scores["ride_comfort"]).all()


@pytest.mark.slow
def test_simulate_with_a_bad_config_is_one_error_line(tmp_path):
    study = tmp_path / "bad.toml"
    study.write_text('[terrain]\nsource = "iso8608"\niso_class = "Q"\n')
    result = cli("simulate", "--config", study, "--out", tmp_path / "sim")
    assert result.returncode == 2
    assert result.stderr.strip().startswith("error: terrain.iso_class") and "\n" not in result.stderr.strip()


def simulate_in_process(design_text: str, out, fmu_path, monkeypatch, capsys) -> tuple[dict, str]:
    """`simulate --design DESIGN` on seed 1, in this process: the suptitle of every figure it
    writes (by file name) and what it prints."""
    from pathlib import Path

    from orchestrator import cli as commands
    from orchestrator.reports import style
    titles = {}
    real_save = style.save

    def save(fig, path):
        titles[Path(path).name] = fig.get_suptitle()
        return real_save(fig, path)

    monkeypatch.setattr(style, "save", save)
    status = commands.main(["simulate", "--design", design_text, "--seeds", "1", "--out", str(out),
                            "--fmu", str(fmu_path), "--no-progress"])
    assert status == 0
    return titles, capsys.readouterr().out


@pytest.mark.slow
def test_a_failed_ride_says_failed_in_its_figures_and_prints_no_statistic_of_it(fmu_path, tmp_path,
                                                                                 monkeypatch, capsys):
    """The huge damper of the issue stops its ride within milliseconds (max_steps)."""
    titles, stdout = simulate_in_process("b_RL=1e9,b_CL=1e9", tmp_path, fmu_path, monkeypatch, capsys)
    assert set(titles) == {"seed_0001_positions.png", "seed_0001_travel.png", "seed_0001_damping.png",
                           "telemetry.png"}
    for name, title in titles.items():
        assert re.match(r"FAILED at t = 0\.0\d+ s on seed 1: max_steps integrator steps", title), (name, title)
    assert "FAILED: seed 1:" in stdout
    assert "the ride on seed 1 failed at t = 0.0" in stdout
    for statistic in ("HSC", "LSR", "peak frame acceleration", "never left the ground"):
        assert statistic not in stdout, statistic
    assert "sag" in stdout                   # the design at rest is real, and still printed


@pytest.mark.slow
def test_a_calm_ride_prints_its_statistics_and_no_failure(fmu_path, tmp_path, monkeypatch, capsys):
    titles, stdout = simulate_in_process("k1=4.4,b_RL=0.24", tmp_path, fmu_path, monkeypatch, capsys)
    assert len(titles) == 4 and not any("FAILED" in title for title in titles.values())
    assert titles["telemetry.png"].startswith("Telemetry: design k1=4.4")
    assert re.search(r"simulated, seed 1: HSC \d+\.\d, LSC \d+\.\d, LSR \d+\.\d, HSR \d+\.\d", stdout)
    assert printed(stdout, "peak frame acceleration", "m/s^2") > 0
    assert "FAILED" not in stdout and "failed at" not in stdout
