"""Data profiles (Moré & Wild 2009) of best-so-far against calls: t_ps and fractions by hand,
f0 and f_L, the files a study's reports and a comparison write, and the labels of the
optimizers of several studies by their hyper-parameter preset."""
from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from compare_helpers import run_compare
from orchestrator.analysis import compare
from orchestrator.reports import comparison
from orchestrator import design, reports
from orchestrator.problem import EvaluationSettings
from orchestrator.reports import profiles
from orchestrator.reports.figures import profile_styles

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
INF = math.inf
W10, W55, W01 = (1.0, 0.0), (0.5, 0.5), (0.0, 1.0)


def write_study(directory, scores, name, preset=None):
    """A study directory with evaluations.csv and config.toml (no runs.csv: a study whose
    runs count as in progress, as far as they got). ``scores`` maps (optimizer, weighting,
    trial) to the score of each call; ``preset`` is written as [optimizers] hyperparameters."""
    directory.mkdir(parents=True)
    rows = []
    for (optimizer, (w_gf, w_rc), trial), values in scores.items():
        for call, score in enumerate(values, start=1):
            x = design.DEFAULT.copy()
            x[0] = 6.0 + 0.001 * call                  # every call a different, physical design
            x[1] = 20.0 + trial
            rows.append({"run_id": f"{optimizer}_w{w_gf:g}-{w_rc:g}_t{trial}", "optimizer": optimizer,
                         "w_gf": w_gf, "w_rc": w_rc, "trial": trial, "seed": trial, "call": call,
                         "batch": call - 1, **dict(zip(design.NAMES, x)), "ground_following": score,
                         "ride_comfort": score, "penalty": 0.0, "score": score,
                         "failed": math.isinf(score), "cached": False, "wall_time": 0.01})
    pd.DataFrame(rows).to_csv(directory / "evaluations.csv", index=False)
    config = f'[study]\nname = "{name}"\nbudget = {max(len(v) for v in scores.values())}\n'
    if preset is not None:
        config += f'\n[optimizers]\nhyperparameters = "{preset}"\n'
    (directory / "config.toml").write_text(config)
    return directory


# --------------------------------------------------------------------------- by hand

# f0 = 10 (call 1 of every run), f_L = 0 (cma trial 0, call 2).
# tau = 0.1 is passed when best <= 1, tau = 0.001 when best <= 0.01.
HAND = {
    ("gps", W55, 0): [10.0, 8.0, 5.0, 2.0, 1.0],      # tau 0.1 at call 5; 0.001 never
    ("gps", W55, 1): [10.0, 9.0, 9.5, 0.5, 3.0],      # 0.1 at 4; never
    ("gps", W55, 2): [10.0, 10.0, INF, 10.0, 10.0],   # never; never
    ("cma", W55, 0): [10.0, 0.0, 4.0],                # 0.1 at 2; 0.001 at 2 (a run of 3 calls)
    ("cma", W55, 1): [10.0, 7.0, 6.0, 0.9, 0.9],      # 0.1 at 4; never
    ("cma", W55, 2): [10.0, 1.5, 0.005, 0.005, 0.005],  # 0.1 at 3; 0.001 at 3
}
HAND_T = {("GPS", 0.1): [5, 4, INF], ("GPS", 0.001): [INF, INF, INF],
          ("CMA", 0.1): [2, 4, 3], ("CMA", 0.001): [2, INF, 3]}
HAND_FRACTIONS = {   # at calls 1..5
    ("GPS", 0.1): [0, 0, 0, 1 / 3, 2 / 3], ("GPS", 0.001): [0, 0, 0, 0, 0],
    ("CMA", 0.1): [0, 1 / 3, 2 / 3, 1, 1], ("CMA", 0.001): [0, 1 / 3, 2 / 3, 2 / 3, 2 / 3],
}


@pytest.fixture
def hand_study(tmp_path):
    return reports.load_study(write_study(tmp_path / "hand", HAND, "hand"))


def test_t_ps_and_fractions_by_hand(hand_study):
    assert profiles.TAUS == (1e-1, 1e-3)
    notes = []
    table, solves = profiles.study_profiles(hand_study, notes=notes)
    assert notes == []
    assert set(solves["f0"]) == {10.0} and set(solves["f_L"]) == {0.0}
    for (label, tau), expected in HAND_T.items():
        rows = solves[(solves["label"] == label) & (solves["tau"] == tau)].sort_values("trial")
        assert list(rows["trial"]) == [0, 1, 2]
        assert list(rows["t_ps"]) == expected
        assert list(rows["t_ps_simplex_gradients"]) == [t / 9 for t in expected]
    assert list(solves.loc[solves["label"] == "CMA", "last_call"].unique()) == [3, 5]
    assert set(table["weighting"]) == {"[0.5, 0.5]"}
    for (label, tau), expected in HAND_FRACTIONS.items():
        curve = table[(table["label"] == label) & (table["tau"] == tau)]
        assert list(curve["calls"]) == [1, 2, 3, 4, 5]
        assert list(curve["simplex_gradients"]) == pytest.approx([c / 9 for c in range(1, 6)])
        assert list(curve["fraction"]) == pytest.approx(expected)
        assert set(curve["runs"]) == {3}
        assert list(curve["solved"]) == [round(3 * f) for f in expected]
    # The paper's order of the optimizers, loosest tau first.
    assert list(dict.fromkeys(table["label"])) == ["GPS", "CMA"]
    assert list(dict.fromkeys(table["tau"])) == [0.1, 0.001]


def test_f_L_is_the_best_of_every_solver(hand_study):
    alone = profiles.labelled(hand_study.evaluations[hand_study.evaluations["optimizer"] == "gps"])
    solves = profiles.solve_calls(alone)
    assert set(solves["f_L"]) == {0.5}     # GPS's own best
    # Against its own best GPS trial 1 is within 0.001 at call 4, trial 0 within 0.1 at call 5
    # (best 1 <= 10 - 0.9 x 9.5 = 1.45).
    strict = solves[solves["tau"] == 0.001].sort_values("trial")
    assert list(strict["t_ps"]) == [INF, 4, INF]
    # Against CMA's best, 0, it never is.
    together = profiles.solve_calls(profiles.labelled(hand_study.evaluations))
    assert set(together["f_L"]) == {0.0}
    assert list(together[(together["label"] == "GPS") & (together["tau"] == 0.001)]["t_ps"]) == [INF] * 3


def test_the_convergence_test_is_inclusive():
    # f0 = 16, f_L = 0, tau = 0.5: solved once f0 - best >= 8, i.e. best <= 8 (exact in binary).
    assert profiles.first_solved_call([1, 2, 3, 4], [16.0, 8.5, 8.0, 0.0], 16.0, 0.0, 0.5) == 3
    assert profiles.first_solved_call([1, 2, 3], [16.0, 8.5, 8.25], 16.0, 0.0, 0.5) == INF
    # The best so far, not the call's own score; unordered calls and NaN (a failure) are handled.
    assert profiles.first_solved_call([3, 1, 2, 4], [9.0, 16.0, 7.0, math.nan], 16.0, 0.0, 0.5) == 2


def test_f0_is_call_1s_score_and_the_smallest_finite_one_when_runs_disagree(tmp_path):
    scores = {
        ("gps", W10, 0): [4.0, 1.0], ("cma", W10, 0): [3.0, 2.5], ("pso", W10, 0): [INF, 0.5],
        ("gps", W01, 0): [INF, 1.0], ("cma", W01, 0): [INF, INF],      # no finite start: skipped
        ("gps", W55, 0): [5.0, 5.0], ("cma", W55, 0): [5.0, 6.0],      # nobody improved
    }
    study = reports.load_study(write_study(tmp_path / "odd", scores, "odd"))
    notes = []
    references = profiles.reference_values(profiles.labelled(study.evaluations), notes)
    assert list(references["weighting"]) == ["[1.0, 0.0]", "[0.5, 0.5]"]
    by = references.set_index("weighting")
    assert (by.loc["[1.0, 0.0]", "f0"], by.loc["[1.0, 0.0]", "f_L"]) == (3.0, 0.5)
    assert (by.loc["[0.5, 0.5]", "f0"], by.loc["[0.5, 0.5]", "f_L"]) == (5.0, 5.0)
    assert any("[1.0, 0.0]" in n and "do not agree on the start point" in n and "3" in n for n in notes)
    assert any("[0.0, 1.0]" in n and "left out" in n for n in notes)
    assert any("[0.5, 0.5]" in n and "no run improved" in n for n in notes)
    table, solves = profiles.study_profiles(study)
    assert "[0.0, 1.0]" not in set(table["weighting"])
    # [1, 0], f0 = 3, f_L = 0.5: within 0.1 once 3 - best >= 0.9 x 2.5 = 2.25, i.e. best <= 0.75:
    # GPS's 1 is not (it would be against its own start, 4), PSO's 0.5 is.
    w10 = solves[(solves["weighting"] == "[1.0, 0.0]") & (solves["tau"] == 0.1)].set_index("label")
    assert w10["t_ps"].to_dict() == {"GPS": INF, "CMA": INF, "PSO": 2}
    # Nobody improved: a start at f0 is solved at call 1.
    w55 = solves[solves["weighting"] == "[0.5, 0.5]"]
    assert set(w55["t_ps"]) == {1}


def random_scores(rng, trials=4, calls=60, optimizers=("ccd", "gps", "cma", "pso")):
    scores = {}
    for optimizer in optimizers:
        for weighting in (W10, W01):
            for trial in range(trials):
                steps = rng.uniform(0.8, 1.05, calls - 1)
                values = list(np.concatenate([[10.0], 10.0 * np.cumprod(steps)]))
                values[int(rng.integers(1, calls))] = INF                  # a failed call
                scores[(optimizer, weighting, trial)] = values[: int(rng.integers(calls // 2, calls + 1))]
    return scores


def test_profiles_are_monotone_fractions(tmp_path):
    study = reports.load_study(write_study(tmp_path / "random", random_scores(np.random.default_rng(7)),
                                           "random"))
    table, solves = profiles.study_profiles(study)
    last = int(study.evaluations["call"].max())     # the longest run
    assert len(table) == 2 * 4 * 2 * last        # weightings x optimizers x taus x calls
    assert table["fraction"].between(0, 1).all()
    for _, curve in table.groupby(["weighting", "label", "tau"]):
        assert (np.diff(curve["fraction"].to_numpy()) >= 0).all()
        assert list(curve["calls"]) == list(range(1, last + 1))
    # Some curves do climb, and a tight tau never beats a loose one.
    assert table["fraction"].max() > 0
    loose = table[table["tau"] == 0.1]["fraction"].to_numpy()
    tight = table[table["tau"] == 0.001]["fraction"].to_numpy()
    assert (tight <= loose).all()
    # The last value is the share of runs whose best is within tau of the weighting's best.
    for (weighting, label, tau), curve in table.groupby(["weighting", "label", "tau"]):
        runs = solves[(solves["weighting"] == weighting) & (solves["label"] == label) & (solves["tau"] == tau)]
        f0, f_l = runs["f0"].iloc[0], runs["f_L"].iloc[0]
        within = (f0 - runs["best_score"] >= (1 - tau) * (f0 - f_l)).mean()
        assert curve["fraction"].iloc[-1] == pytest.approx(within)


# --------------------------------------------------------------------------- a study's reports

@pytest.mark.slow
def test_a_study_with_trials_writes_its_profiles(tmp_path):
    directory = write_study(tmp_path / "trials", random_scores(np.random.default_rng(3)), "trials")
    paths = reports.write_reports(directory)
    out = directory / "reports"
    assert {out / "data_profiles.csv", out / "data_profiles.png"} <= set(paths)
    assert (out / "data_profiles.png").read_bytes()[:8] == PNG_SIGNATURE
    saved = pd.read_csv(out / "data_profiles.csv")
    expected, _ = profiles.study_profiles(reports.load_study(directory))
    assert list(saved.columns) == profiles.PROFILE_COLUMNS
    assert list(saved["fraction"]) == pytest.approx(list(expected["fraction"]))
    assert list(dict.fromkeys(saved["label"])) == ["CCD", "GPS", "CMA", "PSO"]
    summary = (out / "summary.md").read_text()
    assert "## Data profiles" in summary
    assert "[data_profiles.png](data_profiles.png)" in summary
    assert "[data_profiles.csv](data_profiles.csv)" in summary
    assert "higher earlier is better" in summary


def test_one_trial_per_cell_writes_no_profiles(tmp_path):
    scores = {key: value for key, value in random_scores(np.random.default_rng(3)).items() if key[2] == 0}
    directory = write_study(tmp_path / "single", scores, "single")
    paths = reports.write_reports(directory)
    out = directory / "reports"
    assert (out / "summary.md").is_file() and (out / "table1.csv").is_file()
    assert not (out / "data_profiles.csv").exists() and not (out / "data_profiles.png").exists()
    assert not any("profile" in p.name for p in paths)
    assert "Data profiles" not in (out / "summary.md").read_text()
    assert not reports.table1(reports.load_study(directory)).trials


def test_the_figures_colours_are_the_other_figures(hand_study):
    from orchestrator.reports.style import optimizer_colours
    table, _ = profiles.study_profiles(hand_study)
    styles = profile_styles(table)
    colours = optimizer_colours(["GPS", "CMA"])       # as the convergence figure, in the paper's order
    assert {label: s["color"] for label, s in styles.items()} == colours
    assert {s["ls"] for s in styles.values()} == {"-"}


# --------------------------------------------------------------------------- several studies

SMALL = {("cma", W55, 0): [10.0, 6.0, 4.0], ("cma", W55, 1): [10.0, 9.0, 8.0],
         ("gps", W55, 0): [10.0, 5.0, 5.0], ("gps", W01, 0): [8.0, 7.0, 6.0]}
BETTER = {("cma", W55, 0): [10.0, 2.0, 1.0], ("cma", W10, 0): [1.0, 0.5, 0.4],
          ("gps", W55, 0): [10.0, 9.0, 3.0]}


def test_the_hyperparameter_preset_of_a_study():
    assert reports.hyperparameter_preset({}) == "paper"
    assert reports.hyperparameter_preset({"optimizers": {"cma": {"sigma0": 0.3}}}) == "paper"
    assert reports.hyperparameter_preset({"optimizers": {"hyperparameters": "tuned"}}) == "tuned"
    assert profiles.study_labels(["paper", "tuned"], ["a", "b"]) == ["paper", "tuned"]
    assert profiles.study_labels(["paper", "paper", "tuned"], ["a", "b", "c"]) == ["a", "b", "tuned"]
    assert profiles.study_labels(["paper", "paper"], ["a", "a"]) == ["a", "a #2"]


def test_pooled_profiles_of_two_studies(tmp_path):
    old = write_study(tmp_path / "old", SMALL, "old")                       # no preset key: paper
    new = write_study(tmp_path / "new", BETTER, "new", preset="tuned")
    notes = []
    table = comparison.comparison_profiles([old, tmp_path / "not_an_input.csv", new], notes)
    assert list(dict.fromkeys(table["label"])) == ["GPS (paper)", "GPS (tuned)", "CMA (paper)", "CMA (tuned)"]
    assert dict(zip(table["label"], table["source"])) == {"GPS (paper)": "old", "GPS (tuned)": "new",
                                                          "CMA (paper)": "old", "CMA (tuned)": "new"}
    # Only [0.5, 0.5] is in both; its f_L is the tuned CMA's 1.0, over both studies.
    assert set(table["weighting"]) == {"[0.5, 0.5]"}
    assert set(table["f0"]) == {10.0} and set(table["f_L"]) == {1.0}
    assert any("only the weightings every study has" in n and "[0.0, 1.0]" in n and "[1.0, 0.0]" in n
               for n in notes)
    final = table[table["calls"] == 3].set_index(["label", "tau"])["fraction"]
    # tau 0.1: within 0.1 once best <= 10 - 0.9 x 9 = 1.9: only the tuned CMA; the paper CMA's
    # 4 and 8 are not, though its own best would have been 4.
    assert final[("CMA (tuned)", 0.1)] == 1.0 and final[("CMA (paper)", 0.1)] == 0.0
    assert final[("GPS (paper)", 0.1)] == 0.0 and final[("GPS (tuned)", 0.1)] == 0.0
    assert table[table["label"] == "CMA (paper)"]["runs"].iloc[0] == 2
    styles = profile_styles(table)
    assert styles["CMA (paper)"]["color"] == styles["CMA (tuned)"]["color"] != styles["GPS (paper)"]["color"]
    assert styles["CMA (paper)"]["ls"] != styles["CMA (tuned)"]["ls"]

    # Two studies with the same preset are told apart by their names.
    same = write_study(tmp_path / "same", BETTER, "same")
    table = comparison.comparison_profiles([old, same])
    assert set(table["label"]) == {"GPS (old)", "CMA (old)", "GPS (same)", "CMA (same)"}
    # One study (or the same one twice) gives none.
    notes = []
    assert comparison.comparison_profiles([old, old], notes) is None
    assert any("given more than once" in n for n in notes)
    assert comparison.comparison_profiles([old]) is None


@pytest.mark.slow
def test_compare_of_a_paper_and_a_tuned_study_writes_comparison_profiles(tmp_path, fmu_path):
    paper = write_study(tmp_path / "paper_study", SMALL, "p", preset="paper")
    tuned = write_study(tmp_path / "tuned_study", BETTER, "t", preset="tuned")
    out = tmp_path / "out"
    result = run_compare([paper, tuned], out, fmu_path=fmu_path, workers=2,
                                 settings=EvaluationSettings(seeds=(1,)))
    names = {p.name for p in result.paths}
    assert {"comparison.csv", "comparison_profiles.csv", "comparison_profiles.png"} <= names
    assert (out / "comparison_profiles.png").read_bytes()[:8] == PNG_SIGNATURE
    saved = pd.read_csv(out / "comparison_profiles.csv")
    assert set(saved["label"]) == {"GPS (paper)", "CMA (paper)", "GPS (tuned)", "CMA (tuned)"}
    assert set(saved["tau"]) == {0.1, 0.001}
    assert list(saved["fraction"]) == pytest.approx(list(result.profiles["fraction"]))
    assert "[comparison_profiles.png](comparison_profiles.png)" in (out / "comparison.md").read_text()
    assert "comparison_profiles.csv" in comparison.format_comparison(result)

    alone = run_compare([paper], tmp_path / "alone", fmu_path=fmu_path, workers=1,
                                settings=EvaluationSettings(seeds=(1,)))
    assert result.profiles is not None and alone.profiles is None
    assert not (tmp_path / "alone" / "comparison_profiles.csv").exists()
    assert not any("profiles" in p.name for p in alone.paths)


def test_f0_is_the_start_points_score_when_a_run_begins_elsewhere():
    """Tuned CMA-ES does not evaluate its mean, so its call 1 is a sample (here better than the
    start): f0 stays the score of the design the other runs begin with."""
    rows = []
    for run, (start_k1, scores) in {"gps_w0.5-0.5_t0": (6.0, [10.0, 8.0]),
                                    "pso_w0.5-0.5_t0": (6.0, [10.0, 9.0]),
                                    "cma_w0.5-0.5_t0": (6.7, [4.0, 3.0])}.items():
        for call, score in enumerate(scores, start=1):
            x = design.DEFAULT.copy()
            x[0] = start_k1 if call == 1 else start_k1 + 0.1 * call
            rows.append({"run_id": run, "optimizer": run.split("_")[0], "w_gf": 0.5, "w_rc": 0.5,
                         "trial": 0, "call": call, "score": score, **dict(zip(design.NAMES, x))})
    notes = []
    reference = profiles.reference_values(pd.DataFrame(rows), notes)
    assert reference["f0"].tolist() == [10.0] and reference["f_L"].tolist() == [3.0] and notes == []
