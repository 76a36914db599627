"""The figures of a study's report, from its files alone: the convergence of every optimizer
for each weighting, the final best scores, the GF-RC trade-off, the data profiles, and each
weighting's best design's ride figures (run_figures.py) and telemetry sheet
(telemetry_sheet.py) from the traces the study recorded in traces/."""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

from .. import design, limits
from ..analysis import failed_ride, telemetry
from ..analysis.failed_ride import RideFailure
from ..physics import implied_k1
from ..study.results import best_tag, read_best_static
from . import run_figures, style
from .drawing import INLINE
from .telemetry_sheet import write_sheet
from .formatting import display_name, weighting_label, weighting_text
from .statistics import quantile
from ..study.reading import StudyResults, cell_runs
from .tables import TABLE2_PARAMETER_COLUMNS, Table1


def best_so_far(evaluations: pd.DataFrame, run_id: str) -> pd.Series:
    """Best score so far at each call 1..last call of a run (index: call)."""
    run = evaluations[evaluations["run_id"] == run_id].sort_values("call")
    series = run.set_index("call")["score"].astype(float).cummin()
    return series.reindex(range(1, int(series.index.max()) + 1)).ffill()


def convergence_histories(study: StudyResults, weighting) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per optimizer, (calls, best-so-far) of its run, or the median over its trials at each
    call. A trial shorter than the longest (a run still in progress) keeps its last best score
    from its last call on, so that the curve ends at the median Table 1 reports."""
    histories = {}
    for o in study.optimizers:
        runs = cell_runs(study.bests, o, weighting)
        if runs.empty:
            continue
        curves = [best_so_far(study.evaluations, run_id) for run_id in runs["run_id"]]
        calls = np.arange(1, max(int(c.index.max()) for c in curves) + 1)
        stacked = np.vstack([c.reindex(calls).ffill().to_numpy(dtype=float) for c in curves])
        if len(curves) == 1:
            histories[display_name(o)] = (calls, stacked[0])
        else:
            median = np.array([quantile(column, 0.5) for column in stacked.T])
            histories[f"{display_name(o)} (median of {len(curves)} trials)"] = (calls, median)
    return histories


def convergence_figures(study: StudyResults, out: Path, drawer=INLINE) -> list[tuple[str, Path]]:
    """convergence_w{w_gf}-{w_rc}.png of each weighting, with the weighting's text; each
    weighting's curves are computed here, the figure drawn by ``drawer`` (reports/drawing.py)."""
    figures = []
    for w in study.weightings:
        path = out / f"convergence_{weighting_label(*w)}.png"
        title = f"{study.name}: convergence, weights [GF, RC] = {weighting_text(*w)}"
        drawer.submit(plot_convergence, convergence_histories(study, w), path, title)
        figures.append((weighting_text(*w), path))
    return figures


def final_scores_figure(study: StudyResults, t1: Table1, out: Path, drawer=INLINE) -> Path:
    """final_scores.png: Table 1's score of every optimizer for every weighting."""
    final = t1.frame.set_index("optimizer")[[f"{weighting_label(*w)}_score" for w in study.weightings]]
    final.index = [display_name(o) for o in final.index]
    final.columns = [weighting_text(*w) for w in study.weightings]
    path = out / "final_scores.png"
    drawer.submit(plot_final_scores, final, path,
                  f"{study.name}: best score per optimizer" + (" (median over trials)" if t1.trials else ""))
    return path


def trace_figures(study: StudyResults, best: pd.DataFrame, out: Path,
                  notes: list[str], drawer=INLINE) -> list[tuple[str, list[Path]]]:
    """The ride figures and the telemetry sheet of each weighting's best design (a row of
    Table 2) from the traces the study recorded, with what they show; what could not be drawn
    is added to notes. The sheets go to <study>/telemetry/best_w<w_gf>-<w_rc>/. Each trace is
    read once, here; its figures and the sheet are drawn by ``drawer``."""
    constants = dataclasses.asdict(study.problem.settings.model)
    traces_dir = study.directory / "traces"
    figures = []
    for _, row in best.iterrows():
        if math.isinf(row["score"]):
            continue
        weights, text = (row["w_gf"], row["w_rc"]), row["weighting"]
        tag = best_tag(weights)
        files = sorted(traces_dir.glob(f"{tag}_seed*.csv")) if traces_dir.is_dir() else []
        if not files:
            notes.append(f"no trace of the best {text} design in traces/ ({tag}_seed<N>.csv; the "
                         "study writes them when it finishes): its ride figures are skipped")
            continue
        x = [row[col] for col in TABLE2_PARAMETER_COLUMNS]
        params = {**constants, **design.to_fmu_parameters(x)}
        traces = {path: _read_trace(path, row, params, constants, notes) for path in files}
        failures = {path: _trace_failure(study, path, trace) for path, trace in traces.items() if trace is not None}
        notes += [f"{path.name}: {' '.join(failure.note().split())}; its figures say FAILED and show no "
                  "statistic of it" for path, failure in failures.items() if failure is not None]
        for path, trace in traces.items():
            if trace is not None:
                figures.append(_best_design_figures(path, trace, row, tag, params, out, drawer, failures[path]))
        drawn = [t for t in traces.values() if t is not None and len(t) > 1]
        if drawn:
            failure = next((f for f in failures.values() if f is not None), None)
            _telemetry_sheet(study, drawn, x, weights, files, tag, drawer, failure)
    return figures


def _read_trace(path: Path, row: pd.Series, params: dict, constants: dict, notes: list[str]) -> pd.DataFrame | None:
    """A best's trace, checked to be of that design (its implied spring rate); None if unreadable."""
    try:
        trace = pd.read_csv(path)
    except (OSError, ValueError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
        notes.append(f"{path.name}: no figures ({error})")
        return None
    if "x1" in trace and "k1_mod" in trace:
        k1 = implied_k1(trace, constants["ramp_rate"])
        if not math.isclose(k1, params["k1"], rel_tol=1e-3):
            notes.append(f"{path.name}: the trace's spring rate ({k1 / 1000:.4g} kN/m) is not "
                         f"the best {row['weighting']} design's ({params['k1'] / 1000:.4g} kN/m); the "
                         "trace is of another design (written before the current best?)")
    return trace


def _trace_seed(path: Path) -> str:
    """The seed of a best's trace file, best_w<w_gf>-<w_rc>_seed<N>.csv."""
    return path.stem.rsplit("_seed", 1)[-1]


def _trace_failure(study: StudyResults, path: Path, trace: pd.DataFrame) -> RideFailure | None:
    """The failure of a best's traced ride, seen from its trace ending before the study's ride
    length (the study records no reason beside a trace)."""
    seed = _trace_seed(path)
    return failed_ride.of_trace(trace, study.problem.settings.duration,
                                seed=int(seed) if seed.isdigit() else None)


def _best_design_figures(path: Path, trace: pd.DataFrame, row: pd.Series, tag: str, params: dict,
                         out: Path, drawer=INLINE, failure: RideFailure | None = None) -> tuple[str, list[Path]]:
    text, seed = row["weighting"], _trace_seed(path)
    title = f"Best {text} ({display_name(row['optimizer'])}, {row['run_id']}), seed {seed}"
    return f"{text}, seed {seed}", run_figures.plot_run(trace, params, out, f"{tag}_seed{seed}", title,
                                                        drawer=drawer, failure=failure)


def _telemetry_sheet(study: StudyResults, traces: list[pd.DataFrame], x, weights, files, tag: str,
                     drawer=INLINE, failure: RideFailure | None = None) -> Path:
    """The telemetry sheet of a best over its traces, with the sag the study recorded beside
    them, into <study>/telemetry/<tag>/ (the folder returned); failure, that of a traced ride
    that stopped early, is shown instead of the statistics."""
    static = read_best_static(study.directory / "traces", weights)
    seeds = ", ".join(_trace_seed(path) for path in files)
    directory = study.directory / "telemetry" / tag
    drawer.submit(telemetry_sheet, traces, list(x), study.problem.settings.model,
                  f"{study.name} {tag}, seed {seeds}", limits.sag_percent(static) if static else None,
                  directory, failure)
    return directory


def telemetry_sheet(traces: list[pd.DataFrame], x, model, label: str, sag_percent: float | None,
                    directory: Path, failure: RideFailure | None = None) -> list[Path]:
    """A design's telemetry over its traces: its tables and sheet (telemetry.csv,
    telemetry_summary.csv, telemetry.png) in directory."""
    sheet = telemetry.analyse(traces, x, model, label, sag_percent=sag_percent, failure=failure)
    return write_sheet(sheet, directory)


def pareto_figure(study: StudyResults, front: pd.DataFrame, t2: pd.DataFrame, path: Path,
                  drawer=INLINE) -> Path:
    """pareto.png: every evaluated point, the plausible front and each weighting's best."""
    from .pareto import distinct_points
    bests = t2[np.isfinite(t2["score"].astype(float))].assign(
        label=lambda t: t["weighting"] + " " + t["optimizer"].map(display_name))
    columns = ["ground_following", "ride_comfort", "plausible", "penalty"]
    points = distinct_points(study.evaluations)
    drawer.submit(plot_pareto, points[[c for c in columns if c in points]], front, bests, path,
                  f"{study.name}: ground following against ride comfort")
    return path


def profile_styles(profiles: pd.DataFrame) -> dict[str, dict]:
    """Per label of the profiles (which have the columns label and optimizer), the colour and
    line style of its curve: one colour per optimizer, those of the convergence and
    final-score figures (the palette of reports/style.py in the optimizers' order), and,
    when labels add something to the optimizer's name ("CMA (tuned)"), one line style per
    such addition."""
    from ..study.reading import ordered_optimizers
    pairs = list(dict.fromkeys(zip(profiles["label"], profiles["optimizer"].astype(str))))
    colours = style.optimizer_colours(ordered_optimizers(o for _, o in pairs))
    suffixes = list(dict.fromkeys(label.removeprefix(display_name(o)) for label, o in pairs))
    dashes = ["-", "--", ":", "-."]
    return {label: {"color": colours[o], "ls": dashes[suffixes.index(label.removeprefix(display_name(o)))
                                                     % len(dashes)]}
            for label, o in pairs}


def data_profiles_figure(profiles: pd.DataFrame, path: Path, title: str,
                         styles: dict[str, dict] | None = None) -> Path:
    """The data profiles as a grid of panels: rows = tau (loosest first), columns =
    weightings; one step line per label, the fraction of its runs solved against objective
    calls, with the calls in simplex gradients (calls / (n + 1)) on the top axis."""
    from .profiles import N_PARAMETERS
    styles = styles or profile_styles(profiles)
    taus = sorted(dict.fromkeys(profiles["tau"]), reverse=True)
    weightings = list(dict.fromkeys(zip(profiles["w_gf"], profiles["w_rc"])))
    rows, columns = max(1, len(taus)), max(1, len(weightings))
    width = max(5.0, 4.2 * columns)
    fig = style.figure(width, 1.2 + 3.0 * rows)
    axes = np.atleast_2d(fig.subplots(rows, columns, squeeze=False, sharex=True, sharey=True))
    last = int(profiles["calls"].max()) if len(profiles) else 1
    per_gradient = N_PARAMETERS + 1
    for i, tau in enumerate(taus):
        for j, (w_gf, w_rc) in enumerate(weightings):
            ax = axes[i, j]
            panel = profiles[(profiles["tau"] == tau) & (profiles["w_gf"] == w_gf) & (profiles["w_rc"] == w_rc)]
            for label, curve in panel.groupby("label", sort=False):
                calls = np.concatenate([[0], curve["calls"].to_numpy(dtype=float)])
                fraction = np.concatenate([[0.0], curve["fraction"].to_numpy(dtype=float)])
                ax.plot(calls, fraction, drawstyle="steps-post", lw=1.5, label=label, **styles[label])
            runs = sorted(set(panel["runs"].astype(int)))
            ax.set_title(f"weights [GF, RC] = {weighting_text(w_gf, w_rc)}, tau = {tau:g}"
                         + (f" ({runs[0]} runs each)" if len(runs) == 1 else ""), fontsize="small")
            ax.set_xlim(0, last)
            ax.set_ylim(-0.03, 1.03)
            ax.grid(True, alpha=0.3)
            top = ax.secondary_xaxis("top", functions=(lambda c: c / per_gradient,
                                                       lambda a: a * per_gradient))
            top.tick_params(labelsize="x-small")
            if i == 0:
                top.set_xlabel(f"simplex gradients (calls / {per_gradient})", fontsize="small")
            if i == rows - 1:
                ax.set_xlabel("Objective calls")
            if j == 0:
                ax.set_ylabel("Fraction of runs solved")
    if not len(profiles):
        axes[0, 0].text(0.5, 0.5, "no data profile", transform=axes[0, 0].transAxes, ha="center")
    handles = [Line2D([], [], lw=1.5, label=label, **style) for label, style in styles.items()]
    if handles:
        longest = max(len(h.get_label()) for h in handles)
        fits = max(1, int(width * 10 // (longest + 6)))      # about 10 small characters an inch
        fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), fits, 7),
                   fontsize="small")
    fig.suptitle(title)
    return style.save(fig, path)


def data_profiles_figure_of_study(study: StudyResults, profiles: pd.DataFrame, out: Path,
                                  drawer=INLINE) -> Path:
    """data_profiles.png of a study."""
    path = out / "data_profiles.png"
    drawer.submit(data_profiles_figure, profiles, path,
                  f"{study.name}: data profiles, fraction of trials within tau of the best score found")
    return path


# --------------------------------------------------------------------------- drawing

def _spans_decades(values: np.ndarray, decades: float) -> bool:
    finite = values[np.isfinite(values)]
    if finite.size == 0 or (finite <= 0).any():
        return False
    return math.log10(finite.max() / finite.min()) > decades


def plot_convergence(histories: Mapping[str, tuple[Sequence[int], Sequence[float]]],
                     path: str | Path, title: str | None = None) -> Path:
    """Write :func:`convergence_figure` as a PNG."""
    return style.save(convergence_figure(histories, title), path)


def shared_tail_start(a: tuple[Sequence[int], Sequence[float]], b: tuple[Sequence[int], Sequence[float]]
                      ) -> int | None:
    """The call from which two best-so-far curves (calls, best) coincide (to IDENTICAL_TOLERANCE,
    both finite) on every call they share up to the last one; None if they differ there.

    A best-so-far curve only falls, so curves that meet stay together only while neither
    improves: a shared tail is one run that reached the other's best and found nothing better,
    and it hides the later curve behind the earlier. A coincidence that ends before the last
    call (every run starts from the same start point's score) hides nothing for long."""
    calls_a, best_a = np.asarray(a[0], dtype=float), np.asarray(a[1], dtype=float)
    calls_b, best_b = np.asarray(b[0], dtype=float), np.asarray(b[1], dtype=float)
    common, in_a, in_b = np.intersect1d(calls_a, calls_b, return_indices=True)
    same = np.isfinite(best_a[in_a]) & np.isclose(best_a[in_a], best_b[in_b], rtol=style.IDENTICAL_TOLERANCE,
                                                  atol=0.0)
    if not common.size or not same[-1]:
        return None
    differ = np.flatnonzero(~same)
    return int(common[differ[-1] + 1] if differ.size else common[0])


def shared_tails(histories: Mapping[str, tuple[Sequence[int], Sequence[float]]]) -> dict[str, tuple[str, int]]:
    """For each curve whose tail coincides with that of a curve before it in the mapping, the
    earlier curve and the call from which they coincide (the longest such tail; ties: the
    earliest curve). Curves named in the mapping's order are drawn in that order."""
    names = list(histories)
    tails = {}
    for i, later in enumerate(names):
        starts = [(start, earlier) for earlier in names[:i]
                  if (start := shared_tail_start(histories[earlier], histories[later])) is not None]
        if starts:
            start, earlier = min(starts, key=lambda pair: pair[0])
            tails[later] = (earlier, start)
    return tails


def convergence_figure(histories: Mapping[str, tuple[Sequence[int], Sequence[float]]],
                       title: str | None = None):
    """Best-so-far score against objective calls, one step line per optimizer.

    ``histories`` maps an optimizer name to ``(calls, best_so_far)``. Infinite scores (no
    stable design found yet) are not drawn; a dot marks each optimizer's first finite
    score and the legend gives its final one. The score axis is logarithmic when the
    finite scores are all positive and span more than a decade. Curves that are the same
    are one line named after them all ("PSO = Firefly"); a curve whose tail coincides with an
    earlier one's is dashed over it, and a note at the call where they meet names both
    ("PSO = Firefly from call 17"), so that neither hides the other.
    """
    names = list(histories)
    colours = style.optimizer_colours(names)
    fig = style.figure(10.0, 4.5)
    ax = fig.subplots()

    for name in names:
        calls, best = histories[name]
        if np.asarray(calls).shape != np.asarray(best).shape:
            raise ValueError(f"{name}: calls and best_so_far differ in length "
                             f"({np.asarray(calls).size} vs {np.asarray(best).size})")
    # Optimizers whose curves are the same would hide each other: one line, one entry
    # naming them all ("PSO = Firefly").
    groups = style.identical_groups({n: np.concatenate([np.asarray(histories[n][0], dtype=float),
                                                        np.asarray(histories[n][1], dtype=float)])
                                     for n in names})
    labels = {group[0]: " = ".join(group) for group in groups}
    tails = shared_tails({name: histories[name] for name in labels})
    every = []
    handles = []
    for name, label_name in labels.items():
        calls, best = histories[name]
        calls = np.asarray(calls, dtype=float)
        best = np.asarray(best, dtype=float)
        shown = np.where(np.isfinite(best), best, np.nan)
        finite = np.isfinite(shown)
        every.append(best[np.isfinite(best)])
        if finite.any():
            # Dashed over the curve it ends on, drawn after it: both colours show on the tail.
            ls = (0, (4, 3)) if name in tails else "-"
            line, = ax.plot(calls, shown, drawstyle="steps-post", color=colours[name], lw=1.5, ls=ls,
                            zorder=2 + (name in tails), gid=label_name)
            first = np.flatnonzero(finite)[0]
            ax.plot(calls[first], shown[first], "o", ms=3.5, color=colours[name])
            last = np.flatnonzero(finite)[-1]
            label = f"{label_name} (best {shown[last]:.4g})"
            if len(label_name.split(" = ")) > 1:
                label += ", identical curves"
            if name in tails:
                earlier, start = tails[name]
                label += f", = {labels[earlier]} from call {start}"
                _note_shared_tail(ax, f"{labels[earlier]} = {label_name} from call {start}",
                                  start, shown[np.searchsorted(calls, start)])
            handles.append(Line2D([], [], color=line.get_color(), lw=1.5, ls=ls, label=label))
        else:
            handles.append(Line2D([], [], color=colours[name], lw=1.5, ls=":",
                                  label=f"{label_name} (no stable design)"))

    values = np.concatenate(every) if every else np.array([])
    if _spans_decades(values, 1.0):
        ax.set_yscale("log")
    ax.set_xlabel("Objective calls")
    ax.set_ylabel("Best score so far [-]")
    ax.grid(True, which="major", alpha=0.35)
    ax.grid(True, which="minor", alpha=0.12)
    if handles:
        # Outside the axes, right of them: it hides no curve's end.
        fig.legend(handles=handles, loc="outside right center", fontsize="small")   # clear of the title
    if not values.size:
        ax.text(0.5, 0.5, "no finite score", transform=ax.transAxes, ha="center", va="center",
                color="0.4")
    style.title(fig, title, "Convergence: best score against objective calls")
    return fig


def _note_shared_tail(ax, text: str, call: float, score: float) -> None:
    """Mark where a curve joins another's tail: a tick at the meeting point and the note above it."""
    ax.plot([call], [score], marker="|", ms=12, mew=1.5, color="0.2", zorder=4)
    ax.annotate(text, xy=(call, score), xytext=(3, 8), textcoords="offset points", ha="left",
                va="bottom", fontsize="x-small", color="0.2", gid="shared_tail_note",
                bbox=dict(facecolor="white", edgecolor="none", alpha=0.8, pad=1))


def plot_final_scores(table: pd.DataFrame, path: str | Path, title: str | None = None) -> Path:
    """Write :func:`final_scores_drawing` as a PNG."""
    return style.save(final_scores_drawing(table, title), path)


def final_scores_drawing(table: pd.DataFrame, title: str | None = None):
    """Final best score per optimizer, one panel per weighting (their scales differ).

    ``table`` is indexed by optimizer with one column per weighting label. An infinite
    score is drawn as a hatched full-height bar labelled "unstable", a missing one (NaN)
    is labelled "n/a", and the best optimizer of each weighting is outlined. A panel's
    score axis is logarithmic when its finite scores span more than two decades.
    """
    names = [str(n) for n in table.index]
    weightings = list(table.columns)
    colours = style.optimizer_colours(names)
    panels = max(1, len(weightings))
    fig = style.figure(max(4.5, 3.6 * panels), 4.6)
    axes = np.atleast_1d(fig.subplots(1, panels, squeeze=False)[0])
    x = np.arange(len(names))

    for ax, weighting in zip(axes, weightings):
        scores = pd.to_numeric(table[weighting], errors="coerce").to_numpy(dtype=float)
        finite = np.isfinite(scores)
        log = _spans_decades(scores, 2.0)
        if finite.any():
            top_value = float(scores[finite].max())
            low_value = float(scores[finite].min())
        else:
            top_value, low_value = 1.0, 1.0
        if log:
            ax.set_yscale("log")
            bottom, top = low_value / 4.0, top_value * 60.0
        else:
            bottom = min(0.0, low_value * 1.15)
            top = top_value * 1.45 if top_value > 0 else 1.0
            if top <= bottom:
                top = bottom + 1.0
        ax.set_ylim(bottom, top)

        best = int(np.nanargmin(np.where(finite, scores, np.nan))) if finite.any() else -1
        for i, (name, score) in enumerate(zip(names, scores)):
            if np.isfinite(score):
                base = bottom if log else 0.0
                ax.bar(i, score - base, bottom=base, color=colours[name], width=0.7,
                       edgecolor="black" if i == best else "none", lw=1.6 if i == best else 0)
                # Upright above its bar: neighbouring labels of alike scores never overlap.
                ax.annotate(f"{score:.4g}", xy=(i, score), xytext=(0, 3), textcoords="offset points",
                            ha="center", va="bottom", fontsize="x-small", rotation=90,
                            fontweight="bold" if i == best else "normal", gid="score_label")
            elif np.isnan(score):
                ax.text(i, 0.03, "n/a", transform=ax.get_xaxis_transform(), ha="center",
                        va="bottom", fontsize="x-small", color="0.4")
            else:
                ax.add_patch(Rectangle((i - 0.35, 0.0), 0.7, 1.0, transform=ax.get_xaxis_transform(),
                                       facecolor="none", edgecolor=colours[name], hatch="///",
                                       lw=1.0))
                ax.text(i, 0.5, "unstable", transform=ax.get_xaxis_transform(), rotation=90,
                        ha="center", va="center", fontsize="small", color="0.2",
                        bbox=dict(facecolor="white", edgecolor="none", alpha=0.85, pad=1.5))
        ax.set_xticks(x, names, rotation=45, ha="right")
        ax.set_xlim(-0.6, len(names) - 0.4)
        ax.set_title(f"weights [GF, RC] = {weighting}", fontsize="medium")
        ax.grid(True, axis="y", alpha=0.3)
        ax.set_axisbelow(True)
    if weightings:
        axes[0].set_ylabel("Final best score [-]")
    else:
        axes[0].text(0.5, 0.5, "no results", transform=axes[0].transAxes, ha="center")
    style.title(fig, title, "Final best score per optimizer")
    return fig


def plot_pareto(points: pd.DataFrame, front: pd.DataFrame, bests: pd.DataFrame, path: str | Path,
                title: str | None = None) -> Path:
    """Write :func:`pareto_drawing` as a PNG."""
    return style.save(pareto_drawing(points, front, bests, title), path)


def pareto_drawing(points: pd.DataFrame, front: pd.DataFrame, bests: pd.DataFrame,
                   title: str | None = None):
    """The trade-off between ground following and ride comfort: (a) every evaluated point,
    (b) the same zoomed on the front and the bests.

    ``points`` are every evaluated design (columns ``ground_following, ride_comfort,
    plausible, penalty``): plausible ones light blue (hollow when a constraint penalizes
    them), implausible ones grey. ``front`` (the same columns) is the non-dominated plausible
    set, joined in order of ground following; its penalized points are hollow. ``bests``
    (``ground_following, ride_comfort, plausible, label``) are each weighting's best, marked
    with a star, hollow when implausible; bests at the same point share one label. An axis
    of panel (a) is logarithmic when its values span more than a decade."""
    fig = style.figure(12.0, 5.0)
    overview, zoom = fig.subplots(1, 2)
    for ax in (overview, zoom):
        _draw_points(ax, points)
        if len(front):
            _draw_front(ax, front)
        _draw_bests(ax, bests)
        ax.set_xlabel("Ground following GF [-] (mean normalized tire gap; lower is better)")
        ax.grid(True, which="major", alpha=0.35)
    gf, rc = points["ground_following"].to_numpy(float), points["ride_comfort"].to_numpy(float)
    for values, axis, set_scale in ((gf, overview.xaxis, overview.set_xscale),
                                    (rc, overview.yaxis, overview.set_yscale)):
        if _spans_decades(values, 1.0):
            set_scale("log")
            _log_ticks(axis, values)
    _zoom_on(zoom, pd.concat([front[["ground_following", "ride_comfort"]],
                              bests[["ground_following", "ride_comfort"]]]))
    overview.set_ylabel("Ride comfort RC [m/s^2] (RMS frame acceleration; lower is better)")
    overview.set_title("(a) every evaluated point", fontsize="medium")
    zoom.set_title("(b) the front and the bests", fontsize="medium")
    overview.legend(loc="upper left", fontsize="small")
    style.title(fig, title, "Trade-off between ground following and ride comfort")
    return fig


def _log_ticks(axis, values: np.ndarray) -> None:
    """Label a logarithmic axis at 1, 2 and 5 times the powers of ten (over at most three
    decades; beyond, at the powers alone) in plain numbers (0.02, not 2x10^-2), its minor
    ticks unlabelled, so that no two labels crowd."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
    finite = values[np.isfinite(values) & (values > 0)]
    subs = (1.0, 2.0, 5.0) if math.log10(finite.max() / finite.min()) <= 3.0 else (1.0,)
    axis.set_major_locator(LogLocator(base=10.0, subs=subs))
    axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    axis.set_minor_formatter(NullFormatter())


def _draw_points(ax, points: pd.DataFrame) -> None:
    plausible = points["plausible"].astype(bool).to_numpy()
    penalized = points["penalty"].to_numpy(float) > 0
    gf, rc = points["ground_following"].to_numpy(float), points["ride_comfort"].to_numpy(float)
    groups = ((~plausible, dict(color=style.AIR), "implausible point"),
              (plausible & ~penalized, dict(color=style.X1_LIGHT), "plausible point"),
              (plausible & penalized, dict(facecolors="none", edgecolors=style.X1_LIGHT, linewidths=0.6),
               "plausible point that violates a constraint (penalty > 0)"))
    for (mask, look, label), zorder in zip(groups, (1, 2, 2)):
        if mask.any():
            ax.scatter(gf[mask], rc[mask], s=6, label=label, zorder=zorder, **look)


def _draw_bests(ax, bests: pd.DataFrame) -> None:
    groups = bests.groupby(["ground_following", "ride_comfort", "plausible"], sort=False)
    for i, ((x, y, ok), group) in enumerate(groups):
        ax.plot(x, y, "*", ms=13, zorder=4, markerfacecolor=style.FRAME if ok else "white",
                markeredgecolor=style.FRAME if ok else "0.35")
        # Alternate above and below: neighbouring bests are often close.
        ax.annotate(", ".join(group["label"]) + ("" if ok else " (implausible)"), (x, y),
                    xytext=(6, 6 if i % 2 == 0 else -14), textcoords="offset points", fontsize="small")


def _zoom_on(ax, shown: pd.DataFrame) -> None:
    """Limits around the shown points, a fifth of their span (or 5 %) beyond each side, not
    below 0 (neither objective can be negative)."""
    for column, set_limits in (("ground_following", ax.set_xlim), ("ride_comfort", ax.set_ylim)):
        values = shown[column].to_numpy(float)
        values = values[np.isfinite(values)]
        if values.size:
            low, high = values.min(), values.max()
            margin = max(0.2 * (high - low), 0.05 * abs(high) or 1e-9)
            set_limits(max(low - margin, 0.0), high + margin)


def _draw_front(ax, front: pd.DataFrame) -> None:
    penalized = front["penalty"].to_numpy(float) > 0
    # A design evaluated twice is one point of the front, not two.
    distinct = len(front[["ground_following", "ride_comfort"]].drop_duplicates())
    ax.plot(front["ground_following"], front["ride_comfort"], "-", lw=1.2, color=style.X2, zorder=3,
            label=f"trade-off front ({distinct} point{'s' if distinct != 1 else ''})")
    ax.plot(front["ground_following"][~penalized], front["ride_comfort"][~penalized], "o", ms=3.5,
            color=style.X2, zorder=3)
    if penalized.any():
        ax.plot(front["ground_following"][penalized], front["ride_comfort"][penalized], "o", ms=4,
                markerfacecolor="white", markeredgecolor=style.X2, zorder=3,
                label="front point that violates a constraint (penalty > 0)")
