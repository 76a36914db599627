"""Study reports from synthetic study directories: Tables 1 and 2, ranks, trial statistics,
figures, studies in progress, and the error for a directory that is not a study."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from orchestrator import design, reports

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
INF = math.inf
W10, W55, W01 = (1.0, 0.0), (0.5, 0.5), (0.0, 1.0)
OPTIMIZERS = reports.OPTIMIZER_ORDER


# --------------------------------------------------------------------------- a synthetic study

def run_id(optimizer, weighting, trial):
    return f"{optimizer}_w{weighting[0]:g}-{weighting[1]:g}_t{trial}"


def design_of(optimizer, weighting, trial, call):
    """Every call's design is different and identifies its run and call."""
    x = design.DEFAULT.copy()
    x[0] = 6.0 + 0.01 * call
    x[1] = 20.0 + trial
    x[2] = 1.0 + 0.1 * OPTIMIZERS.index(optimizer)
    x[3] = 1.0 + 0.1 * (weighting[0] * 10)
    return x


def write_study(directory, scores, finished=None, name="synthetic", budget=None, config=True):
    """A study directory in the results contract. ``scores`` maps (optimizer, weighting,
    trial) to the score of each call; ``finished`` lists the run ids in runs.csv (all by
    default)."""
    directory.mkdir(parents=True, exist_ok=True)
    evaluations, runs = [], []
    for (optimizer, weighting, trial), values in scores.items():
        rid = run_id(optimizer, weighting, trial)
        rows = []
        for call, score in enumerate(values, start=1):
            x = design_of(optimizer, weighting, trial, call)
            failed = math.isinf(score)
            rows.append({
                "run_id": rid, "optimizer": optimizer, "w_gf": weighting[0], "w_rc": weighting[1],
                "trial": trial, "seed": 10 + trial, "call": call, "batch": call - 1,
                **dict(zip(design.NAMES, x)),
                "ground_following": INF if failed else score, "ride_comfort": INF if failed else score,
                "penalty": INF if failed else 0.0, "score": score, "failed": failed,
                "failed_seeds": "3" if failed else "", "reason": "seed 3: solver gave up" if failed else "",
                "cached": call % 4 == 0, "wall_time": 0.02,
            })
        evaluations += rows
        best = min(range(len(values)), key=lambda i: (values[i], i))
        runs.append({
            "run_id": rid, "optimizer": optimizer, "w_gf": weighting[0], "w_rc": weighting[1],
            "trial": trial, "seed": 10 + trial, "best_score": values[best], "best_call": best + 1,
            **{n: rows[best][n] for n in design.NAMES},
            "best_ground_following": rows[best]["ground_following"],
            "best_ride_comfort": rows[best]["ride_comfort"], "calls": len(values),
            "distinct_points": len(values), "simulated_points": len(values) - len(values) // 4,
            "failed_calls": sum(math.isinf(v) for v in values), "wall_time": 0.02 * len(values),
        })
    pd.DataFrame(evaluations, columns=reports.EVALUATION_COLUMNS).to_csv(directory / "evaluations.csv",
                                                                        index=False)
    runs = [r for r in runs if finished is None or r["run_id"] in finished]
    pd.DataFrame(runs, columns=reports.RUN_COLUMNS).to_csv(directory / "runs.csv", index=False)
    if config:
        budget_line = f"budget = {budget}\n" if budget else ""
        (directory / "config.toml").write_text(
            f'[study]\nname = "{name}"\n{budget_line}\n[model]\nm1 = 50.0\ndamping_steepness = 100.0\n\n'
            "[evaluation]\nseeds = [1, 2, 3, 4, 5]\nduration = 1.0\n")     # the rides of synthetic_trace
    return directory


def synthetic_trace(x, duration=1.0, dt=1e-3):
    """A trace with the FMU's columns whose spring and damper outputs follow design x."""
    from orchestrator import physics
    from orchestrator.reports import figures, run_figures
    params = design.to_fmu_parameters(x)
    t = np.arange(0.0, duration + dt / 2, dt)
    yg = -t + 0.02 * np.sin(2 * np.pi * 1.5 * t)
    x1 = -0.4 + 0.3 * np.sin(2 * np.pi * 2 * t)
    x2 = 0.8 + 0.3 * np.sin(2 * np.pi * 3 * t)
    y2 = yg + 0.0635 * x2
    y1 = y2 + 0.5 + 0.2 * x1
    v1, v2 = np.gradient(y1, t), np.gradient(y2, t)
    v_net = 1.5 * np.sin(2 * np.pi * 2.5 * t)
    a1 = np.gradient(v1, t)
    gap = np.maximum(0.0, x2 - 1)
    return pd.DataFrame({
        "time": t, "y1": y1, "v1": v1, "a1": a1, "y2": y2, "v2": v2, "a2": np.gradient(v2, t),
        "yg": yg, "x1": x1, "x2": x2, "v_net": v_net,
        "b1": physics.damping_curve({**params, "damping_steepness": 100.0}, v_net),
        "k1_mod": params["k1"] * (np.exp(-10 * (x1 + 1)) + np.exp(10 * x1) + 1),
        "k2_mod": params["k2"] * (0.5 * (np.tanh(100 * (1 - x2)) + 1) + np.exp(-10 * x2)),
        "gap": gap, "int_gap": np.cumsum(gap) * dt, "int_a1_sq": np.cumsum(a1 ** 2) * dt,
    })


def assert_png(path):
    assert path.is_file(), path
    assert path.stat().st_size > 5000
    assert path.read_bytes()[:8] == PNG_SIGNATURE


# --------------------------------------------------------------------------- one trial

RANDOM_SCORES = {
    ("ccd", W10, 0): [0.9, 0.5, INF, 0.30, 0.31],
    ("gps", W10, 0): [0.9, 0.7, 0.2, 0.25],
    ("cma", W10, 0): [INF, INF, INF],
    ("ccd", W55, 0): [4.0, 3.9, 3.5, INF],
    ("gps", W55, 0): [4.0, 3.3, 3.3, 3.6],
    ("cma", W55, 0): [4.2, INF, 3.0, 3.1, 2.9],
    ("ccd", W01, 0): [7.0, 6.2],
    ("gps", W01, 0): [7.0, 5.8, 5.9],
    ("cma", W01, 0): [6.9, 6.5, INF, 6.0],
}


@pytest.fixture(scope="module")
def one_trial_study(tmp_path_factory):
    directory = write_study(tmp_path_factory.mktemp("study") / "one", RANDOM_SCORES, budget=5)
    best = reports.load_study(directory).bests
    for weighting in (W10, W55):    # a trace for two weightings, none for [0, 1]
        row = reports.table2(best).set_index("weighting").loc[reports.weighting_text(*weighting)]
        x = [row[c] for c in reports.TABLE2_PARAMETER_COLUMNS]
        (directory / "traces").mkdir(exist_ok=True)
        synthetic_trace(x).to_csv(directory / "traces" /
                                  f"best_w{weighting[0]:g}-{weighting[1]:g}_seed1.csv", index=False)
    paths = reports.write_reports(directory)
    return directory, paths


@pytest.mark.slow
def test_table1_best_is_the_minimum_score_of_each_run(one_trial_study):
    directory, _ = one_trial_study
    evaluations = pd.read_csv(directory / "evaluations.csv")
    table = pd.read_csv(directory / "reports" / "table1.csv").set_index("optimizer")
    assert list(table.index) == ["ccd", "gps", "cma"]            # the paper's order
    for (optimizer, weighting, trial), scores in RANDOM_SCORES.items():
        run = evaluations[evaluations["run_id"] == run_id(optimizer, weighting, trial)]
        expected = run["score"].astype(float).min()
        assert table.loc[optimizer, f"w{weighting[0]:g}-{weighting[1]:g}_score"] == expected
        assert expected == min(scores)


def test_table1_markdown_reads_like_the_paper(one_trial_study):
    directory, _ = one_trial_study
    text = (directory / "reports" / "table1.md").read_text()
    # [1, 0]: gps 0.2 [1], ccd 0.3 [2], cma unstable [3]; [0.5, 0.5]: cma 2.9 [1], gps 3.3 [2],
    # ccd 3.5 [3]; [0, 1]: gps 5.8 [1], cma 6 [2], ccd 6.2 [3].
    assert "| Algorithm [mean rank] | [1.0, 0.0] | [0.5, 0.5] | [0.0, 1.0] |" in text
    assert "| CCD [2.67] | 0.3 [2] | 3.5 [3] | 6.2 [3] |" in text
    assert "| GPS [1.33] | **0.2 [1]** | 3.3 [2] | **5.8 [1]** |" in text
    assert "| CMA [2.00] | (unstable) [3] | **2.9 [1]** | 6 [2] |" in text
    assert "no significance test is possible" in text


def test_table2_picks_the_best_run_and_its_design(one_trial_study):
    directory, _ = one_trial_study
    table = pd.read_csv(directory / "reports" / "table2.csv")
    assert list(table["weighting"]) == ["[1.0, 0.0]", "[0.5, 0.5]", "[0.0, 1.0]"]
    assert list(table["optimizer"]) == ["gps", "cma", "gps"]
    assert list(table["run_id"]) == ["gps_w1-0_t0", "cma_w0.5-0.5_t0", "gps_w0-1_t0"]
    assert list(table["score"]) == [0.2, 2.9, 5.8]
    assert list(table["best_call"]) == [3, 5, 2]
    evaluations = pd.read_csv(directory / "evaluations.csv")
    for _, row in table.iterrows():
        source = evaluations[(evaluations["run_id"] == row["run_id"]) & (evaluations["call"] == row["best_call"])]
        for name, column in zip(design.NAMES, reports.TABLE2_PARAMETER_COLUMNS):
            assert row[column] == source[name].iloc[0]
        assert row["ground_following"] == source["ground_following"].iloc[0]
    assert list(table.columns[-12:]) == [*design.NAMES, "complete", "plausible", "implausible_reasons",
                                         "active_limits"]
    text = (directory / "reports" / "table2.md").read_text()
    assert "| Weighting | Algorithm | Run | Score | GF | RC [m/s^2] | k1 [kN/m] |" in text
    assert "| [0.5, 0.5] | CMA | cma_w0.5-0.5_t0 | 2.9 |" in text


def test_figures_are_written(one_trial_study):
    directory, paths = one_trial_study
    folder = directory / "reports"
    names = {p.name for p in paths}
    for name in ("convergence_w1-0.png", "convergence_w0.5-0.5.png", "convergence_w0-1.png",
                 "final_scores.png", "best_w1-0_seed1_positions.png", "best_w1-0_seed1_travel.png",
                 "best_w1-0_seed1_damping.png", "best_w0.5-0.5_seed1_damping.png"):
        assert name in names
        assert_png(folder / name)
    assert not list(folder.glob("best_w0-1_*.png"))
    assert all(p.exists() for p in paths)
    summary = (folder / "summary.md").read_text()
    assert "no trace of the best [0.0, 1.0] design" in summary
    assert "(convergence_w0.5-0.5.png)" in summary and "(best_w1-0_seed1_travel.png)" in summary
    assert "is not the best" not in summary          # the traces are of the best designs


def test_summary_counts_calls_and_failures(one_trial_study):
    directory, _ = one_trial_study
    summary = (directory / "reports" / "summary.md").read_text()
    calls = sum(len(v) for v in RANDOM_SCORES.values())
    failures = sum(math.isinf(s) for v in RANDOM_SCORES.values() for s in v)
    cached = sum(len(v) // 4 for v in RANDOM_SCORES.values())
    assert "# Study `synthetic`" in summary
    assert "- Budget: 5 objective calls per run" in summary
    assert f"- Objective calls: {calls}" in summary
    assert f"- Failed calls (score +inf): {failures}" in summary
    assert f"- Simulated points (calls not answered from the cache): {calls - cached}" in summary
    assert "- Runs: 9 complete, 0 in progress" in summary
    assert f"- {failures} x seed #: solver gave up" in summary
    assert "## Table 1" in summary and "## Table 2" in summary


# --------------------------------------------------------------------------- ranks by hand

TIES = {
    ("ccd", W10, 0): [INF, INF], ("gps", W10, 0): [3.0, 1.0], ("nms", W10, 0): [2.0],
    ("pso", W10, 0): [2.5, 2.0],
    ("ccd", W01, 0): [0.5], ("gps", W01, 0): [0.7], ("nms", W01, 0): [INF], ("pso", W01, 0): [0.6],
}


def test_ranks_and_mean_ranks_by_hand(tmp_path):
    study = reports.load_study(write_study(tmp_path / "ties", TIES))
    # [1, 0]: gps 1 -> 1, nms 2 and pso 2 tie -> 2 and 2, ccd inf -> 4 ('min': 3 is skipped).
    # [0, 1]: ccd 0.5 -> 1, pso 0.6 -> 2, gps 0.7 -> 3, nms inf -> 4.
    table = reports.table1(study, rank_method="min").frame.set_index("optimizer")
    assert table["w1-0_rank"].to_dict() == {"ccd": 4, "gps": 1, "nms": 2, "pso": 2}
    assert table["w0-1_rank"].to_dict() == {"ccd": 1, "gps": 3, "nms": 4, "pso": 2}
    assert table["mean_rank"].to_dict() == {"ccd": 2.5, "gps": 2.0, "nms": 3.0, "pso": 2.0}
    dense = reports.table1(study).frame.set_index("optimizer")           # the default, as the paper
    assert dense["w1-0_rank"].to_dict() == {"ccd": 3, "gps": 1, "nms": 2, "pso": 2}
    assert dense["mean_rank"]["ccd"] == 2.0
    text = reports.table1(study, rank_method="min").markdown
    assert "| CCD [2.50] | (unstable) [4] | **0.5 [1]** |" in text
    assert "| NMS [3.00] | 2 [2] | (unstable) [4] |" in text
    assert "| PSO [2.00] | 2 [2] | 0.6 [2] |" in text


PAPER_TABLE1 = {   # the paper's Table 1 values, optimizer -> ([1,0], [0.5,0.5], [0,1])
    "ccd": (0.0003, 3.773, 6.057), "gps": (0.0378, 3.495, 5.781), "nms": (0.0433, 3.975, INF),
    "asa": (0.4126, 3.675, 6.344), "cma": (0.2389, 3.221, 6.215), "pso": (0.1137, 3.301, 5.896),
    "firefly": (0.1137, 3.277, 5.896),
}


def test_the_papers_table1_ranks_are_dense_ranks(tmp_path):
    scores = {(o, w, 0): [v] for o, values in PAPER_TABLE1.items() for w, v in zip((W10, W55, W01), values)}
    study = reports.load_study(write_study(tmp_path / "paper", scores))
    dense = reports.table1(study, rank_method="dense").frame.set_index("optimizer")
    paper_mean_ranks = {"ccd": 3.33, "gps": 2.33, "nms": 5.33, "asa": 5.33, "cma": 3.33, "pso": 3.00,
                        "firefly": 2.67}   # the paper truncates Firefly's 8/3 to 2.66
    assert dense["mean_rank"].round(2).to_dict() == paper_mean_ranks
    assert dense["w1-0_rank"].to_dict() == {"ccd": 1, "gps": 2, "nms": 3, "asa": 6, "cma": 5, "pso": 4,
                                            "firefly": 4}
    # 'min' ranks skip the rank after a tie: CMA is 6th and ASA 7th for [1, 0].
    ranks = reports.table1(study, rank_method="min").frame.set_index("optimizer")
    assert ranks["w1-0_rank"].to_dict() == {"ccd": 1, "gps": 2, "nms": 3, "asa": 7, "cma": 6, "pso": 4,
                                            "firefly": 4}
    text = reports.table1(study).markdown
    assert "| CCD [3.33] | **0.0003 [1]** | 3.773 [6] | 6.057 [3] |" in text
    assert "| NMS [5.33] | 0.0433 [3] | 3.975 [7] | (unstable) [6] |" in text


# --------------------------------------------------------------------------- several trials

TRIAL_FINALS = {   # (optimizer, weighting) -> final best score of each trial
    ("gps", W55): [1.0, 1.1, 1.2, 1.3, 1.4],
    ("pso", W55): [1.05, 1.15, 1.25, 1.35, 1.45],
    ("ccd", W55): [5.0, 6.0, 7.0, 8.0, INF],
    ("gps", W01): [2.0, 2.4, 2.2],
    ("pso", W01): [2.1, INF, 2.3],
    ("ccd", W01): [1.9, 2.5, 2.35],
}


def trial_scores():
    scores = {}
    for (optimizer, weighting), finals in TRIAL_FINALS.items():
        for trial, final in enumerate(finals):
            scores[(optimizer, weighting, trial)] = [9.0, final] if math.isfinite(final) else [INF, INF]
    return scores


@pytest.fixture(scope="module")
def trials_study(tmp_path_factory):
    directory = write_study(tmp_path_factory.mktemp("study") / "trials", trial_scores(), name="trials")
    return directory, reports.write_reports(directory)


@pytest.mark.slow
def test_trials_show_median_and_interquartile_range(trials_study):
    directory, _ = trials_study
    table = pd.read_csv(directory / "reports" / "table1.csv").set_index("optimizer")
    for (optimizer, weighting), finals in TRIAL_FINALS.items():
        tag = f"w{weighting[0]:g}-{weighting[1]:g}"
        finite = np.isfinite(finals).all()
        if finite:
            q25, median, q75 = np.percentile(finals, [25, 50, 75])
            assert table.loc[optimizer, f"{tag}_score"] == pytest.approx(median)
            assert table.loc[optimizer, f"{tag}_q25"] == pytest.approx(q25)
            assert table.loc[optimizer, f"{tag}_q75"] == pytest.approx(q75)
        assert table.loc[optimizer, f"{tag}_trials"] == len(finals)
    # inf is the largest value: ccd [0.5, 0.5] = [5, 6, 7, 8, inf], pso [0, 1] = [2.1, 2.3, inf].
    assert table.loc["ccd", "w0.5-0.5_score"] == 7.0 and table.loc["ccd", "w0.5-0.5_q75"] == 8.0
    assert table.loc["pso", "w0-1_score"] == 2.3 and math.isinf(table.loc["pso", "w0-1_q75"])
    assert table.loc["pso", "w0-1_q25"] == pytest.approx(2.2)
    # Ranks by median: [0.5, 0.5] gps 1.2, pso 1.25, ccd 7; [0, 1] gps 2.2, pso 2.3, ccd 2.35.
    assert table["w0.5-0.5_rank"].to_dict() == {"ccd": 3, "gps": 1, "pso": 2}
    assert table["w0-1_rank"].to_dict() == {"ccd": 3, "gps": 1, "pso": 2}
    text = (directory / "reports" / "table1.md").read_text()
    assert "**1.2 [1.1-1.3] (rank 1)**" in text
    assert "1.25 [1.15-1.35] (rank 2) †" in text
    assert "7 [6-8] (rank 3), 1/5 unstable |" in text    # significantly worse: no dagger
    assert "2.3 [2.2-inf] (rank 2), 1/3 unstable †" in text


def test_trials_p_values_match_scipy(trials_study):
    directory, _ = trials_study
    tests = pd.read_csv(directory / "reports" / "table1_tests.csv")
    text = (directory / "reports" / "table1.md").read_text()
    big = 1e12   # the tests are rank-based: an unstable trial is simply the worst

    def sample(optimizer, weighting):
        return np.where(np.isinf(TRIAL_FINALS[(optimizer, weighting)]), big,
                        TRIAL_FINALS[(optimizer, weighting)])

    for weighting in (W55, W01):
        groups = [sample(o, weighting) for o in ("ccd", "gps", "pso")]
        expected_kw = stats.kruskal(*groups)
        label = reports.weighting_text(*weighting)
        kw = tests[(tests["weighting"] == label) & (tests["test"] == "kruskal-wallis")].iloc[0]
        assert kw["statistic"] == pytest.approx(expected_kw.statistic)
        assert kw["p_value"] == pytest.approx(expected_kw.pvalue)
        # Against the best (gps); Holm over 2 comparisons: the smaller p times 2, the other times 1,
        # made monotone.
        raw = {o: stats.mannwhitneyu(sample(o, weighting), sample("gps", weighting),
                                     alternative="two-sided").pvalue for o in ("ccd", "pso")}
        low, high = sorted(raw, key=raw.get)
        holm = {low: min(1.0, 2 * raw[low])}
        holm[high] = max(holm[low], min(1.0, raw[high]))
        for o in ("ccd", "pso"):
            row = tests[(tests["weighting"] == label) & (tests["optimizer"] == o)].iloc[0]
            assert row["versus"] == "gps"
            assert row["p_value"] == pytest.approx(raw[o])
            assert row["p_holm"] == pytest.approx(holm[o])
            assert bool(row["same_as_best"]) == (holm[o] >= 0.05)
            assert f"{reports.display_name(o)} p = {holm[o]:.3g}" in text
        assert f"p = {expected_kw.pvalue:.3g}" in text
    # 5 trials, fully separated: exact p = 2 / C(10, 5), Holm x 2.
    ccd = tests[(tests["weighting"] == "[0.5, 0.5]") & (tests["optimizer"] == "ccd")].iloc[0]
    assert ccd["p_holm"] == pytest.approx(2 * 2 / math.comb(10, 5)) and not ccd["same_as_best"]
    # With 3 trials nothing can be significant: the report says so.
    assert "[0.0, 1.0]: with 3 trial(s) per optimizer no Holm-corrected" in text
    assert "[0.5, 0.5]: with" not in text


def test_trials_convergence_uses_the_median(trials_study):
    directory, paths = trials_study
    study = reports.load_study(directory)
    histories = reports.convergence_histories(study, W55)
    calls, best = histories["GPS (median of 5 trials)"]
    assert list(calls) == [1, 2] and list(best) == [9.0, 1.2]
    calls, best = histories["CCD (median of 5 trials)"]
    assert list(best) == [9.0, 7.0]
    for name in ("convergence_w0.5-0.5.png", "convergence_w0-1.png", "final_scores.png"):
        assert_png(directory / "reports" / name)


# --------------------------------------------------------------------------- studies in progress

@pytest.mark.slow
def test_incomplete_study_reports_what_exists(tmp_path):
    scores = {key: value for key, value in RANDOM_SCORES.items() if key[1] != W01}
    finished = {run_id("ccd", W10, 0), run_id("gps", W10, 0), run_id("ccd", W55, 0)}
    directory = write_study(tmp_path / "partial", scores, finished=finished, budget=6)
    with open(directory / "evaluations.csv", "a") as handle:     # a row cut short by a kill
        handle.write("gps_w0.5-0.5_t0,gps,0.5,0.5,0,10,5,4,6.0")
    paths = reports.write_reports(directory)
    summary = (directory / "reports" / "summary.md").read_text()
    assert "- Runs: 3 complete, 3 in progress" in summary
    assert "## Incomplete runs" in summary
    for rid in ("cma_w1-0_t0", "gps_w0.5-0.5_t0", "cma_w0.5-0.5_t0"):
        assert f"| {rid} |" in summary
    assert "| gps_w0.5-0.5_t0 | 4 of 6 | 3.3 |" in summary
    assert "1 unreadable row(s) of evaluations.csv were skipped" in summary
    table1 = (directory / "reports" / "table1.md").read_text()
    assert "3.3 [2] *" in table1 and "run still in progress" in table1
    assert "| GPS [1.50] | **0.2 [1]** | 3.3 [2] * |" in table1
    table2 = pd.read_csv(directory / "reports" / "table2.csv")
    assert list(table2["complete"]) == [True, False]
    assert {p.name for p in paths} >= {"table1.csv", "table2.md", "convergence_w1-0.png", "summary.md"}


def test_missing_runs_csv_and_config(tmp_path):
    directory = write_study(tmp_path / "bare", {("gps", W55, 0): [4.0, 3.0]}, config=False)
    (directory / "runs.csv").unlink()
    reports.write_reports(directory)
    summary = (directory / "reports" / "summary.md").read_text()
    assert "# Study `bare`" in summary
    assert "no runs.csv yet" in summary and "- Runs: 0 complete, 1 in progress" in summary
    assert "(the most calls of any run so far; no budget in config.toml)" in summary


def test_runs_csv_disagreeing_with_evaluations_is_noted(tmp_path):
    directory = write_study(tmp_path / "odd", {("gps", W55, 0): [4.0, 3.0]})
    runs = pd.read_csv(directory / "runs.csv")
    runs.loc[0, "best_score"] = 2.5
    runs.to_csv(directory / "runs.csv", index=False)
    study = reports.load_study(directory)
    assert any("runs.csv gives best_score 2.5, evaluations.csv 3" in note for note in study.notes)


def test_empty_evaluations_file(tmp_path):
    directory = tmp_path / "fresh"
    directory.mkdir()
    (directory / "evaluations.csv").write_text(",".join(reports.EVALUATION_COLUMNS) + "\n")
    [path] = reports.write_reports(directory)
    assert "No objective call recorded yet" in path.read_text()


def test_a_directory_that_is_not_a_study(tmp_path):
    with pytest.raises(reports.NotAStudyError) as error:
        reports.write_reports(tmp_path)
    message = str(error.value)
    assert "evaluations.csv" in message and "python -m orchestrator run" in message
    assert isinstance(error.value, FileNotFoundError)
    with pytest.raises(FileNotFoundError, match="not a directory"):
        reports.write_reports(tmp_path / "nowhere")


def test_evaluations_missing_columns(tmp_path):
    (tmp_path / "evaluations.csv").write_text("run_id,optimizer,score\ngps_w1-0_t0,gps,1.0\n")
    with pytest.raises(ValueError, match="evaluations.csv lacks the column"):
        reports.write_reports(tmp_path)


# --------------------------------------------------------------------------- helpers

@pytest.mark.parametrize("values", [[3.0], [1.0, 2.0], [5.0, 1.0, 4.0, 2.0], [0.1, 0.2, 0.3, 0.4, 10.0]])
@pytest.mark.parametrize("q", [0.25, 0.5, 0.75])
def test_quantile_matches_numpy_on_finite_values(values, q):
    assert reports.quantile(values, q) == pytest.approx(np.quantile(values, q))


def test_quantile_with_inf():
    assert reports.quantile([1.0, INF, INF], 0.25) == INF
    assert reports.quantile([1.0, 2.0, INF], 0.5) == 2.0
    assert reports.quantile([1.0, 2.0, INF, INF], 0.5) == INF
    assert reports.quantile([INF, INF], 0.5) == INF
    assert math.isnan(reports.quantile([], 0.5))


def test_holm():
    assert list(reports.holm([0.01, 0.04, 0.03])) == pytest.approx([0.03, 0.06, 0.06])
    assert list(reports.holm([0.5, 0.001])) == pytest.approx([0.5, 0.002])
    adjusted = reports.holm([0.2, math.nan])
    assert adjusted[0] == pytest.approx(0.2) and math.isnan(adjusted[1])


def test_an_optimizer_without_a_run_for_a_weighting(tmp_path):
    scores = {("gps", W10, 0): [1.0], ("cma", W10, 0): [2.0], ("gps", W01, 0): [3.0]}
    study = reports.load_study(write_study(tmp_path / "gap", scores))
    result = reports.table1(study)
    table = result.frame.set_index("optimizer")
    assert table.loc["cma", "mean_rank"] == 2.0 and table.loc["cma", "weightings_ranked"] == 1
    assert math.isnan(table.loc["cma", "w0-1_rank"]) and table.loc["cma", "w0-1_trials"] == 0
    assert "| CMA [2.00] (over 1 of 2) | 2 [2] | n/a |" in result.markdown
    assert "n/a: no run of this optimizer for this weighting yet" in result.markdown


def test_runs_that_used_their_budget_count_as_complete_before_runs_csv_exists(tmp_path):
    scores = {("gps", W55, 0): [4.0, 3.0, 2.5], ("cma", W55, 0): [4.0, 3.5]}
    directory = write_study(tmp_path / "running", scores, budget=3)
    (directory / "runs.csv").unlink()
    study = reports.load_study(directory)
    assert study.bests.set_index("run_id")["complete"].to_dict() == {"gps_w0.5-0.5_t0": True,
                                                                      "cma_w0.5-0.5_t0": False}
    reports.write_reports(directory)
    summary = (directory / "reports" / "summary.md").read_text()
    assert "- Runs: 1 complete, 1 in progress" in summary
    assert "| cma_w0.5-0.5_t0 | 2 of 3 | 3.5 |" in summary


def _calls(run_id, optimizer, scores, batches, points=None):
    """evaluations.csv rows of one run: its scores by call, the batch of each call, and the
    design of each (by default a new one per call)."""
    rows = []
    for call, (score, batch) in enumerate(zip(scores, batches), 1):
        x = design.DEFAULT.copy()
        x[0] += 0.01 * (points[call - 1] if points else call)
        rows.append({"run_id": run_id, "optimizer": optimizer, "w_gf": 0.5, "w_rc": 0.5, "trial": 0, "seed": 0,
                     "call": call, "batch": batch, **dict(zip(design.NAMES, x)), "score": score})
    return rows


def test_runs_that_never_moved_are_named_with_why():
    from orchestrator.study.reading import run_bests, unmoved_runs
    evaluations = pd.DataFrame(
        _calls("pso_w0.5-0.5_t0", "pso", [3.0, 2.0, 4.0, 5.0, 2.5, 2.1], [1, 1, 1, 2, 2, 3], [1, 2, 3, 1, 2, 3])
        + _calls("gps_w0.5-0.5_t0", "gps", [3.0, 2.9, 2.5, 2.4, 2.6, 2.2], [1, 2, 3, 4, 5, 6])
        + _calls("asa_w0.5-0.5_t0", "asa", [3.0, 4.0, 5.0, 3.5, 6.0, 7.0], [1, 2, 3, 4, 5, 6])
        + _calls("cma_w0.5-0.5_t0", "cma", [3.0, 2.0, 1.0, 0.5, 0.4, 0.3, 0.2, 0.1], [1] * 8, [1] * 8))
    assert unmoved_runs(run_bests(evaluations)) == [      # GPS moved: it is not named
        "asa_w0.5-0.5_t0: its best is its first call",
        "cma_w0.5-0.5_t0: its best is a point of its start population; only 1 distinct points in 8 calls",
        "pso_w0.5-0.5_t0: its best is a point of its start population",
    ]


def test_a_start_point_evaluated_again_by_another_run_never_moved():
    """Firefly asks its start population two points at a time, so its start points lie outside
    its first batch; one it shares with PSO's first batch is its best: it never moved. A best
    that another run found later (not a start point) is a move, and is not named."""
    from orchestrator.study.reading import run_bests, unmoved_runs
    evaluations = pd.DataFrame(
        _calls("pso_w0.5-0.5_t0", "pso", [3.0, 2.0, 4.0, 5.0, 2.5], [1, 1, 1, 2, 2], [1, 2, 3, 4, 5])
        + _calls("firefly_w0.5-0.5_t0", "firefly", [3.0, 3.0, 2.8, 3.0, 2.0, 3.0], [1, 1, 2, 2, 3, 3],
                 [1, 1, 6, 1, 2, 1])
        + _calls("gps_w0.5-0.5_t0", "gps", [3.0, 2.9, 2.5, 2.4, 2.6], [1, 2, 3, 4, 5], [1, 10, 11, 12, 13])
        + _calls("cma_w0.5-0.5_t0", "cma", [3.0, 2.9, 2.4, 2.6], [1, 1, 2, 3], [20, 21, 12, 22]))
    bests = run_bests(evaluations).set_index("run_id")
    assert bests.loc["firefly_w0.5-0.5_t0", "best_start_point"] == "a start point of pso_w0.5-0.5_t0 (call 2)"
    assert bests.loc["cma_w0.5-0.5_t0", "best_start_point"] == ""       # GPS's call 4, not a start point
    assert unmoved_runs(bests.reset_index()) == [
        "pso_w0.5-0.5_t0: its best is a point of its start population",
        "firefly_w0.5-0.5_t0: its best (call 5) is a start point of pso_w0.5-0.5_t0 (call 2), evaluated again",
    ]


def test_reweighted_finds_the_point_another_run_asked(tmp_path):
    """The [0.5, 0.5] run asked a point whose RC beats the [0, 1] run's best under [0, 1]."""
    from orchestrator.reports import reweighted
    directory = tmp_path / "study"
    directory.mkdir()
    rows = []
    for run_id, (w_gf, w_rc), points in (
            ("gps_w0.5-0.5_t0", (0.5, 0.5), [(0.10, 7.0, 0.0), (0.30, 5.0, 0.0), (0.05, 6.0, 0.0)]),
            ("gps_w0-1_t0", (0.0, 1.0), [(0.20, 6.5, 0.0), (0.25, 5.5, 0.0), (0.40, 5.0, 1.0)])):
        for call, (gf, rc, penalty) in enumerate(points, 1):
            x = design.DEFAULT.copy()
            x[0] += 0.1 * call + (0.01 if w_gf == 0 else 0.0)
            rows.append({"run_id": run_id, "optimizer": "gps", "w_gf": w_gf, "w_rc": w_rc, "trial": 0, "seed": 0,
                         "call": call, "batch": call, **dict(zip(design.NAMES, x)), "ground_following": gf,
                         "ride_comfort": rc, "penalty": penalty, "score": w_gf * gf + w_rc * rc + penalty,
                         "failed": False, "plausible": True, "implausible_reasons": ""})
    pd.DataFrame(rows).to_csv(directory / "evaluations.csv", index=False)
    (directory / "config.toml").write_text('[study]\nname = "r"\nbudget = 3\noptimizers = ["gps"]\n'
                                           'weightings = [[0.5, 0.5], [0.0, 1.0]]\n')
    table = reweighted.reweighted(reports.load_study(directory)).set_index("weighting")
    under_rc = table.loc["[0.0, 1.0]"]
    assert (under_rc["run_id"], under_rc["call"], under_rc["score"]) == ("gps_w0.5-0.5_t0", 2, 5.0)
    assert under_rc["own_best_score"] == 5.5 and under_rc["beats_own_runs"]
    own = table.loc["[0.5, 0.5]"]
    assert (own["run_id"], own["call"], own["beats_own_runs"]) == ("gps_w0.5-0.5_t0", 2, False)
    assert reweighted.summary_lines(table.reset_index()) == [
        "- [0.0, 1.0]: the point gps_w0.5-0.5_t0 asked at call 2 scores 5 under it, better than its own "
        "runs' best 5.5 (gps_w0-1_t0)"]


def test_the_figures_of_a_best_whose_traced_ride_failed_say_so(tmp_path, monkeypatch):
    """The study's own trace figures: a best's trace that ends before the study's ride length
    is of a ride that failed, and its figures and telemetry sheet say so; a whole one's do not."""
    from orchestrator.reports import figures, style
    directory = write_study(tmp_path / "study", {("gps", W10, 0): [0.9, 0.2], ("gps", W55, 0): [4.0, 3.3]})
    study = reports.load_study(directory)
    best = reports.table2(study.bests)
    (directory / "traces").mkdir()
    for _, row in best.iterrows():
        trace = synthetic_trace([row[c] for c in reports.TABLE2_PARAMETER_COLUMNS])
        if row["w_gf"] == 1.0:
            trace = trace.iloc[:251]                     # the ride stopped at 0.25 s of 1 s
        trace.to_csv(directory / "traces" / f"best_w{row['w_gf']:g}-{row['w_rc']:g}_seed1.csv", index=False)
    titles = {}
    monkeypatch.setattr(style, "save", lambda fig, path: titles.setdefault(Path(path), fig.get_suptitle()))
    notes = []
    figures.trace_figures(study, best, tmp_path / "reports", notes)
    failed = [title for path, title in titles.items() if "w1-0" in str(path)]
    calm = [title for path, title in titles.items() if "w0.5-0.5" in str(path)]
    assert len(failed) == 4 and len(calm) == 4             # three ride figures and the sheet each
    assert all(t.startswith("FAILED at t = 0.25 s on seed 1: its trace ends early") for t in failed)
    assert not any("FAILED" in t for t in calm)
    assert notes == ["best_w1-0_seed1.csv: the ride on seed 1 failed at t = 0.25 s: its trace ends early "
                     "(no reason recorded); its figures say FAILED and show no statistic of it"]
