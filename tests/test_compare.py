"""Comparing saved tunings: loading studies and CSV files, rescoring on fresh seeds through
the FMU, the written files, and clear errors for bad inputs."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest

from compare_helpers import run_compare
from orchestrator.analysis import compare
from orchestrator.reports import comparison
from orchestrator.analysis import rider
from orchestrator.analysis import telemetry
from orchestrator import design, limits
from orchestrator.problem import EvaluationSettings, SolverSettings
from orchestrator.sim.evaluator import Evaluator

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
RUN_COLUMNS = ["run_id", "optimizer", "w_gf", "w_rc", "trial", "seed", "best_score", "best_call",
               *design.NAMES, "best_ground_following", "best_ride_comfort", "calls",
               "distinct_points", "simulated_points", "failed_calls", "wall_time"]

CMA_55 = [4.39099, 26.2983, 0.419942, 0.236607, 0.713198, 0.639914, 2.73297, -5.30933]   # paper Table 2
GPS_01 = [3.55062, 27.4778, 0.51524, 0.203226, 0.677425, 0.286786, 1.99681, -5.00467]


def write_runs(directory, runs, name="demo", seeds=(1, 2, 3), extra=""):
    """A finished study's runs.csv and config.toml; runs: (optimizer, w_gf, w_rc, trial, best, x)."""
    directory.mkdir(parents=True)
    rows = []
    for optimizer, w_gf, w_rc, trial, best, x in runs:
        rows.append({"run_id": f"{optimizer}_w{w_gf:g}-{w_rc:g}_t{trial}", "optimizer": optimizer,
                     "w_gf": w_gf, "w_rc": w_rc, "trial": trial, "seed": trial, "best_score": best,
                     "best_call": 7, **dict(zip(design.NAMES, x)), "best_ground_following": 0.1,
                     "best_ride_comfort": 6.0, "calls": 10, "distinct_points": 9,
                     "simulated_points": 9, "failed_calls": 0, "wall_time": 1.0})
    pd.DataFrame(rows, columns=RUN_COLUMNS).to_csv(directory / "runs.csv", index=False)
    (directory / "config.toml").write_text(f'[study]\nname = "{name}"\n\n[evaluation]\n'
                                           f"seeds = {list(seeds)}\n{extra}")
    return directory


@pytest.fixture
def study(tmp_path):
    default = list(design.DEFAULT)
    return write_runs(tmp_path / "study_a", [
        ("gps", 0.5, 0.5, 0, 3.6, default),
        ("cma", 0.5, 0.5, 0, 3.2, CMA_55),
        ("cma", 0.5, 0.5, 1, math.inf, default),
        ("gps", 0.0, 1.0, 0, 5.8, GPS_01),
        ("pso", 0.0, 1.0, 0, 5.9, default),
    ])


def test_a_study_and_a_csv_file_load_with_their_labels(study, tmp_path):
    tunings_csv = tmp_path / "my_tunings.csv"
    pd.DataFrame([dict(zip(design.NAMES, design.DEFAULT)), dict(zip(design.NAMES, GPS_01))]).assign(
        w_gf=[1.0, 0.0], w_rc=[0.0, 1.0]).to_csv(tunings_csv, index=False)
    labelled = tmp_path / "labelled.csv"
    pd.DataFrame([{"label": "shop setup", **dict(zip(design.NAMES, CMA_55)), "score": 3.3}]).to_csv(
        labelled, index=False)

    table = compare.load_tunings([study, tunings_csv, labelled])
    assert list(table["label"]) == ["demo: cma [0.5, 0.5]", "demo: gps [0.0, 1.0]",
                                    "my_tunings row 0", "my_tunings row 1", "shop setup"]
    assert list(table.columns) == compare.TUNING_COLUMNS
    assert list(table["saved_score"][:2]) == [3.2, 5.8]
    assert np.isnan(table["saved_score"][2]) and table["saved_score"][4] == 3.3
    assert list(table.loc[0, list(design.NAMES)]) == CMA_55
    assert list(table.loc[3, list(design.NAMES)]) == GPS_01
    assert (table.loc[2, "w_gf"], table.loc[2, "w_rc"]) == (1.0, 0.0)
    assert np.isnan(table.loc[4, "w_gf"])
    assert list(table["run_id"][:2]) == ["cma_w0.5-0.5_t0", "gps_w0-1_t0"]


def test_all_runs_and_unique_labels(study):
    table = compare.load_tunings([study], all_runs=True)
    assert list(table["label"]) == ["demo: gps_w0.5-0.5_t0", "demo: cma_w0.5-0.5_t0", "demo: cma_w0.5-0.5_t1",
                                    "demo: gps_w0-1_t0", "demo: pso_w0-1_t0"]
    twice = compare.load_tunings([study, study])
    assert list(twice["label"]) == ["demo: cma [0.5, 0.5]", "demo: gps [0.0, 1.0]",
                                    "demo: cma [0.5, 0.5] #2", "demo: gps [0.0, 1.0] #2"]


def test_a_table2_csv_with_units_in_its_header_loads(tmp_path):
    path = tmp_path / "table2.csv"
    row = {"weighting": "[0.5, 0.5]", "w_gf": 0.5, "w_rc": 0.5, "optimizer": "cma",
           "run_id": "cma_w0.5-0.5_t0", "score": 3.2, "ground_following": 0.1, "ride_comfort [m/s^2]": 6.3,
           **{f"{p.name} [{p.unit}]": v for p, v in zip(design.PARAMETERS, CMA_55)}}
    pd.DataFrame([row]).to_csv(path, index=False)
    [tuning] = compare.load_tunings([path]).to_dict("records")
    assert tuning["label"] == "cma_w0.5-0.5_t0"
    assert [tuning[n] for n in design.NAMES] == CMA_55
    assert (tuning["saved_score"], tuning["saved_ride_comfort"]) == (3.2, 6.3)


def test_a_study_in_progress_loads_from_its_evaluations(tmp_path):
    directory = tmp_path / "running"
    directory.mkdir()
    columns = ["run_id", "optimizer", "w_gf", "w_rc", "trial", "seed", "call", "batch", *design.NAMES,
               "ground_following", "ride_comfort", "penalty", "score", "failed", "failed_seeds",
               "reason", "cached", "wall_time"]
    rows = [["gps_w0.5-0.5_t0", "gps", 0.5, 0.5, 0, 0, call, call - 1, *x, 0.1, 6.0, 0.0, score, False,
             "", "", False, 0.1] for call, (x, score) in enumerate([(design.DEFAULT, 4.0), (CMA_55, 3.0)], 1)]
    pd.DataFrame(rows, columns=columns).to_csv(directory / "evaluations.csv", index=False)
    [tuning] = compare.load_tunings([directory]).to_dict("records")
    assert tuning["label"] == "running: gps [0.5, 0.5]" and tuning["saved_score"] == 3.0
    assert [tuning[n] for n in design.NAMES] == CMA_55


@pytest.mark.parametrize("make, message", [
    (lambda d: d / "missing", "no such study directory or CSV file"),
    (lambda d: d, "is a directory but not a study: it has neither runs.csv nor evaluations.csv"),
    (lambda d: _write(d / "few.csv", "k1,k2\n6,20\n"), "lacks the design column(s) b_RH, b_RL"),
    (lambda d: _write(d / "text.csv", ",".join(design.NAMES) + "\n6,20,1,1,soft,1,2,-2\n"),
     "line 2, column b_CL: the cell has 'soft'"),
    (lambda d: _write(d / "empty.csv", ""), "is empty"),
    (lambda d: _write(d / "header.csv", ",".join(design.NAMES) + "\n"), "has a header but no tuning rows"),
])
def test_bad_inputs_give_clear_errors(tmp_path, make, message):
    target = make(tmp_path)
    with pytest.raises((ValueError, FileNotFoundError)) as error:
        compare.load_tunings([target])
    assert message in str(error.value)
    assert str(target) in str(error.value)


def test_a_study_whose_runs_csv_lacks_columns(tmp_path):
    directory = tmp_path / "broken"
    directory.mkdir()
    (directory / "runs.csv").write_text("run_id,optimizer\nx,gps\n")
    with pytest.raises(ValueError, match="runs.csv lacks the column"):
        compare.load_tunings([directory])
    with pytest.raises(ValueError, match="nothing to compare"):
        compare.load_tunings([])


def _write(path, text):
    path.write_text(text)
    return path


# --------------------------------------------------------------------------- through the FMU

@pytest.mark.slow
def test_rescoring_matches_the_evaluator(study, tmp_path, fmu_path, monkeypatch):
    monkeypatch.setattr(compare, "TELEMETRY_SEEDS", 1)   # trace fewer seeds than are rescored
    settings = EvaluationSettings(seeds=(1, 2), solver=SolverSettings(version=1))   # the study's (saved before versions)
    result = run_compare([study], tmp_path / "out", rescore_seeds=(101, 102), fmu_path=fmu_path,
                                 workers=2, settings=settings)
    table = result.table
    assert list(table["label"]) == ["demo: cma [0.5, 0.5]", "demo: gps [0.0, 1.0]"]
    assert result.rescore_seeds == (101, 102) and result.settings.seeds == (101, 102)
    assert result.telemetry_seeds == (101,)

    fresh = dataclasses.replace(settings, seeds=(101, 102))
    evaluator = Evaluator(fresh, tmp_path / "terrain", fmu_path)
    try:
        for _, row in table.iterrows():
            x = row[list(design.NAMES)].to_numpy(dtype=float)
            point = evaluator.evaluate(x)
            expected = point.score((row["w_gf"], row["w_rc"]))
            assert math.isfinite(row["rescored_score"])
            assert row["rescored_score"] == expected
            assert row["rescored_ground_following"] == point.ground_following
            assert row["rescored_ride_comfort"] == point.ride_comfort
            assert row["score_change"] == pytest.approx(expected - row["saved_score"])
            summary = rider.static_summary(x, evaluator.static_outputs(x), fresh.model.m1)
            for key, value in summary.items():
                assert row[key] == pytest.approx(value)
            assert 0 < row["sag_percent"] < 100 and 0 < row["tire_compression_percent"] < 100
            # The same evaluation judges the tuning, on the rescoring seeds.
            assert bool(row["plausible"]) == point.plausible
            assert row["implausible_reasons"] == point.implausible_reasons
            for name in ("rim_strikes", "rim_time", "bottom_outs", "airborne_time"):
                assert row[name] == getattr(point.facts, name)
            # The telemetry is that of the tuning's traces on the first TELEMETRY_SEEDS rescoring seeds.
            traces = [evaluator.ride(x, 101, compare.TRACE_INTERVAL).trace]
            expected = telemetry.analyse(traces, x, fresh.model, row["label"], row["sag_percent"])
            got = result.telemetry[row["label"]]
            pd.testing.assert_frame_equal(got.zones, expected.zones)
            np.testing.assert_array_equal(got.travel.percent, expected.travel.percent)
            assert got.sag_percent == pytest.approx(row["sag_percent"])
    finally:
        evaluator.close()

    out = tmp_path / "out"
    assert {p.name for p in result.paths} == {"comparison.csv", "comparison.md", "comparison.png",
                                              "comparison_telemetry.png"}
    assert (out / "comparison.png").read_bytes()[:8] == PNG_SIGNATURE
    assert (out / "comparison_telemetry.png").read_bytes()[:8] == PNG_SIGNATURE
    assert "[comparison_telemetry.png](comparison_telemetry.png)" in (out / "comparison.md").read_text()
    saved = pd.read_csv(out / "comparison.csv")
    assert list(saved["label"]) == list(table["label"])
    assert list(saved["rescored_score"]) == pytest.approx(list(table["rescored_score"]))
    assert list(saved["plausible"]) == list(table["plausible"])
    assert "active_limits" not in saved.columns
    markdown = (out / "comparison.md").read_text()
    assert "| demo: cma [0.5, 0.5] | [0.5, 0.5] | 3.2 |" in markdown
    assert "terrain seeds 101, 102" in markdown
    assert "plausibility judged on terrain seeds 101, 102 (the rescoring seeds)" in markdown
    text = comparison.format_comparison(result)
    assert "rescored on terrain seeds 101, 102 (2 seeds no compared study rode)" in text
    assert "demo: gps [0.0, 1.0]" in text and "comparison.png" in text
    assert list(saved["saved_on"]) == ["seeds 1-3 (study demo)"] * 2
    assert list(saved["rescored_on"]) == ["seeds 101, 102 (the config given)"] * 2


@pytest.mark.slow
def test_a_change_compares_only_scores_of_one_problem(study, tmp_path, fmu_path):
    """The demo study was saved before solver versions (version 1): rescored under version 2
    its tunings get no Change, and a note says why; the headline says whose seeds were rescored."""
    other = write_runs(tmp_path / "other", [("gps", 0.5, 0.5, 0, 3.0, GPS_01)], name="other", seeds=(4, 5),
                       extra="solver = 2\n")
    result = run_compare([study, other], tmp_path / "out", rescore_seeds=(5, 6), fmu_path=fmu_path, workers=1,
                         settings=EvaluationSettings(seeds=(1,)))
    table = result.table
    assert list(table["saved_on"]) == ["seeds 1-3 (study demo)"] * 2 + ["seeds 4, 5 (study other)"]
    assert table["score_change"][:2].isna().all() and np.isfinite(table.loc[2, "score_change"])
    assert any(n.startswith("Change left out for demo: cma [0.5, 0.5], demo: gps [0.0, 1.0]: the saved score is "
                            "of another problem") for n in result.notes)
    assert any(n.startswith("the saved scores were computed on different seeds or problems") and
               "on seeds 1-3 (study demo)" in n and "on seeds 4, 5 (study other)" in n for n in result.notes)
    headline = comparison.format_comparison(result).splitlines()[0]
    assert headline == "3 tunings, rescored on terrain seeds 5, 6 (2 seeds, of which 5 ridden by the studies " \
                       "compared: not all fresh)"


@pytest.mark.slow
def test_compare_without_rescoring_still_gives_the_rider_summary(study, tmp_path, fmu_path):
    csv = tmp_path / "bad.csv"
    unphysical = list(design.DEFAULT)
    unphysical[0] = -1.0
    pd.DataFrame([dict(zip(design.NAMES, unphysical))]).to_csv(csv, index=False)
    result = run_compare([study, csv], tmp_path / "plain", fmu_path=fmu_path, workers=1,
                                 settings=EvaluationSettings(seeds=(1,)))
    table = result.table
    assert "rescored_score" not in table.columns
    assert table["sag_percent"][:2].notna().all()
    assert np.isnan(table["sag_percent"][2])
    assert not table.loc[2, "plausible"] and table.loc[2, "implausible_reasons"] == "unphysical"
    assert list(table["plausible"]) == list(table["implausible_reasons"] == "")
    assert table["rim_time"][:2].notna().all() and np.isnan(table.loc[2, "rim_time"])
    assert table.loc[0, "zeta_RL"] == pytest.approx(design.damping_ratios(CMA_55)["b_RL"])
    assert any("bad row 0" in note for note in result.notes)
    assert list(result.telemetry) == list(table["label"][:2])
    assert any(note.startswith("no telemetry") and note.endswith("bad row 0") for note in result.notes)
    markdown = (tmp_path / "plain" / "comparison.md").read_text()
    assert "| demo: cma [0.5, 0.5] | [0.5, 0.5] | 3.2 |" in markdown
    assert "Rescored score" not in markdown
    assert (tmp_path / "plain" / "comparison.png").read_bytes()[:8] == PNG_SIGNATURE


@pytest.mark.slow
def test_rescoring_on_the_studys_own_seeds_is_flagged(study, tmp_path, fmu_path):
    result = run_compare([study], tmp_path / "same", rescore_seeds=(3, 4), fmu_path=fmu_path,
                                 workers=1, settings=EvaluationSettings(seeds=(1,)))
    assert any("seed(s) 3" in note and "not fresh" in note for note in result.notes)
    with pytest.raises(ValueError, match="rescore_seeds is empty"):
        run_compare([study], tmp_path / "none", rescore_seeds=(), fmu_path=fmu_path)


@pytest.mark.slow
def test_the_studys_own_settings_are_used_by_default(tmp_path, fmu_path):
    heavy = write_runs(tmp_path / "heavy", [("cma", 0.5, 0.5, 0, 3.2, CMA_55)], name="heavy",
                       extra="duration = 2.0\n\n[model]\nm1 = 60.0\n")
    plain = write_runs(tmp_path / "plain", [("gps", 0.0, 1.0, 0, 5.8, GPS_01)], name="plain")
    result = run_compare([heavy, plain], tmp_path / "out", fmu_path=fmu_path, workers=1)
    assert result.settings.model.m1 == 60.0 and result.settings.duration == 2.0
    assert result.table.loc[0, "zeta_RL"] == pytest.approx(design.damping_ratios(CMA_55, 60.0)["b_RL"])
    assert "model, solver and terrain settings: those of study heavy" in result.notes
    # Judged on the first study's own seeds, by the rules of its config.toml.
    assert result.settings.seeds == (1, 2, 3) and result.telemetry_seeds == (1,)
    assert any(note.startswith("plausibility judged on terrain seeds 1-3 (the seeds of study heavy), by the "
                               "[plausibility] rules of study heavy's config.toml (the default rules)")
               for note in result.notes)
    assert any(note.startswith("study plain has other model, solver or terrain settings") for note in result.notes)


# --------------------------------------------------------------------------- plausibility and limits

RIM_RIDER = design.parse("k1=3.6,k2=0.07")       # a tire too soft to carry the bike: it rides on its rim


def tunings_file(path, tunings):
    """A tunings CSV: label -> design."""
    pd.DataFrame([{"label": label, **dict(zip(design.NAMES, x))} for label, x in tunings.items()]).to_csv(
        path, index=False)
    return path


@pytest.mark.slow
def test_every_tuning_is_judged_on_the_settings_seeds(tmp_path, fmu_path, monkeypatch):
    unphysical = design.parse("k1=-1")
    csv = tunings_file(tmp_path / "tunings.csv", {"default": design.DEFAULT, "rim rider": RIM_RIDER,
                                                  "broken": unphysical})
    settings = EvaluationSettings(seeds=(1, 2))
    evaluated = []
    from orchestrator.sim import tasks
    original = tasks.evaluate_points
    monkeypatch.setattr(tasks, "evaluate_points",
                        lambda pool, points, *counting: evaluated.append(len(points)) or original(pool, points, *counting))
    result = run_compare([csv], tmp_path / "out", fmu_path=fmu_path, workers=2, settings=settings)
    assert evaluated == [3]
    assert result.settings.seeds == (1, 2) and result.telemetry_seeds == (1,)

    saved = pd.read_csv(tmp_path / "out" / "comparison.csv", keep_default_na=False)
    for column in ("rim_strikes", "rim_time", "bottom_outs", "airborne_time", "plausible",
                   "implausible_reasons"):
        assert column in saved.columns
    assert "active_limits" not in saved.columns and "rescored_score" not in saved.columns
    assert list(saved["plausible"]) == [True, False, False]
    assert list(saved["implausible_reasons"])[0] == "" and list(saved["implausible_reasons"])[2] == "unphysical"
    assert "static tire compression" in saved.loc[1, "implausible_reasons"]

    # The judgement and the ride events are those of the evaluator on the settings' seeds.
    evaluator = Evaluator(settings, tmp_path / "terrain", fmu_path)
    try:
        for i, x in enumerate((design.DEFAULT, RIM_RIDER)):
            point = evaluator.evaluate(x)
            row = result.table.loc[i]
            assert bool(row["plausible"]) == point.plausible
            assert row["implausible_reasons"] == point.implausible_reasons
            for name in ("rim_strikes", "rim_time", "bottom_outs", "airborne_time"):
                assert row[name] == getattr(point.facts, name)
    finally:
        evaluator.close()
    assert result.table.loc[1, "rim_time"] > 0.5 * settings.duration
    assert np.isnan(result.table.loc[2, "rim_strikes"])

    markdown = (tmp_path / "out" / "comparison.md").read_text()
    [rim_line] = [line for line in markdown.splitlines() if line.startswith("| rim rider |")
                  and "Plausible" not in line and "%" in line]
    assert "| **no**: " in rim_line and "static tire compression" in rim_line
    assert [line for line in markdown.splitlines() if line.startswith("| default |")][-1].endswith("| yes |")
    assert "| Plausible |" in markdown and "Active limits" not in markdown
    assert any(note.startswith("plausibility judged on terrain seeds 1, 2 (the seeds of the settings given)")
               and "the default plausibility rules" in note for note in result.notes)
    text = comparison.format_comparison(result)
    assert "Plausible" in text and "no: " in text and "static tire compression" in text
    assert "Active limits" not in text


@pytest.mark.slow
def test_a_constrained_comparison_names_the_active_limits(tmp_path, fmu_path):
    on_bound = design.parse("k2=46")
    csv = tunings_file(tmp_path / "tunings.csv", {"on the bound": on_bound, "default": design.DEFAULT})
    settings = dataclasses.replace(EvaluationSettings(seeds=(1, 2)),
                                   constraint_limits=limits.Limits(bounds=(("k2", 46.0, 131.0),)))
    result = run_compare([csv], tmp_path / "out", rescore_seeds=(101,), fmu_path=fmu_path,
                                 workers=2, settings=settings)
    assert result.constrained and result.settings.seeds == (101,)
    saved = pd.read_csv(tmp_path / "out" / "comparison.csv", keep_default_na=False)
    assert "active_limits" in saved.columns
    assert "k2 >= 46" in saved.loc[0, "active_limits"]
    assert "k2 >= 46" in saved.loc[1, "active_limits"]           # the default's k2 = 20 is beyond it
    assert "k2 <= 131" not in saved.loc[0, "active_limits"]
    # One evaluation on the rescoring seeds serves both: its penalty has the violated limit.
    assert saved.loc[1, "rescored_penalty"] > saved.loc[0, "rescored_penalty"] + 100.0
    markdown = (tmp_path / "out" / "comparison.md").read_text()
    assert "| Plausible | Active limits |" in markdown
    assert any(line.startswith("| on the bound |") and "k2 >= 46 kN/m |" in line
               for line in markdown.splitlines())
    assert any(note.startswith("plausibility judged on terrain seeds 101 (the rescoring seeds)")
               for note in result.notes)
    assert any(note.startswith("active limits: the constraint limits of the settings given")
               for note in result.notes)
    assert "Active limits" in comparison.format_comparison(result)


def _tunings_table(same: bool) -> pd.DataFrame:
    from orchestrator import design
    rows = []
    for i, label in enumerate(("soft", "copy of soft", "firm")):
        x = design.DEFAULT * (1.0 if (same and i < 2) else 1.0 + 0.2 * i)
        rows.append({"label": label, "w_gf": 0.5, "w_rc": 0.5, "saved_score": 3.0 + 0.1 * i,
                     "plausible": True, **dict(zip(design.NAMES, x))})
    return pd.DataFrame(rows)


def test_identical_tunings_are_named_as_identical_in_the_comparison_figure():
    from types import SimpleNamespace
    fig = comparison.comparison_figure(SimpleNamespace(table=_tunings_table(True), rescore_seeds=None))
    parameters = [ax for ax in fig.get_axes() if ax.get_legend() is not None
                  and ax.get_title(loc="left").startswith("(b)")][0]
    labels = [t.get_text() for t in parameters.get_legend().get_texts()]
    assert "soft = copy of soft" in labels and "copy of soft" not in labels and "firm" in labels
    assert "identical tunings: soft = copy of soft" in fig._suptitle.get_text()


def test_different_tunings_each_have_their_line():
    from types import SimpleNamespace
    fig = comparison.comparison_figure(SimpleNamespace(table=_tunings_table(False), rescore_seeds=None))
    assert "identical" not in fig._suptitle.get_text()
    labels = [t.get_text() for ax in fig.get_axes() if ax.get_legend() is not None
              for t in ax.get_legend().get_texts()]
    assert {"soft", "copy of soft", "firm"} <= set(labels)
