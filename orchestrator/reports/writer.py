"""Reports of a study, regenerated from its CSV files alone (no simulation).

A study directory ``results/<study>/`` holds ``evaluations.csv`` (one row per objective
call), ``runs.csv`` (one row per finished run), ``config.toml`` (the resolved config) and
``traces/`` (traces of the best designs). :func:`write_reports` reads them and writes into
``<study>/reports/``:

- ``table1.csv``, ``table1.md``: the paper's Table 1, the best score of every optimizer for
  every weighting with its rank in the column and the optimizer's mean rank. With several
  trials per optimizer and weighting: the median and interquartile range over the trials,
  ranks by median, a Kruskal-Wallis test per weighting and Mann-Whitney U tests of each
  optimizer against the column's best (Holm-corrected); ``table1_tests.csv`` lists them.
- ``table2.csv``, ``table2.md``: the paper's Table 2, the best design of each weighting.
- ``convergence_w{w_gf}-{w_rc}.png``, ``final_scores.png`` and the three run figures of each
  best design's trace (``best_w{w_gf}-{w_rc}_seed{seed}_{positions,travel,damping}.png``).
- ``pareto.csv``, ``pareto.png``: the trade-off front between ground following and ride
  comfort among every plausible point the study evaluated (docs/constraints.md).
- ``data_profiles.csv``, ``data_profiles.png`` (only when some optimizer and weighting has
  several trials): the data profiles of reports/profiles.py, the fraction of each
  optimizer's trials that came within tau of the best score any run of the weighting found,
  against objective calls; tau = 1e-1 and 1e-3.
- ``sensitivity_w{w_gf}-{w_rc}.png`` from each ``sensitivity_w{w_gf}-{w_rc}.csv`` the study
  wrote when it finished (each weighting's best swept one parameter at a time;
  reports/sensitivity.py).
- ``summary.md``: a short report that gathers all of the above; it opens with a warning
  naming every implausible best design and why.

A study still running is reported as far as it got: a run found in ``evaluations.csv`` but
not yet in ``runs.csv`` is *in progress*, its best so far is used and marked.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .. import design
from ..problem import describe_terrain, format_seed_list, format_speeds
from ..files import naming
from .figures import (convergence_figures, data_profiles_figure_of_study, final_scores_figure, pareto_figure,
                      trace_figures)
from .formatting import bullets, display_name, markdown_table, score_text, weighting_text
from ..study.progress import Progress
from ..study.reading import StudyResults, config_value, load_study, unmoved_runs
from .pareto import pareto_front
from .profiles import TAUS, study_profiles
from . import drawing, reweighted, sensitivity
from .tables import Table1, table1, table2, table2_markdown


def write_reports(study_dir, rank_method: str = "dense", workers: int | None = None,
                  progress: bool | None = False) -> list[Path]:
    """Regenerate every report of the study in ``study_dir/reports/``; returns the paths
    written. Raises NotAStudyError when ``study_dir`` has no evaluations.csv.

    The tables, notes and summary are made in this process; the figures are drawn side by
    side on ``workers`` processes (default: one per core; 1 draws them here, one after
    another). Either way the same files are written, the CSV and Markdown byte for byte
    (reports/drawing.py). progress: None to count the figures drawn as fits the terminal
    (study/progress.py), False (the default) for silence."""
    drawer = drawing.drawer(workers)          # a bad count is an error before anything is read
    study = load_study(study_dir)
    out = study.directory / "reports"
    out.mkdir(parents=True, exist_ok=True)
    with naming(out), Progress(0, "figure", "report", enabled=progress, phase=True) as drawn:
        # (naming: pandas' and matplotlib's failed writes name no file)
        return _write_all(study, out, rank_method, drawing.Counted(drawer, drawn))


def _write(path: Path, text: str) -> Path:
    path.write_text(text if text.endswith("\n") else text + "\n", encoding="utf-8")
    return path


def _write_all(study: StudyResults, out: Path, rank_method: str, drawer) -> list[Path]:
    if study.bests.empty:
        text = (f"# Study `{study.name}`\n\nNo objective call recorded yet: evaluations.csv is empty. "
                "Run the study ('python -m orchestrator run') and report again.\n")
        return [_write(out / "summary.md", text)]
    notes = list(study.notes)
    t1 = table1(study, rank_method)
    written = _write_table1(study, t1, out)
    t2 = table2(study)
    t2.to_csv(out / "table2.csv", index=False)
    t2_md = table2_markdown(t2)
    written += [out / "table2.csv",
                _write(out / "table2.md", f"# {study.name}: Table 2: best design points\n\n{t2_md}")]
    # Each figure goes to the drawer as soon as its data are ready, the sweeps' first (the
    # costliest figures: drawn last, one would keep a worker busy after the others are done);
    # the drawer raises the first failure, in the order submitted, when waited for. The sweeps'
    # notes still come last.
    sweep_notes = []
    with drawer:
        sweeps = sensitivity.write_figures(out, sweep_notes, drawer)
        convergence = convergence_figures(study, out, drawer)
        final_path = final_scores_figure(study, t1, out, drawer)
        traces = trace_figures(study, t2, out, notes, drawer)
        written += [p for _, p in convergence] + [final_path] + [p for _, paths in traces for p in paths]
        front = _write_pareto(study, t2, out, notes, drawer)
        written += front
        profiles = _write_profiles(study, t1, out, notes, drawer)
        written += profiles
        best_per_weighting = _write_reweighted(study, out, notes)
        written += [out / "reweighted.csv"] if best_per_weighting else []
        written += [png for _, _, png in sweeps]
        notes += sweep_notes
        drawer.wait()
    written.append(_write(out / "summary.md", _summary(study, t1, t2, t2_md, convergence, final_path,
                                                      traces, front, profiles, notes, best_per_weighting,
                                                      sweeps)))
    return written


def _write_reweighted(study: StudyResults, out: Path, notes: list[str]) -> list[str]:
    """reweighted.csv, and the summary's lines about it ([] when the rows cannot say)."""
    needed = ("ground_following", "ride_comfort", "penalty")
    if any(c not in study.evaluations for c in needed):
        notes.append("evaluations.csv lacks GF, RC or the penalty: no reweighted.csv")
        return []
    table = reweighted.reweighted(study)
    table.to_csv(out / "reweighted.csv", index=False)
    lines = reweighted.summary_lines(table)
    return lines or ["- Each weighting's own runs found the best of all the study's points under it."]


def _write_profiles(study: StudyResults, t1: Table1, out: Path, notes: list[str], drawer) -> list[Path]:
    """data_profiles.csv and data_profiles.png, when some cell has several trials."""
    if not t1.trials:
        return []
    profiles, _ = study_profiles(study, TAUS, notes)
    if profiles.empty:
        return []
    profiles.to_csv(out / "data_profiles.csv", index=False)
    return [out / "data_profiles.csv", data_profiles_figure_of_study(study, profiles, out, drawer)]


def _write_pareto(study: StudyResults, t2: pd.DataFrame, out: Path, notes: list[str], drawer) -> list[Path]:
    """pareto.csv and pareto.png, when the study says which points are plausible."""
    if not study.judged:
        return []
    front = pareto_front(study.evaluations)
    front.to_csv(out / "pareto.csv", index=False)
    if front.empty:
        notes.append("no evaluated point is plausible: pareto.csv is empty")
    return [out / "pareto.csv", pareto_figure(study, front, t2, out / "pareto.png", drawer)]


def _write_table1(study: StudyResults, t1: Table1, out: Path) -> list[Path]:
    t1.frame.to_csv(out / "table1.csv", index=False)
    written = [out / "table1.csv"]
    if t1.trials:
        t1.tests.to_csv(out / "table1_tests.csv", index=False)
        written.append(out / "table1_tests.csv")
    title = "Table 1: weighted objective values" + (" (median over trials)" if t1.trials else "")
    written.append(_write(out / "table1.md", f"# {study.name}: {title}\n\n{t1.markdown}"))
    return written


# --------------------------------------------------------------------------- summary.md

def _summary(study: StudyResults, t1: Table1, t2: pd.DataFrame, t2_md: str, convergence, final_path,
             traces, front, profiles, notes, best_per_weighting=(), sweeps=()) -> str:
    lines = [f"# Study `{study.name}`", "", *_implausible_warning(t2), *_overview(study), ""]
    if len(study.incomplete):
        lines += _incomplete_runs(study)
    lines += _unmoved_warning(study)
    lines += ["## Table 1: weighted objective values", "", t1.markdown, "",
              "## Table 2: best design points", "", t2_md, "", "## Figures", ""]
    lines += _figure_links(convergence, final_path, traces)
    if front:
        lines.append(f"- Trade-off between ground following and ride comfort (plausible points): "
                     f"[pareto.png](pareto.png), [pareto.csv](pareto.csv)")
    if best_per_weighting:
        lines += ["", "## The study's best per weighting", "",
                  "[reweighted.csv](reweighted.csv): for each weighting, the best of every point the study "
                  "evaluated (any run's), scored under that weighting with its penalty.", "",
                  *best_per_weighting]
    if sweeps:
        lines += ["", "## Sensitivity around each weighting's best", "", _SENSITIVITY_TEXT, ""]
        for _, table, png in sweeps:
            lines += sensitivity.summary_lines(table, png.name, png.with_suffix(".csv").name)
    if profiles:
        lines += ["", "## Data profiles", "", *_profile_lines(profiles)]
    lines += ["", "## Calls", "", *_calls(study)]
    if notes:
        lines += ["", "## Notes", "", bullets(notes)]
    return "\n".join(lines) + "\n"


_SENSITIVITY_TEXT = ("Each parameter swept alone around the weighting's best, the others held: the score's "
                     "change for a -10 % and a +10 % move (in % of the best's score), and the 1 % window, the "
                     "values over which the score stays within 1 % of the best's, each end marked by what "
                     "ends it: … where the sweep ends inside it (open), (bound) at the parameter's [constraints] "
                     "bound, (limit) where a limit's penalty begins (located by bisection), (failure) before a "
                     "failed point, and a bare value where the score crosses the 1 % level "
                     "(docs/reading_results.md, Sensitivity).")


def _profile_lines(profiles: list[Path]) -> list[str]:
    taus = " and ".join(f"{tau:g}" for tau in TAUS)
    return [f"[{profiles[1].name}]({profiles[1].name}), [{profiles[0].name}]({profiles[0].name}): for each "
            f"weighting and tau ({taus}), the fraction of each optimizer's trials that have come within "
            "tau of the best score any run of that weighting found (a reduction from the start point's "
            "score of at least 1 - tau of the largest reduction), against objective calls; a curve "
            "that is higher earlier is better (docs/reading_results.md, Data profiles)."]


def _unmoved_warning(study: StudyResults) -> list[str]:
    """A note naming every run that never moved, and why."""
    unmoved = unmoved_runs(study.bests)
    if not unmoved:
        return []
    return ["> **Runs that never moved.** Their best is a start point (a point of their start "
            "population or first call, or of any run's, evaluated again), or under a quarter of their "
            "calls are distinct points:", ">",
            *[f"> - {line}" for line in unmoved], ""]


def _implausible_warning(t2: pd.DataFrame) -> list[str]:
    """A warning naming every best design no rider could fit, and why."""
    implausible = t2[(t2["plausible"] == False) & np.isfinite(t2["score"].astype(float))]  # noqa: E712
    if implausible.empty:
        return []
    lines = ["> **Warning: implausible best designs.** These answers solve the problem as stated "
             "but could not be fitted to a bike (docs/constraints.md; configs/realistic.toml poses "
             "a problem where they cannot win):", ">"]
    lines += [f"> - {r['weighting']} ({display_name(r['optimizer'])}, {r['run_id']}): "
              f"{r['implausible_reasons']}" for _, r in implausible.iterrows()]
    return lines + [""]


def _expected_runs(study: StudyResults) -> int | None:
    optimizers = config_value(study.config, "optimizers")
    weightings = config_value(study.config, "weightings")
    trials = config_value(study.config, "trials")
    try:
        count = len(optimizers) if isinstance(optimizers, (list, tuple)) else None
        count = count * len(weightings) if count and isinstance(weightings, (list, tuple)) else None
        return count * int(trials if trials is not None else 1) if count else None
    except (TypeError, ValueError):
        return None


def _overview(study: StudyResults) -> list[str]:
    bests = study.bests
    budget = study.budget if study.budget else int(bests["last_call"].max())
    budget_source = "" if study.budget else " (the most calls of any run so far; no budget in config.toml)"
    seeds = config_value(study.config, "seeds", ("evaluation",))
    lines = [f"- Budget: {budget} objective calls per run{budget_source}",
             "- Weightings [w_gf, w_rc]: " + ", ".join(weighting_text(*w) for w in study.weightings),
             "- Optimizers: " + ", ".join(display_name(o) for o in study.optimizers),
             f"- Trials per optimizer and weighting: {len(set(bests['trial']))}"]
    if isinstance(seeds, list):
        lines.append(f"- Terrain seeds scored per design point: {format_seed_list(seeds)} ({len(seeds)})")
    settings = study.problem.settings
    if settings.speeds:
        lines.append(f"- Riding speeds: {format_speeds(settings.speeds)}, every seed at each (scores are means "
                     "over all those runs)")
    if settings.terrains:
        lines.append(f"- Terrains: {describe_terrain(settings)}, every seed on each; a point's GF and RC "
                     "are the weighted means of its means on each terrain (their own columns in evaluations.csv)")
    complete = int(bests["complete"].sum())
    expected = _expected_runs(study)
    status = f"- Runs: {complete} complete, {len(bests) - complete} in progress"
    if expected is not None and expected > len(bests):
        status += f", {expected - len(bests)} not started (of {expected})"
    return lines + [status]


def _incomplete_runs(study: StudyResults) -> list[str]:
    of_budget = f" of {study.budget}" if study.budget else ""
    table = markdown_table(["Run", "Calls so far", "Best so far"],
                           [[r["run_id"], f"{r['calls']}{of_budget}", score_text(r["best_score"])]
                            for _, r in study.incomplete.iterrows()],
                           ["l", "r", "r"])
    return ["## Incomplete runs", "",
            "These runs have rows in evaluations.csv but are not finished (not in runs.csv, "
            "budget not used up); the tables use their best so far.", "", table, ""]


def _figure_links(convergence, final_path: Path, traces) -> list[str]:
    lines = [f"- Convergence {text}: [{p.name}]({p.name})" for text, p in convergence]
    lines.append(f"- Final best scores: [{final_path.name}]({final_path.name})")
    for text, paths in traces:
        lines.append(f"- Best design {text}: " + ", ".join(f"[{p.stem.rsplit('_', 1)[-1]}]({p.name})"
                                                         for p in paths))
    return lines


def _calls(study: StudyResults) -> list[str]:
    """How many calls, distinct and simulated points, failures and why, and the wall time."""
    ev = study.evaluations
    cached = ev["cached"] if "cached" in ev else pd.Series(False, index=ev.index)
    failed = ev["failed"] if "failed" in ev else np.isinf(ev["score"])
    distinct = int(ev.drop_duplicates(list(design.NAMES)).shape[0])
    reason = ev["reason"].fillna("").astype(str) if "reason" in ev else pd.Series("", index=ev.index)
    unphysical = reason.str.startswith("unphysical")
    lines = [f"- Objective calls: {len(ev)}",
             f"- Distinct design points: {distinct} (over the whole study)",
             f"- Simulated points (calls not answered from the cache): {int((~cached & ~unphysical).sum())}",
             f"- Failed calls (score +inf): {int(failed.sum())}"
             + (f", of which {int(unphysical.sum())} unphysical (sign constraints, not simulated)"
                if unphysical.any() else "")]
    if "wall_time" in ev:
        lines.append(f"- Wall time of the calls: {float(ev['wall_time'].fillna(0).sum()):.1f} s")
    runs = study.runs
    if runs is not None and {"distinct_points", "simulated_points"} <= set(runs.columns):
        lines.append(f"- Per run (runs.csv): distinct points {int(runs['distinct_points'].sum())}, "
                     f"simulated points {int(runs['simulated_points'].sum())} in total")
    if "reason" in ev and failed.any():
        lines += _failure_reasons(ev, failed)
    return lines


def _failure_reasons(ev: pd.DataFrame, failed: pd.Series) -> list[str]:
    """The five most frequent reasons of the failed calls; reasons that differ only in their
    numbers ("k2 = -5.4 must be > 0") count as one."""
    reasons = ev.loc[failed, "reason"].fillna("").astype(str).str.slice(0, 160)
    reasons = reasons.str.replace(r"-?\b\d+(?:\.\d+)?(?:e[-+]?\d+)?\b", "#", regex=True)
    counts = reasons.value_counts().head(5)
    return ["", "Most frequent failure reasons (# stands for a number):", "",
            *(f"- {count} x {reason or '(no reason recorded)'}" for reason, count in counts.items())]
