"""The GF-RC trade-off front and the plausibility in a study's reports, on synthetic studies."""
from __future__ import annotations

import itertools

import numpy as np
import pandas as pd
import pytest

from orchestrator import design, reports
from orchestrator.reports.pareto import non_dominated, pareto_front, penalized_objectives

RIM_REASONS = "static tire compression 147 % > 100 %; time on the rim 97 % of the run > 1 % of the run"


def dominated_by_brute_force(gf, rc):
    n = len(gf)
    return np.array([any(gf[j] <= gf[i] and rc[j] <= rc[i] and (gf[j] < gf[i] or rc[j] < rc[i])
                         for j in range(n)) for i in range(n)])


@pytest.mark.parametrize("seed", range(5))
def test_non_dominated_matches_the_definition_with_ties(seed):
    rng = np.random.default_rng(seed)
    gf = rng.integers(0, 8, 60).astype(float)      # small integers: many ties in each objective
    rc = rng.integers(0, 8, 60).astype(float)
    assert (non_dominated(gf, rc) == ~dominated_by_brute_force(gf, rc)).all()


def evaluation_rows(rng, count, run_id="gps_w0.5-0.5_t0"):
    """Random evaluated points; about a third implausible, some penalized, some repeated."""
    rows = []
    for call in range(1, count + 1):
        x = design.DEFAULT + rng.normal(0, 0.1, design.DIMENSION)
        gf, rc = rng.uniform(0.001, 0.1), rng.uniform(5.0, 9.0)
        plausible = rng.uniform() > 0.35
        penalty = 100.0 * (1 + rng.uniform()) if rng.uniform() < 0.15 else 0.0
        rows.append({"run_id": run_id, "optimizer": "gps", "w_gf": 0.5, "w_rc": 0.5, "trial": 0, "seed": 0,
                     "call": call, "batch": call, **dict(zip(design.NAMES, x)), "ground_following": gf,
                     "ride_comfort": rc, "penalty": penalty, "score": 0.5 * gf + 0.5 * rc + penalty,
                     "failed": False, "failed_seeds": "", "reason": "", "rim_strikes": 0.0, "rim_time": 0.0,
                     "bottom_outs": 0.0, "airborne_time": 1.0, "sag_percent": 30.0,
                     "tire_compression_percent": 20.0, "plausible": plausible,
                     "implausible_reasons": "" if plausible else RIM_REASONS, "cached": False, "wall_time": 0.1})
    rows += [dict(r, call=count + i + 1, cached=True) for i, r in enumerate(rows[:10])]   # asked again
    return rows


def test_the_front_is_non_dominated_and_no_plausible_point_dominates_it():
    evaluations = pd.DataFrame(evaluation_rows(np.random.default_rng(3), 400))
    front = pareto_front(evaluations)
    assert len(front) >= 3 and front["plausible"].all()
    assert not front.duplicated(list(design.NAMES)).any()
    plausible = evaluations[evaluations["plausible"]]
    points_gf, points_rc = penalized_objectives(plausible)
    for gf, rc in zip(*penalized_objectives(front)):
        assert not ((points_gf <= gf) & (points_rc <= rc) & ((points_gf < gf) | (points_rc < rc))).any()
    assert list(front["ground_following"]) == sorted(front["ground_following"])
    # Every plausible point off the front is dominated by a front row.
    off = plausible[~plausible[list(design.NAMES)].apply(tuple, axis=1).isin(
        front[list(design.NAMES)].apply(tuple, axis=1))]
    front_gf, front_rc = penalized_objectives(front)
    for gf, rc in zip(*penalized_objectives(off)):
        assert ((front_gf <= gf) & (front_rc <= rc)).any()


def test_an_implausible_point_never_enters_the_front_even_when_it_dominates():
    rows = evaluation_rows(np.random.default_rng(4), 50)
    rows.append(dict(rows[0], call=999, ground_following=1e-6, ride_comfort=1.0, penalty=0.0,
                     k1=99.0, plausible=False, implausible_reasons=RIM_REASONS))
    front = pareto_front(pd.DataFrame(rows))
    assert 99.0 not in set(front["k1"]) and front["ground_following"].min() > 1e-6


def write_judged_study(directory, constraints=""):
    """A study of two runs whose [1, 0] best rides on its rims and whose [0, 1] best is plausible."""
    rng = np.random.default_rng(5)
    rows = evaluation_rows(rng, 60, "gps_w0-1_t0")
    for row in rows:
        row.update(w_gf=0.0, w_rc=1.0, score=row["ride_comfort"] + row["penalty"])
    min(rows, key=lambda r: r["score"]).update(plausible=True, implausible_reasons="")
    rim = [dict(r, run_id="gps_w1-0_t0", w_gf=1.0, w_rc=0.0, score=r["ground_following"] + r["penalty"])
           for r in evaluation_rows(rng, 40, "gps_w1-0_t0")]
    best = min(rim, key=lambda r: r["score"])
    best.update(plausible=False, implausible_reasons=RIM_REASONS)
    directory.mkdir(parents=True)
    pd.DataFrame(rows + rim, columns=reports.EVALUATION_COLUMNS).to_csv(directory / "evaluations.csv", index=False)
    (directory / "config.toml").write_text(f'[study]\nname = "judged"\nbudget = 70\n{constraints}')
    return directory


@pytest.mark.slow
def test_reports_judge_the_bests_and_write_the_front(tmp_path):
    directory = write_judged_study(tmp_path / "judged")
    reports.write_reports(directory)
    out = directory / "reports"
    t2 = pd.read_csv(out / "table2.csv").set_index("weighting")
    assert not t2.loc["[1.0, 0.0]", "plausible"] and t2.loc["[0.0, 1.0]", "plausible"]
    assert t2.loc["[1.0, 0.0]", "implausible_reasons"] == RIM_REASONS
    summary = (out / "summary.md").read_text()
    assert summary.splitlines()[2].startswith("> **Warning: implausible best designs.**")
    assert f"[1.0, 0.0] (GPS, gps_w1-0_t0): {RIM_REASONS}" in summary
    assert "[0.0, 1.0] (GPS" not in summary.split("- Budget")[0]
    front = pd.read_csv(out / "pareto.csv")
    assert list(front.columns[:11]) == [*design.NAMES, "ground_following", "ride_comfort", "plausible"]
    assert front["plausible"].all() and (out / "pareto.png").stat().st_size > 5000
    assert "pareto.png" in summary


@pytest.mark.slow
def test_a_constrained_study_names_the_limits_its_bests_sit_on(tmp_path):
    directory = write_judged_study(tmp_path / "constrained", "\n[constraints]\nsag_percent = [25.0, 30.0]\n")
    reports.write_reports(directory)
    t2 = pd.read_csv(directory / "reports" / "table2.csv")
    assert (t2["active_limits"] == "sag <= 30 %").all()      # every point has 30 % sag
    assert "| Active limits |" in (directory / "reports" / "table2.md").read_text()


@pytest.mark.slow
def test_an_unconstrained_study_has_no_active_limits_column_in_markdown(tmp_path):
    directory = write_judged_study(tmp_path / "free")
    reports.write_reports(directory)
    assert "Active limits" not in (directory / "reports" / "table2.md").read_text()


@pytest.mark.parametrize("count", [0, 1, 2])
def test_front_of_tiny_sets(count):
    gf, rc = np.arange(count, dtype=float), np.arange(count, dtype=float)[::-1].copy()
    assert non_dominated(gf, rc).sum() == count
    for a, b in itertools.combinations(range(count), 2):
        assert not (gf[a] <= gf[b] and rc[a] <= rc[b])
