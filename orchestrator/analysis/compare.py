"""Tunings from saved results side by side, optionally re-scored on fresh terrain seeds.

The inputs are study folders and design CSV files (analysis/tunings.py reads them).
:func:`compare_tunings` puts the tunings in one table with what a rider reads off them (sag,
static tire compression, damping ratios, the ride events of its rides), judges each by the
plausibility rules (and, in a constrained study, names the limits it sits on) and, given
``rescore_seeds``, scores each of them on terrain seeds the optimizers never saw: a tuning
whose score rises markedly there was fitted to the study's seeds rather than to rough ground
in general. It also traces each tuning for its telemetry. reports/comparison.py writes the
result (comparison.csv, .md, .png, comparison_telemetry.png and, for two or more studies,
their data profiles).
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from .. import design, limits
from ..problem import EvaluationSettings, TuningProblem, format_seed_list, format_speeds
from ..study.folder import StudyFolder, find_study
from ..study.progress import Progress
from . import rider, telemetry
from .telemetry import Telemetry
from .tunings import TUNING_COLUMNS, load_tunings, study_name, tunings_and_origins

__all__ = ["CompareResult", "TUNING_COLUMNS", "RIDER_COLUMNS", "PLAUSIBILITY_COLUMNS", "ACTIVE_LIMITS_COLUMN",
           "RESCORE_COLUMNS", "compare_tunings", "load_tunings"]

RIDER_COLUMNS = ["sag_percent", "tire_compression_percent", "zeta_RH", "zeta_RL", "zeta_CL", "zeta_CH",
                 "rim_strikes", "rim_time", "bottom_outs", "airborne_time"]
EVENT_COLUMNS = RIDER_COLUMNS[-4:]      # means per run over the judging seeds
PLAUSIBILITY_COLUMNS = ["plausible", "implausible_reasons"]
ACTIVE_LIMITS_COLUMN = "active_limits"  # only when the settings have constraint limits
PROVENANCE_COLUMNS = ["saved_on", "rescored_on"]   # what each score was computed on (problem_text)
RESCORE_COLUMNS = ["rescored_ground_following", "rescored_ride_comfort", "rescored_penalty",
                   "rescored_score", "score_change", "score_change_percent", "rescored_failed",
                   "rescored_reason"]
TRACE_INTERVAL = 1e-3   # s, the telemetry's sample interval (as simulate's default)
TELEMETRY_SEEDS = 5     # traced per tuning at most: a rescore on 100 seeds need not trace 100


@dataclass
class CompareResult:
    table: pd.DataFrame                      # one row per tuning (the columns of comparison.csv)
    paths: list[Path]                        # files written
    out_dir: Path
    rescore_seeds: tuple[int, ...] | None
    settings: EvaluationSettings             # model, solver, terrain, limits; the judging seeds
    notes: list[str] = field(default_factory=list)
    telemetry: dict[str, Telemetry] = field(default_factory=dict)   # label -> over telemetry_seeds
    telemetry_seeds: tuple[int, ...] = ()    # the first TELEMETRY_SEEDS rescoring seeds, else the first seed
    profiles: pd.DataFrame | None = None     # comparison_profiles.csv, None when not written
    inputs: list = field(default_factory=list)   # the study folders and CSV files compared
    ridden_seeds: tuple[int, ...] = ()       # every seed the compared tunings' studies rode

    @property
    def constrained(self) -> bool:
        """Whether the settings have [constraints] limits (then the table has active_limits)."""
        return self.settings.constraint_limits.any


# --------------------------------------------------------------------------- scoring

def _tuning_telemetry(labels, points, sags, futures, model) -> dict[str, Telemetry]:
    """Each tuning's telemetry from its traces, analysed as they arrive so that only one
    tuning's traces are held at a time; a tuning without a successful trace is left out."""
    from ..sim.tasks import result_or
    found = {}
    for label, x, sag, future in zip(labels, points, sags, futures):
        traces = result_or(future, lambda lost: [])
        if traces:
            found[label] = telemetry.analyse(traces, x, model, label,
                                             sag_percent=sag if math.isfinite(sag) else None)
    return found


def problem_text(settings: EvaluationSettings) -> str:
    """What a score was computed on: 'seeds 1-20', 'seeds 1-5 at 3, 8 m/s', 'seeds 1-5 on paper and iso-C'."""
    where = settings.conditions_text
    return f"seeds {format_seed_list(settings.seeds)}" + (f" {where}" if where else "")


UNKNOWN_PROBLEM = "unknown (not from a study)"


def _saved_on(problem: TuningProblem | None, origin: Path) -> str:
    """'seeds 1-20 (study paper)': the seeds and problem of a tuning's saved score."""
    if problem is None:
        return UNKNOWN_PROBLEM
    return f"{problem_text(problem.settings)} (study {study_name(find_study(origin).directory)})"


def _saved_problem(origin: Path) -> TuningProblem | None:
    """The problem a tuning's saved score was computed on: its study's (the input study, or the
    study a CSV file lies in); None when the input is no study's."""
    folder = find_study(origin)
    return _problem_or_none(folder.directory) if folder is not None else None


def _score_key(problem: TuningProblem | None, seeds=None) -> str | None:
    """What decides a score: the settings' fingerprint, the plausibility rules (which change no
    score) left out, with other seeds if given; None for an unknown problem."""
    if problem is None:
        return None
    settings = dataclasses.replace(problem.settings, plausibility=limits.PLAUSIBLE)
    return dataclasses.replace(settings, seeds=tuple(seeds) if seeds else settings.seeds).fingerprint()


def _provenance_notes(table: pd.DataFrame, keys: list, comparable: list[bool], rescoring: bool) -> list[str]:
    """Say where scores of different seeds or problems sit in one column, and which changes are left out."""
    notes = []
    if len(set(keys)) > 1:
        groups: dict = {}
        for key, label, where in zip(keys, table["label"], table["saved_on"]):
            groups.setdefault((key, where), []).append(label)
        notes.append("the saved scores were computed on different seeds or problems, so they compare only "
                     "as far as those agree (--rescore scores every tuning on the same seeds): "
                     + "; ".join(f"{', '.join(names)} on {where}" for (key, where), names in groups.items()))
    unlike = [label for label, same in zip(table["label"], comparable) if not same]
    if rescoring and unlike:
        notes.append("Change left out for " + ", ".join(unlike) + ": the saved score is of another problem "
                     "than the rescore (other model, solver, terrain, speeds or limits, or unknown), so the "
                     "difference would not be the seeds' alone")
    return notes


def _study_notes(inputs, settings: EvaluationSettings, rescore_seeds) -> list[str]:
    """Warn where a study's saved scores are not comparable with the rescoring."""
    notes = []
    for path in _study_folders(inputs):
        study = _problem_or_none(path)
        if study is None:
            continue
        name = study_name(path)
        theirs, here = dataclasses.asdict(study.settings.model), dataclasses.asdict(settings.model)
        different = [f"{k} = {v:g} (here {here[k]:g})" for k, v in theirs.items() if v != here[k]]
        if different:
            notes.append(f"study {name} used other model constants: {', '.join(different)}; its saved "
                         "scores are not directly comparable with the rescored ones")
        shared = sorted(set(study.settings.seeds) & set(rescore_seeds or ()))
        if shared:
            notes.append(f"study {name} was optimized on seed(s) {', '.join(map(str, shared))}, "
                         "which are among the rescoring seeds: those are not fresh terrain")
    return notes


def _study_folders(inputs) -> list[Path]:
    return [Path(item) for item in inputs if StudyFolder(item).has_config()]


def _problem_or_none(directory: Path) -> TuningProblem | None:
    """The problem a study posed, from its config.toml (None if unreadable)."""
    try:
        return StudyFolder(directory).problem
    except (OSError, ValueError):
        return None


def _problem_for(inputs, notes: list[str]) -> tuple[TuningProblem, str | None]:
    """The first study's problem (model, solver, terrain, limits) and its name; the defaults
    and None if no study has a readable config.toml. Studies whose settings differ from it
    are noted."""
    chosen, chosen_name = None, None
    for path in _study_folders(inputs):
        found = _problem_or_none(path)
        if found is None:
            notes.append(f"the config.toml of {study_name(path)} could not be read: its settings "
                         "were not used")
            continue
        if chosen is None:
            chosen, chosen_name = found, study_name(path)
            continue
        mine, theirs = chosen.settings, found.settings
        same_limits = dataclasses.replace(theirs, seeds=mine.seeds, plausibility=mine.plausibility,
                                          constraint_limits=mine.constraint_limits)
        if same_limits.fingerprint() != mine.fingerprint():
            notes.append(f"study {study_name(path)} has other model, solver or terrain settings than "
                         f"{chosen_name}; everything here is computed with {chosen_name}'s")
        if (theirs.plausibility, theirs.constraint_limits) != (mine.plausibility, mine.constraint_limits):
            notes.append(f"study {study_name(path)} has other [plausibility] or [constraints] limits "
                         f"than {chosen_name}; every tuning here is judged by {chosen_name}'s")
    if chosen is None:
        return TuningProblem(), None
    notes.append(f"model, solver and terrain settings: those of study {chosen_name}")
    return chosen, chosen_name


def _judgement_notes(settings: EvaluationSettings, study: str | None, given: bool,
                     rescoring: bool) -> list[str]:
    """Which seeds judged the tunings and where the rules and limits come from: the
    settings given to compare_tunings (``given``), else those of ``study``'s config.toml, else
    the defaults."""
    if rescoring:
        whose = "the rescoring seeds"
    elif given:
        whose = "the seeds of the settings given"
    elif study:
        whose = f"the seeds of study {study}"
    else:
        whose = "the default seeds"
    default_rules = settings.plausibility == limits.PLAUSIBLE
    if given:
        rules = "the default plausibility rules" if default_rules else \
            "the plausibility rules of the settings given"
    elif study:
        rules = f"the [plausibility] rules of study {study}'s config.toml" + \
            (" (the default rules)" if default_rules else "")
    else:
        rules = "the default plausibility rules"
    notes = [f"plausibility judged on terrain seeds {format_seed_list(settings.seeds)} ({whose}), by "
             f"{rules}; the ride events are means per run over the same seeds"]
    if settings.speeds:
        notes.append(f"every seed ridden at {format_speeds(settings.speeds)} ([evaluation] speeds): scores "
                     f"and ride events are means over all {settings.rides_per_point} rides")
    if settings.terrains:
        notes.append(f"every seed ridden {settings.conditions_text} ([evaluation] terrains): scores are the "
                     f"weighted means of each terrain's means, ride events means over all "
                     f"{settings.rides_per_point} rides")
    if settings.constraint_limits.any:
        where = f"the [constraints] limits of study {study}'s config.toml" if study and not given \
            else "the constraint limits of the settings given"
        notes.append(f"active limits: {where} that a tuning sits on (within "
                     f"{100 * limits.ACTIVE_TOLERANCE:g} % of the bound) or beyond, on the same seeds")
    return notes


def compare_tunings(inputs, out_dir, rescore_seeds=None, fmu_path=None, workers=None, all_runs=False,
                    problem: TuningProblem | None = None, progress: bool | None = None) -> CompareResult:
    """Compare the tunings of ``inputs``: the result that reports/comparison.py writes as
    comparison.csv/.md/.png, comparison_telemetry.png and, when two or more inputs are study
    directories, their runs' data profiles (``CompareResult.profiles``).

    ``problem`` gives the model, solver, terrain and limits; by default the first study
    input's (its config.toml), else TuningProblem(). Every tuning gets its rider summary (sag
    and static tire compression from the FMU's static equilibrium, damping ratios) and is
    evaluated once on the judging seeds (``rescore_seeds`` when given, else the problem's):
    the means per run of its ride events, whether it is plausible by the problem's
    plausibility rules (with the reasons when not) and, when the problem has [constraints]
    limits, the limits it sits on or beyond (``active_limits``). With ``rescore_seeds`` (e.g.
    ``range(101, 121)``) the same evaluation gives its scores there: ground following, ride
    comfort, penalty, the score for its own weighting and, where the saved score is of the
    same problem but for its seeds, the change (``saved_on`` and ``rescored_on`` say what
    each was computed on). Each tuning is also traced, every TRACE_INTERVAL, on the first
    TELEMETRY_SEEDS judging seeds for its telemetry (``CompareResult.telemetry``). Points are
    scored in guarded worker processes (``workers``: default one per core, at most one per
    tuning); terrain tables go to ``out_dir/terrain``. ``progress``: None to show the scoring
    rides done as fits the terminal (study/progress.py), False for none."""
    from ..sim import tasks     # here, not above: the reports import this module without fmpy
    tunings, origins = tunings_and_origins(inputs, all_runs)
    inputs = [inputs] if isinstance(inputs, (str, os.PathLike)) else list(inputs)
    saved_problems = {origin: _saved_problem(origin) for origin in dict.fromkeys(origins)}
    notes: list[str] = []
    given, study = problem is not None, None
    if problem is None:
        problem, study = _problem_for(inputs, notes)
    settings = problem.settings
    if rescore_seeds is not None:
        rescore_seeds = tuple(int(s) for s in rescore_seeds)
        if not rescore_seeds:
            raise ValueError("rescore_seeds is empty: give the terrain seeds to rescore on, e.g. 101-120")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    # One evaluation per tuning on the judging seeds serves the plausibility and the rescoring.
    scoring = dataclasses.replace(settings, seeds=rescore_seeds or settings.seeds)
    traced_seeds = (rescore_seeds or settings.seeds[:1])[:TELEMETRY_SEEDS]
    points = [tunings.loc[i, list(design.NAMES)].to_numpy(dtype=float) for i in tunings.index]
    workers = max(1, min(len(points), workers or os.cpu_count() or 1))

    with tasks.make_pool(scoring, out_dir / "terrain", fmu_path, workers) as pool, \
            Progress(len(points) * scoring.rides_per_point, "ride", "compare", enabled=progress) as rides_done:
        static_futures = [pool.submit(tasks.static_in_worker, x) for x in points]
        trace_futures = [pool.submit(tasks.traces_in_worker, x, traced_seeds, TRACE_INTERVAL) for x in points]
        judged = tasks.evaluate_points(pool, points, rides_done.count, scoring.rides_per_point)
        statics = [tasks.result_or(future, lambda lost: None) for future in static_futures]
        sags = [limits.sag_percent(s) if s is not None else math.nan for s in statics]
        telemetries = _tuning_telemetry(list(tunings["label"]), points, sags, trace_futures,
                                        scoring.model)

    m1 = settings.model.m1
    table = tunings.copy()
    summaries = []
    for x, static in zip(points, statics):
        zetas = {f"zeta_{k[2:]}": v for k, v in design.damping_ratios(x, m1).items()} \
            if x[0] > 0 else {f"zeta_{k[2:]}": math.nan for k in design.DAMPING_NAMES}
        if static is not None:
            summaries.append({**rider.static_summary(x, static, m1), **zetas})
        else:
            summaries.append({"sag_percent": math.nan, "tire_compression_percent": math.nan, **zetas})
    for summary, point in zip(summaries, judged):
        summary.update({name: getattr(point.facts, name) for name in EVENT_COLUMNS})
    for column in RIDER_COLUMNS:
        table[column] = [s[column] for s in summaries]
    table["plausible"] = [bool(point.plausible) for point in judged]
    table["implausible_reasons"] = [point.implausible_reasons for point in judged]
    if scoring.constraint_limits.any:
        judge = dataclasses.replace(problem, settings=scoring)
        table[ACTIVE_LIMITS_COLUMN] = [judge.active_limits(x, point.facts) for x, point in zip(points, judged)]
    saved_of_row = [saved_problems[origin] for origin in origins]
    table["saved_on"] = [_saved_on(p, origin) for p, origin in zip(saved_of_row, origins)]
    keys = [_score_key(p) for p in saved_of_row]
    rescore_key = _score_key(problem, scoring.seeds)
    comparable = [_score_key(p, scoring.seeds) == rescore_key and p is not None for p in saved_of_row]

    if rescore_seeds is not None:
        whose = "the config given" if given else f"study {study}" if study else "the default problem"
        table["rescored_on"] = f"{problem_text(scoring)} ({whose})"
        rows = []
        for (_, tuning), point, like in zip(tunings.iterrows(), judged, comparable):
            weighted = not (pd.isna(tuning["w_gf"]) or pd.isna(tuning["w_rc"]))
            score = point.score((tuning["w_gf"], tuning["w_rc"])) if weighted else math.nan
            saved = tuning["saved_score"]
            change = score - saved if like and weighted and pd.notna(saved) and math.isfinite(saved) \
                and math.isfinite(score) else math.nan
            rows.append({
                "rescored_ground_following": point.ground_following,
                "rescored_ride_comfort": point.ride_comfort,
                "rescored_penalty": point.penalty, "rescored_score": score, "score_change": change,
                "score_change_percent": 100.0 * change / saved if pd.notna(change) and saved != 0
                else math.nan,
                "rescored_failed": bool(point.failed), "rescored_reason": point.reason,
            })
        for column in RESCORE_COLUMNS:
            table[column] = [r[column] for r in rows]

    notes += _provenance_notes(table, keys, comparable, rescore_seeds is not None)
    notes += _study_notes(inputs, settings, rescore_seeds)
    notes += _judgement_notes(scoring, study, given, rescore_seeds is not None)
    failed = [f"{label} ({point.reason})" for label, point in zip(table["label"], judged)
              if point.failed and not point.reason.startswith("unphysical")]
    if failed:
        notes.append(f"the evaluation on terrain seeds {format_seed_list(scoring.seeds)} failed for: "
                     + "; ".join(failed))
    if any(s is None for s in statics):
        lost = [label for label, s in zip(table["label"], statics) if s is None]
        notes.append("no static equilibrium (unphysical design or a failed FMU call) for: " + ", ".join(lost))
    untraced = [label for label in table["label"] if label not in telemetries]
    if untraced:
        notes.append(f"no telemetry (unphysical design, or every run failed on seeds "
                     f"{format_seed_list(traced_seeds)}) for: " + ", ".join(untraced))
    ridden = sorted({seed for p in saved_problems.values() if p is not None for seed in p.settings.seeds})
    return CompareResult(table, [], out_dir, rescore_seeds, scoring, notes, telemetries, traced_seeds,
                         inputs=inputs, ridden_seeds=tuple(ridden))
