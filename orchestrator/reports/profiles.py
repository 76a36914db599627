"""Data profiles (Moré & Wild, "Benchmarking derivative-free optimization algorithms", SIAM J.
Optim. 20(1), 172-191, 2009) of the best score so far against objective calls, per weighting.

Definitions, as implemented here:

- A **problem** p is one run: one (weighting, trial) of an optimizer. A **solver** s is a
  *label*: in one study the optimizer's display name ("CMA"); across studies (``compare``)
  "<display name> (<preset>)", see :func:`study_labels`. Problems are grouped by weighting:
  a weighting's profiles are over the runs of that weighting only.
- **f0**, per weighting, is the score of the start point: call 1 of a run is the start
  point x0 (for all seven optimizers but CMA-ES without the mean's evaluation, which begins
  with a sample), so f0 is the score of the call-1 rows at the design most runs begin
  with. If those scores differ
  between the runs of a weighting, or is not finite in some, the smallest finite call-1
  score is used and a note says so; if none is finite the weighting is skipped (with a note).
- **f_L**, per weighting, is the lowest score that any run of that weighting reached, over
  every solver being compared (all the optimizers of a study; all the studies of a
  comparison).
- **Convergence test** with tolerance tau: a run has solved its problem at call t when
  ``f0 - best_so_far(t) >= (1 - tau) (f0 - f_L)``, i.e. it has achieved at least 1 - tau
  of the largest reduction anyone achieved. ``t_ps`` is the first such call (inf if the run
  never passes the test within the calls it made).
- **Data profile** of solver s: ``d_s(alpha)`` = the fraction of s's runs of the weighting
  with ``t_ps <= alpha (n_p + 1)``; alpha counts "simplex gradients", calls / (n + 1), with
  n = 8 design parameters (9 calls per simplex gradient). The profiles are tabulated at
  every call 1, 2, ... up to the longest run, with alpha beside the calls
  (``simplex_gradients``); the figure plots them against calls with alpha on a secondary
  axis.
- tau = 1e-1 and 1e-3 (:data:`TAUS`).

A curve that is higher earlier is better; its value at the last call is the fraction of the
runs that came within tau of the best anyone found. A run still in progress counts as not
solved after its last call. If no run of a weighting improved on the start point
(f_L = f0), every run whose call 1 reached f0 counts as solved at call 1 (and a note says
so).

Everything here is a pure function of an evaluations frame (the cleaned
``StudyResults.evaluations``, with the columns run_id, optimizer, w_gf, w_rc, trial, call,
score) to which :func:`labelled` adds the ``label`` column.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from .. import design
from ..problem import numbered_repeats
from .formatting import display_name, weighting_text
from ..study.reading import StudyResults, ordered_optimizers, weightings_of

TAUS = (1e-1, 1e-3)
N_PARAMETERS = len(design.NAMES)            # n = 8: one simplex gradient is n + 1 = 9 calls
DEFAULT_PRESET = "paper"                    # the preset of a study whose config.toml names none

PROFILE_COLUMNS = ["weighting", "w_gf", "w_rc", "label", "optimizer", "tau", "calls", "simplex_gradients",
                   "solved", "runs", "fraction", "f0", "f_L"]
SOLVE_COLUMNS = ["weighting", "w_gf", "w_rc", "label", "optimizer", "run_id", "trial", "tau",
                 "f0", "f_L", "last_call", "best_score", "t_ps", "t_ps_simplex_gradients"]
REFERENCE_COLUMNS = ["weighting", "w_gf", "w_rc", "f0", "f_L", "runs"]


# --------------------------------------------------------------------------- labels

def labelled(evaluations: pd.DataFrame, label=display_name) -> pd.DataFrame:
    """A copy of the evaluations with a ``label`` column: ``label(optimizer)`` (by default
    the optimizer's display name), or ``label`` itself when it is a string."""
    table = evaluations.copy()
    if isinstance(label, str):
        table["label"] = label
    else:
        table["label"] = [label(o) for o in table["optimizer"].astype(str)]
    return table


def hyperparameter_preset(config: dict) -> str:
    """The study's hyper-parameter preset, ``[optimizers] hyperparameters`` of its config.toml
    ("paper" or "tuned"); "paper" for a study saved before the key existed."""
    section = config.get("optimizers") if isinstance(config, dict) else None
    value = section.get("hyperparameters") if isinstance(section, dict) else None
    return value.strip() if isinstance(value, str) and value.strip() else DEFAULT_PRESET


def study_labels(presets: list[str], names: list[str]) -> list[str]:
    """The label suffix of each of several studies: its preset, or its name when another
    study has the same preset (then "#2", "#3" ... when names repeat as well)."""
    return numbered_repeats([name if presets.count(preset) > 1 else preset for preset, name in zip(presets, names)])


def _label_order(table: pd.DataFrame) -> list[str]:
    """The labels in the paper's order of their optimizers, then by first appearance."""
    first = table.drop_duplicates("label")[["label", "optimizer"]]
    rank = {o: i for i, o in enumerate(ordered_optimizers(first["optimizer"]))}
    return [label for _, label in sorted(
        ((rank[o], i), label) for i, (label, o) in enumerate(zip(first["label"], first["optimizer"])))]


# --------------------------------------------------------------------------- f0 and f_L

def reference_values(evaluations: pd.DataFrame, notes: list[str] | None = None) -> pd.DataFrame:
    """Per weighting: f0 (call 1's score; the smallest finite one when they differ), f_L (the
    lowest score of any run of that weighting, over every label) and the number of runs.
    A weighting whose call-1 scores are all infinite (or missing) is left out; ``notes``
    receives what was odd."""
    notes = notes if notes is not None else []
    rows = []
    for w_gf, w_rc in weightings_of(evaluations):
        runs = evaluations[(evaluations["w_gf"] == w_gf) & (evaluations["w_rc"] == w_rc)]
        text = weighting_text(w_gf, w_rc)
        keys = ["label", "run_id"] if "label" in runs.columns else ["run_id"]
        run_count = int(runs.drop_duplicates(keys).shape[0])
        first = _start_calls(runs[runs["call"] == 1].drop_duplicates(keys))
        starts = first["score"].to_numpy(dtype=float)
        finite = starts[np.isfinite(starts)]
        if not finite.size:
            notes.append(f"data profiles {text}: no run has a finite score at call 1 (the start "
                         "point), so f0 is unknown and the weighting is left out")
            continue
        f0 = float(finite.min())
        missing = run_count - len(runs[runs["call"] == 1].drop_duplicates(keys))
        if len(finite) < len(starts) or not np.allclose(finite, f0, rtol=1e-12, atol=0.0) or missing:
            odd = [f"call-1 scores range from {f0:.6g} to {float(starts.max()):.6g}"
                   if len(starts) else "no call-1 score"]
            if missing:
                odd.append(f"{missing} run(s) have no call 1")
            notes.append(f"data profiles {text}: the runs do not agree on the start point's score "
                         f"({'; '.join(odd)}; different start points or terrain seeds?): f0 is the "
                         f"smallest finite one, {f0:.6g}")
        f_l = float(runs["score"].astype(float).min())
        if not f_l < f0:
            notes.append(f"data profiles {text}: no run improved on the start point (f_L = f0 = "
                         f"{f0:.6g}): every run whose call 1 reached f0 counts as solved at call 1")
        rows.append({"weighting": text, "w_gf": w_gf, "w_rc": w_rc, "f0": f0, "f_L": f_l,
                     "runs": run_count})
    return pd.DataFrame(rows, columns=REFERENCE_COLUMNS)


def _start_calls(first: pd.DataFrame) -> pd.DataFrame:
    """The call-1 rows at the start point: the design most runs begin with. A run that begins
    elsewhere (CMA-ES without the mean's evaluation begins with a sample) says nothing of f0."""
    if not set(design.NAMES) <= set(first.columns) or first.empty:
        return first
    designs = first[list(design.NAMES)].apply(tuple, axis=1)
    return first[designs == designs.value_counts().index[0]]


# --------------------------------------------------------------------------- t_ps

def first_solved_call(calls, scores, f0: float, f_l: float, tau: float) -> float:
    """The first call at which ``f0 - best_so_far >= (1 - tau) (f0 - f_L)``; inf if none.
    ``calls`` and ``scores`` are one run's, in any order."""
    calls = np.asarray(calls, dtype=float)
    scores = np.asarray(scores, dtype=float)
    order = np.argsort(calls, kind="stable")
    best = np.minimum.accumulate(np.where(np.isnan(scores[order]), math.inf, scores[order]))
    passed = np.flatnonzero(f0 - best >= (1.0 - tau) * (f0 - f_l))
    return float(calls[order][passed[0]]) if passed.size else math.inf


def solve_calls(evaluations: pd.DataFrame, taus=TAUS, notes: list[str] | None = None) -> pd.DataFrame:
    """t_ps of every run (one row per run and tau): the first call that passes the
    convergence test, inf if none, with the weighting's f0 and f_L. The evaluations need a
    ``label`` column (:func:`labelled`)."""
    if "label" not in evaluations.columns:
        raise ValueError("the evaluations need a 'label' column: see profiles.labelled")
    references = reference_values(evaluations, notes)
    rows = []
    for _, ref in references.iterrows():
        runs = evaluations[(evaluations["w_gf"] == ref["w_gf"]) & (evaluations["w_rc"] == ref["w_rc"])]
        for (label, run_id), run in runs.groupby(["label", "run_id"], sort=False):
            calls = run["call"].to_numpy(dtype=float)
            scores = run["score"].to_numpy(dtype=float)
            for tau in taus:
                t = first_solved_call(calls, scores, ref["f0"], ref["f_L"], tau)
                rows.append({"weighting": ref["weighting"], "w_gf": ref["w_gf"], "w_rc": ref["w_rc"],
                             "label": label, "optimizer": str(run["optimizer"].iloc[0]), "run_id": run_id,
                             "trial": int(run["trial"].iloc[0]), "tau": float(tau), "f0": ref["f0"],
                             "f_L": ref["f_L"], "last_call": int(calls.max()),
                             "best_score": float(np.nanmin(scores)) if np.isfinite(scores).any()
                             else math.inf,
                             "t_ps": t, "t_ps_simplex_gradients": t / (N_PARAMETERS + 1)})
    table = pd.DataFrame(rows, columns=SOLVE_COLUMNS)
    if table.empty:
        return table
    order = {label: i for i, label in enumerate(_label_order(evaluations))}
    weightings = {w: i for i, w in enumerate(weightings_of(table))}
    table["_w"] = [weightings[(a, b)] for a, b in zip(table["w_gf"], table["w_rc"])]
    table["_l"] = table["label"].map(order)
    table = table.sort_values(["_w", "tau", "_l", "trial", "run_id"], ascending=[True, False, True, True, True],
                              kind="stable")
    return table.drop(columns=["_w", "_l"]).reset_index(drop=True)


# --------------------------------------------------------------------------- d_s(alpha)

def data_profiles(solves: pd.DataFrame, max_calls: int | None = None) -> pd.DataFrame:
    """The data profiles of :func:`solve_calls`' t_ps, tidy: one row per weighting, label,
    tau and call 1 ... ``max_calls`` (default: the longest run), with ``fraction`` =
    d_s(calls / (n + 1)), the fraction of the label's runs of that weighting with
    t_ps <= calls (``solved`` of ``runs``)."""
    if solves.empty:
        return pd.DataFrame(columns=PROFILE_COLUMNS)
    last = int(max_calls if max_calls is not None else solves["last_call"].max())
    grid = np.arange(1, last + 1)
    frames = []
    for (weighting, label, tau), group in solves.groupby(["weighting", "label", "tau"], sort=False):
        t = np.sort(group["t_ps"].to_numpy(dtype=float))
        solved = np.searchsorted(t, grid, side="right")
        first = group.iloc[0]
        frames.append(pd.DataFrame({
            "weighting": weighting, "w_gf": first["w_gf"], "w_rc": first["w_rc"], "label": label,
            "optimizer": first["optimizer"], "tau": tau, "calls": grid,
            "simplex_gradients": grid / (N_PARAMETERS + 1),
            "solved": solved, "runs": len(t), "fraction": solved / len(t),
            "f0": first["f0"], "f_L": first["f_L"]}))
    return pd.concat(frames, ignore_index=True)[PROFILE_COLUMNS]


def profiles_of(evaluations: pd.DataFrame, taus=TAUS,
                notes: list[str] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(data profiles, t_ps per run) of labelled evaluations."""
    solves = solve_calls(evaluations, taus, notes)
    return data_profiles(solves), solves


def study_profiles(study: StudyResults, taus=TAUS,
                   notes: list[str] | None = None) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(data profiles, t_ps per run) of one study; the labels are the optimizers' display names."""
    return profiles_of(labelled(study.evaluations), taus, notes)


def pooled_evaluations(studies: list[StudyResults],
                       notes: list[str] | None = None) -> pd.DataFrame:
    """The evaluations of several studies in one frame, over the weightings they all have,
    labelled "<display name> (<preset>)", or "<display name> (<study name>)" for a study
    whose preset another of them shares (:func:`study_labels`); the column ``source`` holds
    the study's name."""
    notes = notes if notes is not None else []
    if not studies:
        return labelled(pd.DataFrame(columns=["run_id", "optimizer", "w_gf", "w_rc", "trial", "call", "score",
                                              "source"]))
    suffixes = study_labels([hyperparameter_preset(s.config) for s in studies], [s.name for s in studies])
    shared = set.intersection(*(set(weightings_of(s.evaluations)) for s in studies))
    every = set().union(*(set(weightings_of(s.evaluations)) for s in studies))
    if every - shared:
        notes.append("data profiles: only the weightings every study has are compared ("
                     + (", ".join(weighting_text(*w) for w in sorted(shared, key=lambda w: (-w[0], w[1])))
                        or "none") + "); left out: "
                     + ", ".join(weighting_text(*w) for w in sorted(every - shared, key=lambda w: (-w[0], w[1]))))
    frames = []
    for study, suffix in zip(studies, suffixes):
        ev = study.evaluations
        keep = [(float(a), float(b)) in shared for a, b in zip(ev["w_gf"], ev["w_rc"])]
        frames.append(labelled(ev[keep], lambda o, s=suffix: f"{display_name(o)} ({s})").assign(source=study.name))
    return pd.concat(frames, ignore_index=True)
