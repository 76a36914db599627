"""Sensitivity around a design: the sweeps' grid, the window and the +-10 % changes against a
hand-built score, the window's ends (the score, a limit located by bisection, a bound, a
failure, open), the scoring (each point once), the figure from the CSV alone, a real sweep's
edge at the sag limit, and (slow) the study's sweeps, their resume and `simulate --sensitivity`."""
from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from helpers import cli
from orchestrator import design, limits, physics
from orchestrator.problem import TuningProblem
from orchestrator.sim.outcomes import PointResult
from orchestrator.study import config, sensitivity
from orchestrator.reports import sensitivity as sensitivity_report

REALISTIC = config.problem_of(config.load("configs/realistic.toml"))
PAPER = TuningProblem()
TUNED = np.array([6.85, 61.7, 0.73, 0.57, 0.52, 0.59, 1.1, -1.96])     # a realistic study's best


def quadratic_scorer(centre, curvature, floor=2.0):
    """A hand-built score: floor + sum_i curvature_i * (x_i - centre_i)^2, as GF with RC 0."""
    def score(points):
        return [PointResult(design.as_vector(x), floor + float(np.sum(curvature * (np.asarray(x) - centre) ** 2)),
                            0.0, 0.0, False, "", facts=limits.RideFacts.unknown(10.0), plausible=True)
                for x in points]
    return score


@pytest.mark.parametrize("problem", [PAPER, REALISTIC], ids=["paper", "realistic"])
@pytest.mark.parametrize("x", [design.DEFAULT, TUNED], ids=["default", "tuned"])
def test_each_sweep_holds_the_design_and_its_10_percent_moves(problem, x):
    found = sensitivity.sweeps(x, problem)
    assert [s.parameter for s in found] == list(design.NAMES)
    for sweep, value in zip(found, x):
        assert len(sweep.values) >= 9, sweep
        assert list(sweep.values) == sorted(set(sweep.values))
        for exact in (value, value * (1 - 0.1), value * (1 + 0.1)):
            assert exact in sweep.values, (sweep.parameter, exact)
        assert all(design.unphysical_reason(p) is None for p in sweep.designs(x))
        moved = [p for p in sweep.designs(x) if not np.array_equal(p, x)]
        assert all(np.count_nonzero(p != x) == 1 for p in moved)    # one parameter at a time


def test_k2_spans_the_constraint_bounds_and_dampers_half_to_one_and_a_half():
    found = {s.parameter: s.values for s in sensitivity.sweeps(TUNED, REALISTIC)}
    assert min(found["k2"]) == 46.0 and max(found["k2"]) == 131.0
    unbounded = {s.parameter: s.values for s in sensitivity.sweeps(TUNED, PAPER)}
    assert min(unbounded["k2"]) == pytest.approx(0.5 * TUNED[1]) and max(unbounded["k2"]) == pytest.approx(1.5 * TUNED[1])
    assert min(found["b_RL"]) == pytest.approx(0.5 * TUNED[3]) and max(found["b_RL"]) == pytest.approx(1.5 * TUNED[3])


def test_a_bound_reaching_past_zero_gives_no_unphysical_point(tmp_path):
    """A new config refuses such a bound, a study saved before that rule may have one."""
    saved = tmp_path / "config.toml"
    saved.write_text("[constraints]\nbounds.b_RH = [-1.0, 2.0]\n")
    problem = config.problem_of(config.load_saved(saved))
    [sweep] = [s for s in sensitivity.sweeps(TUNED, problem) if s.parameter == "b_RH"]
    assert min(sweep.values) > 0 and max(sweep.values) == 2.0 and len(sweep.values) >= 9


def test_k1_is_swept_over_the_sag_ten_points_either_side():
    [sweep] = [s for s in sensitivity.sweeps(TUNED, REALISTIC) if s.parameter == "k1"]
    sags = [physics.sag_for_k1(v * 1e3) for v in sweep.values]
    design_sag = physics.sag_for_k1(TUNED[0] * 1e3)
    assert min(sags) == pytest.approx(design_sag - 10, abs=1e-6)
    assert max(sags) == pytest.approx(design_sag + 10, abs=1e-6)


def test_the_sag_model_is_the_fmus_static_equilibrium(tmp_path):
    from orchestrator.problem import EvaluationSettings
    from orchestrator.sim.evaluator import Evaluator
    evaluator = Evaluator(EvaluationSettings(seeds=(1,)), tmp_path)
    try:
        for sag in (20.0, 30.0, 45.0):
            x = TUNED.copy()
            x[0] = physics.k1_for_sag(sag) / 1e3
            assert limits.sag_percent(evaluator.static_outputs(x)) == pytest.approx(sag, abs=1e-3)
    finally:
        evaluator.close()


def test_the_window_of_a_quadratic_is_its_analytic_window_within_the_grid():
    v0, a, c = 0.6, 3.0, 2.0
    values = np.linspace(0.0, 1.2, 2401)
    low, high, low_open, high_open = sensitivity.window(values, c + a * (values - v0) ** 2, values[1200])
    half = math.sqrt(0.01 * c / a)
    spacing = values[1] - values[0]
    assert abs(low - (v0 - half)) < spacing and abs(high - (v0 + half)) < spacing
    assert low > v0 - half and high < v0 + half     # the chord of a convex curve crosses first
    assert not low_open and not high_open


@pytest.mark.parametrize("problem", [PAPER, REALISTIC], ids=["paper", "realistic"])
def test_the_study_grid_finds_the_window_and_the_10_percent_change_of_a_quadratic_score(problem):
    # Each parameter's window half-width is 15 % of its value: inside every sweep.
    floor, half = 2.0, 0.15
    curvature = 0.01 * floor / (half * TUNED) ** 2
    rows = pd.DataFrame(sensitivity.sweep_around({(1.0, 0.0): TUNED}, problem, quadratic_scorer(TUNED, curvature)
                                                 )[(1.0, 0.0)])
    for i, name in enumerate(design.NAMES):
        part = rows[rows["parameter"] == name].sort_values("value")
        summary = part.iloc[0]
        values = part["value"].to_numpy()
        v0 = TUNED[i]
        expected = sorted([v0 - half * abs(v0), v0 + half * abs(v0)])
        for end, exact in zip(("window_low", "window_high"), expected):
            assert values[0] < exact < values[-1]
            gap = np.diff(values)[np.searchsorted(values, exact) - 1]      # the grid cell it lies in
            assert abs(summary[end] - exact) <= gap, (name, end, summary[end], exact)
        change = curvature[i] * (0.1 * v0) ** 2
        assert summary["change_minus_10"] == pytest.approx(change, rel=1e-9)
        assert summary["change_plus_10"] == pytest.approx(change, rel=1e-9)
        assert summary["change_plus_10_percent"] == pytest.approx(100 * change / floor, rel=1e-9)
        assert summary["design_score"] == floor
        assert not summary["window_low_open"] and not summary["window_high_open"]


def test_a_flat_score_has_an_open_window_and_a_failed_neighbour_closes_it():
    values = np.array([1.0, 2.0, 3.0, 4.0, 5.0])
    assert sensitivity.window(values, np.full(5, 7.0), 3.0) == (1.0, 5.0, True, True)
    scores = np.array([7.0, 7.0, 7.0, 7.0, math.inf])
    assert sensitivity.window(values, scores, 3.0) == (1.0, 4.0, True, False)
    low, high = sensitivity.window_edges(values, scores, 3.0)
    assert (low.kind, high.kind, high.beyond) == ("open", "failure", 5.0)
    assert all(math.isnan(v) for v in sensitivity.window(values, np.full(5, math.inf), 3.0)[:2])


def test_each_point_is_scored_once_and_known_points_not_at_all():
    calls = []
    scorer = quadratic_scorer(TUNED, np.ones(8))

    def counting(points):
        calls.append([sensitivity.design_key(p) for p in points])
        return scorer(points)

    known = {sensitivity.design_key(TUNED): scorer([TUNED])[0]}
    tables = sensitivity.sweep_around({(1.0, 0.0): TUNED, (0.0, 1.0): TUNED}, REALISTIC, counting, known)
    [batch] = calls
    assert len(batch) == len(set(batch)) and sensitivity.design_key(TUNED) not in batch
    distinct = {tuple(r[n] for n in design.NAMES) for r in tables[(1.0, 0.0)]}
    assert len(batch) == len(distinct) - 1
    assert len(tables[(1.0, 0.0)]) == len(tables[(0.0, 1.0)]) >= 8 * 9


def test_a_failed_point_is_a_row_with_its_reason():
    def scorer(points):
        good = quadratic_scorer(TUNED, np.ones(8))(points)
        return [sensitivity_failed(p) if p.x[3] > TUNED[3] * 1.3 else p for p in good]

    rows = pd.DataFrame(sensitivity.sweep_around({(0.5, 0.5): TUNED}, REALISTIC, scorer)[(0.5, 0.5)])
    failed = rows[rows["failed"]]
    assert len(failed) and (failed["parameter"] == "b_RL").all() and np.isinf(failed["score"]).all()
    assert (failed["reason"] == "seed 1: the step size fell below its floor").all()


def sensitivity_failed(point):
    from orchestrator.sim.outcomes import failed_point
    return failed_point(point.x, "seed 1: the step size fell below its floor")


def test_rows_name_the_limits_they_break():
    rows = pd.DataFrame(sensitivity.sweep_around({(0.5, 0.5): TUNED}, REALISTIC,
                                                 quadratic_scorer(TUNED, np.ones(8)))[(0.5, 0.5)])
    k2 = rows[rows["parameter"] == "k2"]
    assert (k2[k2["value"] > 131.0]["broken_limits"].str.contains("k2")).all()
    stiff_rebound = rows[(rows["parameter"] == "b_RL") & (rows["value"] >= 1.5 * TUNED[3] - 1e-12)]
    zeta = design.damping_ratios(stiff_rebound.iloc[0][list(design.NAMES)].to_numpy(float))["b_RL"]
    assert (zeta >= 1.0) == stiff_rebound.iloc[0]["broken_limits"].startswith("zeta_RL")


def test_the_figure_and_summary_come_from_the_csv_alone(tmp_path):
    tables = sensitivity.sweep_around({(0.5, 0.5): TUNED}, REALISTIC, quadratic_scorer(TUNED, np.ones(8)))
    [(weights, table, png)] = sensitivity_report.write_sweeps(tables, tmp_path)
    assert weights == (0.5, 0.5) and png == tmp_path / "sensitivity_w0.5-0.5.png"
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert list(table.columns) == list(sensitivity.COLUMNS)
    lines = sensitivity_report.summary_lines(table, png.name, "sensitivity_w0.5-0.5.csv")
    name, change, _ = sensitivity_report.strongest(table)
    table_lines = [line for line in "\n".join(lines).splitlines() if line.startswith("| ")]
    assert f"**{name}**" in lines[0] and len(table_lines) == 2 + 8


def test_every_panel_of_the_figure_names_its_axes(tmp_path, monkeypatch):
    tables = sensitivity.sweep_around({(0.5, 0.5): TUNED}, REALISTIC, quadratic_scorer(TUNED, np.ones(8)))
    drawn = []
    monkeypatch.setattr(sensitivity_report.style, "save", lambda fig, path: drawn.append(fig) or Path(path))
    sensitivity_report.write_sweeps(tables, tmp_path)
    panels = [ax for ax in drawn[0].axes if ax.get_xlabel().split(" [")[0] in design.NAMES]
    assert len(panels) == 8
    assert all(ax.get_ylabel() == "score (w_gf GF + w_rc RC + penalty)" for ax in panels)


def test_the_reports_draw_sensitivity_without_fmpy():
    code = ("import sys; sys.modules['fmpy'] = None\n"
            "import orchestrator.reports.sensitivity, orchestrator.reports.writer, orchestrator.study.sensitivity\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr


def test_the_sensitivity_key_defaults_to_true_is_checked_and_changes_no_fingerprint():
    old = config.load(None)
    assert old["study"]["sensitivity"] is True
    skipped = config.load(None, {"study.sensitivity": False})
    assert config.fingerprint(skipped) == config.fingerprint(old)     # a resume may switch it
    without_key = {**old, "study": {k: v for k, v in old["study"].items() if k != "sensitivity"}}
    assert config.fingerprint(config.resolve(without_key)) == config.fingerprint(old)   # an older study
    with pytest.raises(config.ConfigError, match="study.sensitivity must be true or false"):
        config.load(None, {"study.sensitivity": "yes"})


# ---- The window's ends: a limit located by bisection, a bound -----------------------------------

LIMITED = TUNED.copy()
LIMITED[3] = 0.9          # b_RL: 1.5 times it breaks zeta_RL < 1, inside its sweep


def limited_scorer(problem, objective):
    """GF = objective(x) with RC 0, and the penalty the evaluator would give: the damping ratios'
    and the [constraints]', the sag being the frame's static balance (physics.sag_for_k1)."""
    s = problem.settings

    def score(points):
        results = []
        for x in map(design.as_vector, points):
            facts = dataclasses.replace(limits.RideFacts.unknown(10.0),
                                        sag_percent=physics.sag_for_k1(x[0] * 1e3, s.model))
            penalty = design.penalty(x, s.model.m1, s.constraints) + limits.penalty(
                limits.checks(s.constraint_limits, x, facts), s.constraints.penalty_weight)
            results.append(PointResult(x, float(objective(x)), 0.0, float(penalty), False, "", facts=facts,
                                       plausible=True))
        return results
    return score


def softer_is_better(x):
    """Lower with a softer spring, flat in everything else: the best lies on the sag limit."""
    return 2.0 + 0.3 * (x[0] - LIMITED[0])


def limited_rows(objective=softer_is_better, problem=REALISTIC, x=LIMITED) -> pd.DataFrame:
    return pd.DataFrame(sensitivity.sweep_around({(1.0, 0.0): x}, problem, limited_scorer(problem, objective))[(1.0, 0.0)])


def parameter_rows(rows: pd.DataFrame, name: str) -> pd.DataFrame:
    return rows[rows["parameter"] == name].sort_values("value")


def test_a_sag_limit_ends_the_window_where_bisection_locates_it():
    k1 = parameter_rows(limited_rows(), "k1")
    summary = k1.iloc[0]
    at_limit = physics.k1_for_sag(35.0, REALISTIC.settings.model) / 1e3
    assert summary["window_low_end"] == "limit" and not summary["window_low_open"]
    assert at_limit <= summary["window_low"] <= at_limit * (1 + sensitivity.RESOLUTION)   # just inside
    beyond = k1[k1["value"] < summary["window_low"]].iloc[-1]                # the bracket's other side
    assert summary["window_low"] - beyond["value"] <= sensitivity.RESOLUTION * summary["window_low"]
    assert beyond["value"] < at_limit
    assert beyond["broken_limits"].startswith("sag ") and beyond["bisection"]
    assert 0 < k1["bisection"].sum() <= sensitivity.MAX_BISECTIONS
    # The best value inside the window is the one just inside the limit, and it beats the design.
    assert summary["lowest_value"] == summary["window_low"] and summary["lowest_score"] < summary["design_score"]
    assert summary["window_high_end"] == "score"      # the straight line, as fine as the grid


def test_a_damping_ratio_limit_ends_the_window_where_bisection_locates_it():
    b_rl = parameter_rows(limited_rows(), "b_RL")
    summary = b_rl.iloc[0]
    critical = 2.0 * math.sqrt(REALISTIC.settings.model.m1 * LIMITED[0] * 1e3) / 1e3     # zeta_RL = 1
    assert summary["window_high_end"] == "limit" and summary["window_low_end"] == "open"
    assert critical * (1 - sensitivity.RESOLUTION) <= summary["window_high"] < critical
    assert b_rl[b_rl["value"] > summary["window_high"]].iloc[0]["broken_limits"].startswith("zeta_RL")


def test_a_sweep_that_ends_inside_the_window_at_a_bound_is_closed_by_it_not_open():
    k2 = parameter_rows(limited_rows(), "k2").iloc[0]          # flat in k2, swept over [46, 131]
    assert (k2["window_low"], k2["window_high"]) == (46.0, 131.0)
    assert (k2["window_low_end"], k2["window_high_end"]) == ("bound", "bound")
    assert not k2["window_low_open"] and not k2["window_high_open"]
    assert sensitivity_report.window_text(k2) == "46 (bound) to 131 (bound)"
    unbounded = parameter_rows(limited_rows(problem=PAPER), "k2").iloc[0]
    assert (unbounded["window_low_end"], unbounded["window_high_end"]) == ("open", "open")
    assert unbounded["window_low_open"] and unbounded["window_high_open"]
    assert sensitivity_report.window_text(unbounded) == "…30.85 to 92.55…"


def test_a_window_the_score_closes_inside_a_limits_cell_ends_where_the_score_crosses():
    # Steep below the design: the 1 % level is crossed at k1 = 6.846, before the sag limit
    # (6.79) that the grid's next point (6.51) breaks; bisection follows the score there.
    def steep(x):
        return 2.0 + 5.0 * max(LIMITED[0] - x[0], 0.0)

    k1 = parameter_rows(limited_rows(steep), "k1")
    summary = k1.iloc[0]
    assert summary["window_low_end"] == "score" and k1["bisection"].any()
    assert summary["window_low"] == pytest.approx(LIMITED[0] - 0.02 / 5.0, rel=1e-12)   # a straight line's crossing


def test_the_bisection_stops_at_its_budget(monkeypatch):
    monkeypatch.setattr(sensitivity, "RESOLUTION", 0.0)        # never narrow enough
    counts = limited_rows().groupby("parameter")["bisection"].sum()
    assert counts["k1"] == counts["b_RL"] == sensitivity.MAX_BISECTIONS
    assert counts.drop(["k1", "b_RL"]).eq(0).all()


def test_bisection_points_are_scored_once_in_rounds_and_the_table_is_the_same_every_time(tmp_path):
    calls = []
    scorer = limited_scorer(REALISTIC, softer_is_better)

    def counting(points):
        calls.append([sensitivity.design_key(p) for p in points])
        return scorer(points)

    known = {sensitivity.design_key(LIMITED): scorer([LIMITED])[0]}
    weightings = {(1.0, 0.0): LIMITED, (0.5, 0.5): LIMITED}
    tables = sensitivity.sweep_around(weightings, REALISTIC, counting, known)
    scored = [key for batch in calls for key in batch]
    assert len(scored) == len(set(scored)) and sensitivity.design_key(LIMITED) not in scored
    grid, *rounds = calls
    assert rounds and all(len(batch) <= 2 for batch in rounds)   # the two limits' middles, shared by the weightings
    again = sensitivity.sweep_around(weightings, REALISTIC, scorer, known)
    for weights in weightings:
        first = sensitivity.write_table(tmp_path / "first.csv", tables[weights]).read_bytes()
        assert sensitivity.write_table(tmp_path / "again.csv", again[weights]).read_bytes() == first


def test_a_table_written_before_the_window_ends_had_kinds_is_still_drawn(tmp_path):
    tables = sensitivity.sweep_around({(1.0, 0.0): LIMITED}, REALISTIC, limited_scorer(REALISTIC, softer_is_better))
    path = sensitivity.write_table(tmp_path / "sensitivity_w1-0.csv", tables[(1.0, 0.0)])
    older = pd.read_csv(path).drop(columns=list(sensitivity.ADDED_COLUMNS))
    older.loc[older["parameter"] == "k2", ["window_low_open", "window_high_open"]] = True   # a bound was open then
    older.to_csv(path, index=False)
    notes = []
    [(_, table, _)] = sensitivity_report.tables_in([path], notes)
    assert not notes and not table["bisection"].any()
    ends = table.drop_duplicates("parameter").set_index("parameter")
    assert (ends["window_low_end"] == np.where(ends["window_low_open"], "open", "")).all()
    assert sensitivity_report.window_text(ends.loc["b_RH"]) == "…0.365 to 1.095…"     # as it read then
    assert sensitivity_report.window_text(ends.loc["k2"]) == "…46 to 131…"


def test_the_figure_marks_the_bisection_points_and_names_each_end(tmp_path, monkeypatch):
    tables = sensitivity.sweep_around({(1.0, 0.0): LIMITED}, REALISTIC, limited_scorer(REALISTIC, softer_is_better))
    drawn = []
    monkeypatch.setattr(sensitivity_report.style, "save", lambda fig, path: drawn.append(fig) or Path(path))
    [(_, table, _)] = sensitivity_report.write_sweeps(tables, tmp_path)
    panels = {ax.get_xlabel().split(" [")[0]: ax for ax in drawn[0].axes if ax.get_xlabel()}
    k1 = table[(table["parameter"] == "k1") & table["bisection"] & (table["broken_limits"] == "")]
    marked = [line for line in panels["k1"].get_lines() if line.get_marker() == "d"]
    assert len(marked) == 1 and sorted(marked[0].get_xdata()) == sorted(k1["value"])
    assert "(limit) to" in panels["k1"].get_title() and "46 (bound) to 131 (bound)" in panels["k2"].get_title()
    assert not [line for line in panels["b_RH"].get_lines() if line.get_marker() == "d"]


def test_a_real_sweep_ends_k1s_window_at_the_k1_of_35_percent_sag(fmu_path, tmp_path):
    """The FMU's own static sag, solved for 35 % with brentq, against the bisection's edge."""
    from scipy.optimize import brentq
    from orchestrator.analysis import sensitivity as simulate_sweeps
    from orchestrator.sim.evaluator import Evaluator
    settings = dataclasses.replace(REALISTIC.settings.with_duration(1.0), seeds=(1,))
    problem = dataclasses.replace(REALISTIC, settings=settings)
    rows = pd.DataFrame(simulate_sweeps.sweep_design(TUNED, problem, [(0.5, 0.5)], tmp_path / "terrain",
                                                     fmu_path, workers=2)[(0.5, 0.5)])
    evaluator = Evaluator(settings, tmp_path / "terrain")
    try:
        def sag_above_35(k1):
            return limits.sag_percent(evaluator.static_outputs(np.array([k1, *TUNED[1:]]))) - 35.0
        at_limit = brentq(sag_above_35, 6.0, 7.5, xtol=1e-9)
    finally:
        evaluator.close()
    k1 = parameter_rows(rows, "k1").iloc[0]
    assert k1["window_low_end"] == "limit"
    assert k1["window_low"] == pytest.approx(at_limit, rel=1e-3)
    assert abs(k1["window_low"] / at_limit - 1) <= 2 * sensitivity.RESOLUTION
    assert k1["lowest_value"] == k1["window_low"] and k1["lowest_score"] < k1["design_score"]
    k2 = parameter_rows(rows, "k2").iloc[0]
    assert (k2["window_low_end"], k2["window_high_end"]) == ("bound", "bound")


# ---- Slow: a study's sweeps, their resume, simulate --sensitivity -----------------------------

QUICK_STUDY = """
[study]
name = "{name}"
output_dir = "{out}"
budget = 24
optimizers = ["gps", "nms"]
weightings = [[1.0, 0.0], [0.5, 0.5]]
start = [8.0, 60.0, 1.0, 1.0, 1.0, 1.0, 2.0, -2.0]
fmu = "{fmu}"
sensitivity = {sensitivity}

[evaluation]
seeds = [1, 2]
duration = 4.0

[constraints]
bounds.k2 = [46.0, 131.0]
sag_percent = [25.0, 35.0]
"""


def without_wall_time(path):
    return pd.read_csv(path).drop(columns=["wall_time"])


def run_quick_study(tmp_path, fmu_path, name, swept: bool):
    path = tmp_path / f"{name}.toml"
    path.write_text(QUICK_STUDY.format(name=name, out=tmp_path / "results", fmu=fmu_path,
                                       sensitivity="true" if swept else "false"))
    reports = [] if swept else ["--no-report"]       # the study without sweeps is compared by its CSVs
    result = cli("run", "--config", path, "--workers", "2", "--no-progress", *reports)
    assert result.returncode == 0, result.stderr
    return tmp_path / "results" / name


@pytest.fixture(scope="module")
def studies(fmu_path, tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("sweeps")
    return run_quick_study(tmp_path, fmu_path, "swept", True), run_quick_study(tmp_path, fmu_path, "plain", False)


@pytest.mark.slow
def test_a_study_writes_its_sweeps_and_their_figures(studies):
    swept, plain = studies
    for label in ("w1-0", "w0.5-0.5"):
        table = pd.read_csv(swept / "reports" / f"sensitivity_{label}.csv")
        assert list(table.columns) == list(sensitivity.COLUMNS)
        assert (table.groupby("parameter").size().reindex(list(design.NAMES)) >= 9).all()
        assert table[list(sensitivity.SUMMARY_COLUMNS)].notna().all().all()
        assert (swept / "reports" / f"sensitivity_{label}.png").is_file()
        best = pd.read_csv(swept / "runs.csv").query(f"w_gf == {table['w_gf'][0]}")["best_score"].min()
        assert (table["design_score"] == best).all()
    assert "## Sensitivity around each weighting's best" in (swept / "reports" / "summary.md").read_text()
    assert not list((plain / "reports").glob("sensitivity_*"))


@pytest.mark.slow
def test_the_sweeps_change_no_row_of_the_study(studies):
    swept, plain = studies
    for name in ("evaluations.csv", "runs.csv"):
        assert without_wall_time(swept / name).equals(without_wall_time(plain / name)), name


@pytest.mark.slow
def test_a_finished_study_resumed_sweeps_what_it_lacks_and_scores_no_study_point_again(studies, fmu_path):
    from orchestrator.sim import tasks
    from orchestrator.study.runner import Study
    swept, _ = studies
    before = {p.name: p.read_bytes() for p in (swept / "reports").glob("sensitivity_*.csv")}
    assert pd.read_csv(swept / "reports" / "sensitivity_w1-0.csv")["bisection"].any()   # resumed too
    (swept / "reports" / "sensitivity_w1-0.csv").unlink()
    study_points = set(map(tuple, pd.read_csv(swept / "evaluations.csv")[list(design.NAMES)].to_numpy()))
    for expect_sweeps in (True, False):
        with Study.open(swept) as study, tasks.make_pool(study.settings, study.terrain_dir, fmu_path, 2) as pool:
            counting = CountingExecutor(pool)
            study.execute(counting, progress=False)
        assert bool(counting.evaluated) == expect_sweeps         # the second resume sweeps nothing
        assert not study_points & {sensitivity.design_key(x) for x in counting.evaluated}
    after = {p.name: p.read_bytes() for p in (swept / "reports").glob("sensitivity_*.csv")}
    assert after == before


class CountingExecutor:
    """The pool, recording every point sent to be scored."""

    def __init__(self, pool):
        self.pool, self.evaluated = pool, []

    def submit(self, fn, *args):
        from orchestrator.sim import tasks
        if fn is tasks.evaluate_in_worker:
            self.evaluated.append(args[0])
        return self.pool.submit(fn, *args)


@pytest.mark.slow
def test_report_draws_the_sweeps_without_fmpy(studies):
    swept, _ = studies
    png = swept / "reports" / "sensitivity_w0.5-0.5.png"
    png.unlink()
    code = ("import sys; sys.modules['fmpy'] = None\n"
            "from orchestrator.cli import main\n"
            f"sys.exit(main(['report', {str(swept)!r}]))\n")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.slow
def test_simulate_sensitivity_sweeps_every_weighting_on_shared_points(fmu_path, tmp_path):
    out = tmp_path / "sim"
    result = cli("simulate", "--config", "configs/realistic.toml", "--design", "8,60,1,1,1,1,2,-2",
                 "--seeds", "1", "--duration", "3", "--sensitivity", "--out", out, "--fmu", fmu_path)
    assert result.returncode == 0, result.stderr
    tables = {label: pd.read_csv(out / f"sensitivity_{label}.csv") for label in ("w1-0", "w0.5-0.5", "w0-1")}
    for label, table in tables.items():
        assert (table.groupby("parameter").size() >= 9).all() and len(set(table["parameter"])) == 8
        assert (out / f"sensitivity_{label}.png").is_file()
    gf = [t["ground_following"].to_numpy() for t in tables.values()]
    assert all(np.array_equal(gf[0], other) for other in gf[1:])       # the same points, scored once
    summary = dict(pd.read_csv(out / "summary.csv").values)
    assert float(tables["w0.5-0.5"]["design_score"][0]) == pytest.approx(float(summary["score_0.5_0.5"]), rel=1e-15)
    assert "sensitivity, each parameter swept alone" in result.stdout


@pytest.mark.slow
def test_simulate_sensitivity_on_a_studys_best_reproduces_the_studys_sweeps(studies, tmp_path):
    swept, _ = studies
    out = tmp_path / "sim"
    result = cli("simulate", "--study", swept, "--weighting", "0.5,0.5", "--sensitivity", "--out", out)
    assert result.returncode == 0, result.stderr
    assert [p.name for p in out.glob("sensitivity_*.csv")] == ["sensitivity_w0.5-0.5.csv"]
    assert (out / "sensitivity_w0.5-0.5.csv").read_bytes() == (swept / "reports" / "sensitivity_w0.5-0.5.csv").read_bytes()


@pytest.mark.slow
def test_the_realistic_quick_study_ends_k1s_window_at_35_percent_sag_and_k2s_at_its_bounds(fmu_path, tmp_path):
    from scipy.optimize import brentq
    from orchestrator.sim.evaluator import Evaluator
    result = cli("run", "--config", "configs/realistic.toml", "--quick", "--out", tmp_path, "--workers", "2",
                 "--no-progress")
    assert result.returncode == 0, result.stderr
    reports = tmp_path / "realistic-quick" / "reports"
    rows = pd.read_csv(reports / "sensitivity_w0.5-0.5.csv")
    k1 = parameter_rows(rows, "k1").iloc[0]
    x = k1[list(design.NAMES)].to_numpy(float)
    evaluator = Evaluator(REALISTIC.settings, tmp_path / "terrain")
    try:
        def sag_above_35(value):
            return limits.sag_percent(evaluator.static_outputs(np.array([value, *x[1:]]))) - 35.0
        at_limit = brentq(sag_above_35, 6.0, 7.5, xtol=1e-9)
    finally:
        evaluator.close()
    assert k1["window_low_end"] == "limit"
    assert k1["window_low"] == pytest.approx(at_limit, rel=1e-3)
    summary = (reports / "summary.md").read_text()
    weighting = summary[summary.index("- [0.5, 0.5]"):]
    k2_line = next(line for line in weighting.splitlines() if line.startswith("| k2 |"))
    assert "46 (bound) to 131 (bound)" in k2_line
    k1_line = next(line for line in weighting.splitlines() if line.startswith("| k1 |"))
    assert f"{k1['window_low']:.4g} (limit) to" in k1_line
