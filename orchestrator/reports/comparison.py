"""What `compare` writes and prints: comparison.csv, comparison.md, comparison.png, the
telemetry overlay comparison_telemetry.png and the data profiles comparison_profiles.csv/.png,
from a CompareResult (analysis/compare.py)."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from .. import design, limits
from ..analysis.compare import ACTIVE_LIMITS_COLUMN, EVENT_COLUMNS, CompareResult
from ..analysis.tunings import study_name
from ..study.reading import load_study
from . import profiles as data_profiles
from ..files import naming
from ..problem import format_seed_list
from . import style
from .figures import data_profiles_figure
from .formatting import markdown_table, weighting_text
from .tables import plausibility_text
from .telemetry_sheet import plot_telemetry_overlay


def write_comparison(result: CompareResult) -> None:
    """Every file of the comparison into result.out_dir (their paths appended to result.paths),
    with the data profiles of the studies compared when there are two or more."""
    result.profiles = comparison_profiles(result.inputs, result.notes)
    with naming(result.out_dir):    # pandas' and matplotlib's failed writes name no file
        _write_outputs(result)


def _write_outputs(result: CompareResult) -> None:
    out_dir = result.out_dir
    result.table.to_csv(out_dir / "comparison.csv", index=False)
    result.paths.append(out_dir / "comparison.csv")
    (out_dir / "comparison.md").write_text(_markdown(result), encoding="utf-8")
    result.paths.append(out_dir / "comparison.md")
    result.paths.append(plot_comparison(result, out_dir / "comparison.png"))
    if result.telemetry:
        title = f"Telemetry of the tunings compared, terrain seeds {format_seed_list(result.telemetry_seeds)}"
        result.paths.append(plot_telemetry_overlay(result.telemetry, out_dir / "comparison_telemetry.png",
                                                   title))
    if result.profiles is not None:
        result.profiles.to_csv(out_dir / "comparison_profiles.csv", index=False)
        result.paths.append(out_dir / "comparison_profiles.csv")
        studies = ", ".join(dict.fromkeys(result.profiles["source"])) if "source" in result.profiles else ""
        result.paths.append(data_profiles_figure(
            result.profiles, out_dir / "comparison_profiles.png",
            f"Data profiles of studies {studies}: fraction of runs within tau of the best score found"))


# --------------------------------------------------------------------------- output

def _num(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)) or pd.isna(value):
        return "n/a"
    if isinstance(value, (bool, np.bool_)):
        return "yes" if value else "no"
    value = float(value)
    if math.isinf(value):
        return "(unstable)" if value > 0 else "-inf"
    return f"{value:.{digits}g}"


def _weighting(row) -> str:
    if pd.isna(row["w_gf"]) or pd.isna(row["w_rc"]):
        return "n/a"
    return weighting_text(row["w_gf"], row["w_rc"])


TEXT_COLUMNS = ("Saved on", "Rescored on", "Plausible", "Active limits")    # left-aligned


def _score_rows(result: CompareResult):
    header = ["Tuning", "Weighting", "Saved score", "Saved on"]
    rescored = result.rescore_seeds is not None
    if rescored:
        header += ["GF (rescored)", "RC [m/s^2] (rescored)", "Penalty", "Rescored score", "Rescored on", "Change"]
    rows = []
    for _, row in result.table.iterrows():
        cells = [row["label"], _weighting(row), _num(row["saved_score"]), row["saved_on"]]
        if rescored:
            change = row["score_change"]
            change_text = "n/a" if pd.isna(change) else \
                f"{change:+.4g}" + ("" if pd.isna(row["score_change_percent"])
                                   else f" ({row['score_change_percent']:+.1f} %)")
            cells += [_num(row["rescored_ground_following"]), _num(row["rescored_ride_comfort"]),
                      _num(row["rescored_penalty"]), _num(row["rescored_score"]), row["rescored_on"], change_text]
        rows.append(cells)
    return header, rows


def _parameter_rows(result: CompareResult):
    header = ["Tuning"] + [f"{p.name} [{p.unit}]" for p in design.PARAMETERS]
    rows = [[row["label"]] + [_num(row[n], 6) for n in design.NAMES] for _, row in result.table.iterrows()]
    rows.append(["(paper's default)"] + [_num(v, 6) for v in design.DEFAULT])
    return header, rows


def _rider_rows(result: CompareResult, markdown: bool = False):
    header = ["Tuning", "Sag [% travel]", "Tire compression [%]", "zeta RH", "zeta RL", "zeta CL", "zeta CH",
              "Rim strikes", "Rim time [s]", "Bottom-outs", "Airborne [s]", "Plausible"]
    if result.constrained:
        header.append("Active limits")
    rows = []
    for _, row in result.table.iterrows():
        zetas = []
        for key in ("zeta_RH", "zeta_RL", "zeta_CL", "zeta_CH"):
            zeta = row[key]
            text = _num(zeta, 3)
            if pd.notna(zeta) and not 0.2 < zeta < 1.0:
                text += " !"
            zetas.append(text)
        cells = [row["label"], _num(row["sag_percent"], 3), _num(row["tire_compression_percent"], 3),
                 *zetas, *(_num(row[name], 3) for name in EVENT_COLUMNS),
                 plausibility_text(row, bold=markdown)]
        if result.constrained:
            cells.append(row[ACTIVE_LIMITS_COLUMN] or "none")
        rows.append(cells)
    return header, rows


def _explanations(result: CompareResult) -> list[str]:
    lines = ["Saved score: the score the study recorded for the tuning, on the study's terrain seeds "
             "(the seeds its optimizers minimized over), which *Saved on* names with the study's speeds "
             "or terrain mix."]
    if result.rescore_seeds is not None:
        lines.append(f"Rescored: the same tuning on terrain seeds {format_seed_list(result.rescore_seeds)} "
                     f"({freshness(result)}; mean over them). Change = rescored - saved, given only where "
                     "the two differ in their seeds alone: a tuning that was fitted to the study's seeds "
                     "rather than to rough ground in general gets markedly worse on fresh seeds. Some "
                     "change is expected from the terrain alone.")
    lines.append("Sag: static compression of the suspension under the frame mass, in % of the travel; "
                 "tire compression: static compression of the tire, in % of its unloaded height.")
    lines.append("zeta: damping ratio b / (2 sqrt(m1 k1)) of each damping coefficient; ! marks a ratio "
                 "outside the constraint 0.2 < zeta < 1 (penalized in the score).")
    seeds = format_seed_list(result.settings.seeds)
    lines.append(f"Rim strikes, rim time, bottom-outs, airborne: means per run over terrain seeds {seeds} "
                 "of the entries of the tire into full compression (the rim on the ground), the time "
                 "spent there, the entries of the suspension past full travel, and the time with the "
                 "tire off the ground.")
    lines.append("Plausible: whether a rider could fit the tuning to a real bike by the plausibility "
                 "rules (by default: parts that exist, a tire not riding on its rim; the notes say whose "
                 "rules), judged on the same seeds; 'no' names each rule broken. An unphysical tuning, "
                 "or one whose runs fail, is not plausible.")
    if result.constrained:
        lines.append("Active limits: the [constraints] limits the tuning sits on (within "
                     f"{100 * limits.ACTIVE_TOLERANCE:g} % of the bound) or beyond; an optimum "
                     "pressed against a limit would move if the limit were relaxed.")
    if result.telemetry:
        lines.append(f"Telemetry: each tuning traced on terrain seed(s) {format_seed_list(result.telemetry_seeds)}: "
                     "time in each part of the travel and of the velocity range, and in each damper zone "
                     "(bounded by the tuning's own crossovers).")
    return lines


def _markdown(result: CompareResult) -> str:
    parts = [f"# Comparison of {len(result.table)} tunings", ""]
    sources = ", ".join(dict.fromkeys(result.table["source"]))
    parts.append(f"Sources: {sources}.")
    parts.append("")
    for title, (header, rows) in (("Scores", _score_rows(result)),
                                  ("Design parameters", _parameter_rows(result)),
                                  ("On the bike", _rider_rows(result, markdown=True))):
        align = ["l"] + ["r"] * (len(header) - 1)
        if title == "Scores":
            align = ["l" if i < 2 or name in TEXT_COLUMNS else "r" for i, name in enumerate(header)]
        if title == "On the bike":     # the plausibility and the active limits are text
            align[header.index("Plausible"):] = ["l"] * (len(header) - header.index("Plausible"))
        parts += [f"## {title}", "", markdown_table(header, rows, align), ""]
    parts += ["## Reading the tables", ""] + [f"- {line}" for line in _explanations(result)]
    if result.notes:
        parts += ["", "## Notes", ""] + [f"- {n}" for n in result.notes]
    parts += ["", "Figure: [comparison.png](comparison.png)"]
    if result.telemetry:
        parts += ["", "Telemetry: [comparison_telemetry.png](comparison_telemetry.png)"]
    if result.profiles is not None:
        parts += ["", "Data profiles of the studies' runs: [comparison_profiles.png](comparison_profiles.png), "
                  "[comparison_profiles.csv](comparison_profiles.csv): for each shared weighting and tau, the "
                  "fraction of each optimizer's runs that came within tau of the best score any run of any "
                  "study found, against objective calls; a curve that is higher earlier is better "
                  "(docs/reading_results.md, Data profiles)."]
    parts += [""]
    return "\n".join(parts)


def freshness(result: CompareResult) -> str:
    """'20 seeds no compared study rode', or which of the rescoring seeds are a study's own."""
    ridden = sorted(set(result.rescore_seeds) & set(result.ridden_seeds))
    count = len(result.rescore_seeds)
    if not ridden:
        return f"{count} seed{'s' if count != 1 else ''} no compared study rode"
    if len(ridden) == count:
        return f"all {count} ridden by the studies compared: not fresh terrain"
    return f"{count} seeds, of which {format_seed_list(ridden)} ridden by the studies compared: not all fresh"


def format_comparison(result: CompareResult) -> str:
    """The comparison's tables as plain text for a terminal."""
    def text_table(header, rows):
        widths = [max(len(str(c)) for c in column) for column in zip(header, *rows)]
        left = {0} | {i for i, name in enumerate(header) if name in TEXT_COLUMNS}
        line = lambda cells: "  ".join(str(c).ljust(w) if i in left else str(c).rjust(w)
                                       for i, (c, w) in enumerate(zip(cells, widths))).rstrip()
        return "\n".join([line(header), "  ".join("-" * w for w in widths), *map(line, rows)])

    count = len(result.table)
    head = f"{count} tuning{'s' if count != 1 else ''}"
    if result.rescore_seeds is not None:
        head += f", rescored on terrain seeds {format_seed_list(result.rescore_seeds)} ({freshness(result)})"
    blocks = [head, ""]
    for title, rows in (("Scores", _score_rows(result)), ("Design parameters", _parameter_rows(result)),
                        ("On the bike", _rider_rows(result))):
        blocks += [f"{title}:", text_table(*rows), ""]
    blocks += [f"note: {n}" for n in result.notes]
    blocks.append("written: " + ", ".join(str(p) for p in result.paths))
    return "\n".join(blocks)


IMPLAUSIBLE_COLOR = style.IMPLAUSIBLE


def _score_panel(ax, labels, saved, rescored, seeds_text, title, implausible) -> None:
    """Saved (open) and rescored (filled) score of some tunings of one weighting; the
    implausible ones (a boolean per tuning) in red, their labels too."""
    y = np.arange(len(labels))
    implausible = np.asarray(implausible, dtype=bool)
    values = np.concatenate([saved] + ([rescored] if rescored is not None else []))
    finite = values[np.isfinite(values)]
    if rescored is not None:
        for yi, a, b in zip(y, saved, rescored):
            if np.isfinite(a) and np.isfinite(b):
                ax.annotate("", xy=(b, yi), xytext=(a, yi),
                            arrowprops=dict(arrowstyle="->", color="0.45", lw=1.0, shrinkA=5, shrinkB=5))
    for mask, color, suffix in ((~implausible, style.RATE, ""), (implausible, IMPLAUSIBLE_COLOR, "_")):
        # suffix "_": matplotlib leaves the label out of the legend, which has its own entry
        ax.plot(np.where(np.isfinite(saved) & mask, saved, np.nan), y, "o", ms=8, mfc="white", mec=color,
                mew=1.6, ls="none", label=suffix + "saved (the study's seeds)")
        if rescored is not None:
            ax.plot(np.where(np.isfinite(rescored) & mask, rescored, np.nan), y, "o", ms=8, color=color,
                    ls="none", label=suffix + f"rescored (seeds {seeds_text})")
    if finite.size:
        low, high = float(finite.min()), float(finite.max())
        pad = 0.15 * (high - low) if high > low else 0.1 * max(abs(high), 1e-12)
        ax.set_xlim(low - pad, high + pad)
    shown = rescored if rescored is not None else saved
    for yi, value, other in zip(y, shown, saved):
        if np.isnan(value):
            text = "not scored"
        elif np.isinf(value):
            text = "unstable"
        else:
            text = f"{value:.4g}"
            if rescored is not None and np.isfinite(other) and other != 0:
                text += f" ({100 * (value - other) / other:+.1f} %)"
        anchor = value if np.isfinite(value) else (other if np.isfinite(other) else np.nan)
        if np.isnan(anchor):
            ax.text(0.5, yi, text, transform=ax.get_yaxis_transform(), ha="center", va="center",
                    fontsize="x-small", color="0.3")
        else:
            ax.annotate(text, xy=(anchor, yi), xytext=(0, 7), textcoords="offset points",
                        ha="center", va="bottom", fontsize="x-small", color="0.2")
    ax.set_yticks(y, labels, fontsize="small")
    for tick, bad in zip(ax.get_yticklabels(), implausible):
        if bad:
            tick.set_color(IMPLAUSIBLE_COLOR)
    ax.set_ylim(len(labels) - 0.4, -0.8)
    ax.set_title(title, loc="left", fontsize="small")
    ax.grid(True, axis="x", alpha=0.3)


def plot_comparison(result: CompareResult, path) -> Path:
    """Write :func:`comparison_figure` as a PNG."""
    return style.save(comparison_figure(result), path)


def comparison_figure(result: CompareResult):
    """(a) saved and rescored score of each tuning, one panel per weighting (scores of
    different weightings do not share a scale); (b) the design parameters divided by the
    paper's default, one line per tuning."""
    table = result.table.reset_index(drop=True)
    n = len(table)
    labels = list(table["label"])
    groups: dict[str, list[int]] = {}
    for i, row in table.iterrows():
        groups.setdefault(_weighting(row), []).append(i)
    fig = style.figure(13.0, max(4.6, 1.6 + 0.5 * n + 0.5 * len(groups)))
    left, right = fig.subfigures(1, 2, width_ratios=[1.0, 1.2])
    axes = np.atleast_1d(left.subplots(len(groups), 1, squeeze=False,
                                       gridspec_kw={"height_ratios": [len(v) + 0.8 for v in groups.values()]})[:, 0])
    rescoring = result.rescore_seeds is not None
    seeds_text = format_seed_list(result.rescore_seeds) if rescoring else ""
    saved_all = pd.to_numeric(table["saved_score"], errors="coerce").to_numpy(dtype=float)
    rescored_all = table["rescored_score"].to_numpy(dtype=float) if rescoring else None
    implausible = ~table["plausible"].to_numpy(dtype=bool)
    for ax, (weighting, rows) in zip(axes, groups.items()):
        _score_panel(ax, [labels[i] for i in rows], saved_all[rows],
                     rescored_all[rows] if rescoring else None, seeds_text,
                     f"weights [GF, RC] = {weighting}" if weighting != "n/a" else "no weighting known",
                     implausible[rows])
    axes[-1].set_xlabel("Score (lower is better) [-]")
    handles, names = axes[0].get_legend_handles_labels()
    if implausible.any():
        from matplotlib.lines import Line2D
        handles.append(Line2D([], [], marker="o", ms=8, color=IMPLAUSIBLE_COLOR, ls="none"))
        names.append("implausible (red; the reasons in comparison.md)")
    left.legend(handles, names, loc="outside lower center", ncols=min(len(handles), 2), fontsize="x-small")
    left.suptitle("(a) score: saved and rescored" if rescoring else "(a) saved score", x=0.02,
                  ha="left", fontsize="medium")

    ax_p = right.subplots()
    palette = style.PALETTE
    positions = np.arange(len(design.NAMES))
    ratios = table[list(design.NAMES)].to_numpy(dtype=float) / design.DEFAULT
    for i, members in enumerate(identical_groups(ratios)):
        ratio = ratios[members[0]]
        shown = np.where(ratio > 0, ratio, np.nan)
        bad = bool(implausible[members[0]])
        ax_p.plot(positions, shown, "o--" if bad else "o-", color=palette[i % len(palette)], lw=1.3, ms=4,
                  label=identical_label([labels[m] for m in members]) + (" (implausible)" if bad else ""))
    ax_p.axhline(1.0, color="0.3", lw=1.0, ls="--", label="paper's default")
    positive = ratios[ratios > 0]
    if positive.size and positive.max() / positive.min() > 20:
        ax_p.set_yscale("log")
    ax_p.set_xticks(positions, [f"{p.name}\n({p.default:g} {p.unit})" for p in design.PARAMETERS],
                    fontsize="x-small")
    ax_p.set_ylabel("Parameter / paper's default [-]")
    ax_p.set_title("(b) design parameters relative to the paper's default", loc="left", fontsize="medium")
    ax_p.grid(True, alpha=0.3)
    ax_p.legend(loc="best", fontsize="x-small")
    same = [identical_label([labels[m] for m in members])
            for members in identical_groups(ratios) if len(members) > 1]
    fig.suptitle("Tunings compared" + (f" (identical tunings: {'; '.join(same)})" if same else ""))
    return fig


def identical_groups(rows: np.ndarray) -> list[list[int]]:
    """Indices of the rows, grouped by equal values (within style.IDENTICAL_TOLERANCE), in
    the order of each group's first row."""
    groups: list[list[int]] = []
    for i, row in enumerate(rows):
        for group in groups:
            if style.same_values(rows[group[0]], row):
                group.append(i)
                break
        else:
            groups.append([i])
    return groups


def identical_label(names) -> str:
    return " = ".join(names)


# --------------------------------------------------------------------------- data profiles

def comparison_profiles(inputs, notes: list[str] | None = None) -> pd.DataFrame | None:
    """The data profiles (reports/profiles.py) of every run of the study directories among
    ``inputs``, pooled over the weightings they all have, f0 and f_L per weighting over all
    of them; labelled "<optimizer> (<preset>)", the preset being ``[optimizers]
    hyperparameters`` of the study's config.toml ("paper" when it has none), or "<optimizer>
    (<study name>)" for a study whose preset another shares. The column ``source`` names the
    study. None (with a note) when fewer than two of the inputs are studies with an
    evaluations.csv."""
    notes = notes if notes is not None else []
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    directories, seen = [], set()
    for item in inputs:
        path = Path(item)
        if not path.is_dir():
            continue
        if path.resolve() in seen:
            notes.append(f"data profiles: study {study_name(path)} is given more than once; its runs "
                         "are counted once")
            continue
        seen.add(path.resolve())
        directories.append(path)
    if len(directories) < 2:
        return None
    studies = []
    for directory in directories:
        try:
            studies.append(load_study(directory))
        except (FileNotFoundError, ValueError) as error:
            notes.append(f"data profiles: study {study_name(directory)} is left out ({error})")
    if len(studies) < 2:
        notes.append("data profiles: fewer than two of the studies have an evaluations.csv; "
                     "comparison_profiles.csv and .png are not written")
        return None
    pooled = data_profiles.pooled_evaluations(studies, notes)
    profiles, solves = data_profiles.profiles_of(pooled, notes=notes)
    if profiles.empty:
        notes.append("data profiles: the studies share no weighting with a known start score; "
                     "comparison_profiles.csv and .png are not written")
        return None
    source = dict(zip(pooled["label"], pooled["source"]))
    profiles.insert(profiles.columns.get_loc("label") + 1, "source", profiles["label"].map(source))
    return profiles
