"""The paper's Tables 1 and 2 from the runs' bests: the frames written to table1.csv,
table1_tests.csv and table2.csv, and the Markdown of each with its footnotes."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

from .. import design
from .formatting import (bound_text, bullets, display_name, markdown_table, p_text, score_text,
                         weighting_label, weighting_text)
from .statistics import ALPHA, PairTest, kruskal_wallis, quantile, rank_data, smallest_p_trials, versus_best
from ..study.reading import bests_of, cell_runs, ordered_optimizers, unmoved_runs, weightings_of

UNMOVED_HEADING = ("Runs that never moved (their best is a point of their start population or first "
                   "call, or under a quarter of their calls are distinct points): their score says "
                   "little about the optimizer")

UNITS = {p.name: p.unit for p in design.PARAMETERS}

# Plain parameter names, so that table2.csv is itself a tunings file (compare, simulate
# --from-csv); the units are in table2.md's header and in the docs.
TABLE2_PARAMETER_COLUMNS = list(design.NAMES)

_CELL_KEYS = ("score", "rank", "trials", "q25", "q75", "unstable", "incomplete", "p_holm", "same_as_best")
_TEST_COLUMNS = ["weighting", "w_gf", "w_rc", "test", "optimizer", "versus", "n", "n_best",
                 "statistic", "p_value", "p_holm", "same_as_best"]
# After _TABLE2_COLUMNS when the study scored its bests on holdout seeds (holdout.csv).
HOLDOUT_COLUMNS = ("holdout_seeds", "holdout_score", "holdout_ground_following", "holdout_ride_comfort",
                   "holdout_change")
_TABLE2_COLUMNS = ["weighting", "w_gf", "w_rc", "optimizer", "run_id", "trial", "seed", "best_call",
                   "score", "ground_following", "ride_comfort", "penalty",
                   *TABLE2_PARAMETER_COLUMNS, "complete", "plausible", "implausible_reasons", "active_limits"]


# --------------------------------------------------------------------------- Table 1

@dataclass
class Table1:
    """The paper's Table 1 of a study, with the tests behind its daggers."""
    frame: pd.DataFrame           # table1.csv: one row per optimizer
    tests: pd.DataFrame           # table1_tests.csv: the significance tests (trials only)
    markdown: str                 # the table with its footnotes
    trials: bool                  # more than one trial in some cell
    rank_method: str


def table1(study_or_bests, rank_method: str = "dense", alpha: float = ALPHA) -> Table1:
    """The paper's Table 1 from the runs' best scores.

    ``rank_method`` is passed to scipy.stats.rankdata: 'min' (ties share the best rank of
    the group, the next rank is skipped: 1, 2, 2, 4) or 'dense' (1, 2, 2, 3; the numbering
    the paper's Table 1 uses)."""
    bests = bests_of(study_or_bests)
    weightings, optimizers = weightings_of(bests), ordered_optimizers(bests["optimizer"])
    cells = {(o, w): cell_runs(bests, o, w) for o in optimizers for w in weightings}
    trials = any(len(cell) > 1 for cell in cells.values())
    ranks = {w: _column_ranks(cells, optimizers, w, rank_method) for w in weightings}
    rows = {o: _optimizer_row(o, cells, weightings, ranks) for o in optimizers}
    best_of = {w: _column_best(cells, optimizers, w, ranks[w]) for w in weightings if ranks[w]}
    tests, footnotes = _significance(cells, optimizers, rows, best_of, alpha) if trials else ([], [])
    frame = pd.DataFrame([rows[o] for o in optimizers], columns=_table1_columns(weightings))
    markdown = _table1_markdown(frame, weightings, optimizers, trials, rank_method, best_of,
                                footnotes, alpha, unmoved_runs(bests))
    return Table1(frame, pd.DataFrame(tests, columns=_TEST_COLUMNS), markdown, trials, rank_method)


def _table1_columns(weightings) -> list[str]:
    return ["optimizer", "mean_rank", "weightings_ranked",
            *(f"{weighting_label(*w)}_{key}" for w in weightings for key in _CELL_KEYS)]


def _scores(cell: pd.DataFrame) -> np.ndarray:
    return cell["best_score"].to_numpy(dtype=float)


def _column_ranks(cells, optimizers, w, rank_method) -> dict[str, float]:
    """The rank of each optimizer's median score for weighting w, among those with runs."""
    present = [o for o in optimizers if len(cells[(o, w)])]
    if not present:
        return {}
    ranked = stats.rankdata([quantile(_scores(cells[(o, w)]), 0.5) for o in present], method=rank_method)
    return dict(zip(present, (float(r) for r in ranked)))


def _cell_columns(tag: str, cell: pd.DataFrame, rank: float) -> dict:
    """One optimizer's cell of Table 1 for one weighting; the tests fill in p_holm and
    same_as_best."""
    values = _scores(cell)
    return {f"{tag}_score": quantile(values, 0.5), f"{tag}_rank": rank, f"{tag}_trials": len(values),
            f"{tag}_q25": quantile(values, 0.25), f"{tag}_q75": quantile(values, 0.75),
            f"{tag}_unstable": int(np.isinf(values).sum()),
            f"{tag}_incomplete": int((~cell["complete"].astype(bool)).sum()),
            f"{tag}_p_holm": math.nan, f"{tag}_same_as_best": math.nan}


def _optimizer_row(o: str, cells, weightings, ranks) -> dict:
    row = {"optimizer": o}
    for w in weightings:
        row.update(_cell_columns(weighting_label(*w), cells[(o, w)], ranks[w].get(o, math.nan)))
    mine = [ranks[w][o] for w in weightings if o in ranks[w]]
    row["mean_rank"] = float(np.mean(mine)) if mine else math.nan
    row["weightings_ranked"] = len(mine)
    return row


def _groups(cells, optimizers, w) -> dict[str, np.ndarray]:
    """The rank-test samples of weighting w: per optimizer with runs, its trials' scores."""
    return {o: rank_data(_scores(cells[(o, w)])) for o in optimizers if len(cells[(o, w)])}


def _column_best(cells, optimizers, w, column_ranks: dict[str, float]) -> str:
    """The column's best: rank 1; among tied medians the lower mean rank-score, then order."""
    groups = _groups(cells, optimizers, w)
    top = [o for o, rank in column_ranks.items() if rank == 1.0]
    return min(top, key=lambda o: (float(np.mean(groups[o])), optimizers.index(o)))


# --------------------------------------------------------------------------- Table 1's tests

def _significance(cells, optimizers, rows, best_of, alpha) -> tuple[list[dict], list[str]]:
    """The tests of every weighting (their rows of table1_tests.csv) and their footnotes;
    marks each optimizer's cell as same as the best or not."""
    tests, footnotes = [], []
    underpowered: dict[tuple[int, int], list[str]] = {}
    for w, best in best_of.items():
        groups = _groups(cells, optimizers, w)
        kruskal = kruskal_wallis(list(groups.values()))
        pairs = versus_best(groups, best)
        tests += _test_records(w, groups, best, kruskal, pairs, alpha)
        _mark_same_as_best(rows, weighting_label(*w), best, pairs, alpha)
        footnotes.append(_test_footnote(w, len(groups), best, kruskal, pairs))
        smallest, needed = min(len(g) for g in groups.values()), smallest_p_trials(len(pairs), alpha)
        if pairs and smallest < needed:
            underpowered.setdefault((smallest, needed), []).append(weighting_text(*w))
    footnotes += [_underpowered_footnote(size, needed, texts, alpha)
                  for (size, needed), texts in underpowered.items()]
    return tests, footnotes


def _test_records(w, groups, best, kruskal, pairs: list[PairTest], alpha) -> list[dict]:
    where = {"weighting": weighting_text(*w), "w_gf": w[0], "w_rc": w[1]}
    records = []
    if kruskal is not None:
        records.append({**where, "test": "kruskal-wallis", "optimizer": "all", "versus": "",
                        "n": sum(len(g) for g in groups.values()), "n_best": math.nan,
                        "statistic": kruskal[0], "p_value": kruskal[1], "p_holm": math.nan,
                        "same_as_best": math.nan})
    records += [{**where, "test": "mann-whitney-u", "optimizer": pair.name, "versus": best,
                 "n": len(groups[pair.name]), "n_best": len(groups[best]), "statistic": pair.statistic,
                 "p_value": pair.p_value, "p_holm": pair.p_holm, "same_as_best": bool(pair.p_holm >= alpha)}
                for pair in pairs]
    return records


def _mark_same_as_best(rows, tag: str, best: str, pairs: list[PairTest], alpha) -> None:
    for pair in pairs:
        rows[pair.name][f"{tag}_p_holm"] = pair.p_holm
        rows[pair.name][f"{tag}_same_as_best"] = bool(pair.p_holm >= alpha)
    rows[best][f"{tag}_same_as_best"] = True


def _test_footnote(w, count: int, best: str, kruskal, pairs: list[PairTest]) -> str:
    if kruskal is None:
        note = "Kruskal-Wallis: needs two optimizers and more than one trial"
    else:
        note = f"Kruskal-Wallis across {count} optimizers: H = {kruskal[0]:.3g}, p = {p_text(kruskal[1])}"
    listed = ", ".join(f"{display_name(pair.name)} p = {p_text(pair.p_holm)}" for pair in pairs)
    return (f"{weighting_text(*w)}: {note}. Mann-Whitney U (two-sided) against the best, "
            f"{display_name(best)}, Holm-corrected over {len(pairs)} comparison(s)"
            + (f": {listed}." if listed else ": no other optimizer."))


def _underpowered_footnote(size: int, needed: int, texts: list[str], alpha) -> str:
    return (f"{', '.join(texts)}: with {size} trial(s) per optimizer no Holm-corrected "
            f"Mann-Whitney p-value can fall below {alpha:g} (the smallest two-sided exact "
            f"p-value is 2 / C(2n, n)); {needed} trials per optimizer are the fewest with "
            "which a difference can be significant.")


# --------------------------------------------------------------------------- Table 1's Markdown

def _is_true(value) -> bool:
    return isinstance(value, (bool, np.bool_)) and bool(value)


def _table1_markdown(frame, weightings, optimizers, trials, rank_method, best_of, footnotes,
                     alpha, unmoved=()) -> str:
    rows_by = frame.set_index("optimizer")
    header = ["Algorithm [mean rank]"] + [weighting_text(*w) for w in weightings]
    most_trials = {w: max(int(v) for v in frame[f"{weighting_label(*w)}_trials"]) for w in weightings}
    body = [[_name_cell(o, rows_by.loc[o], len(weightings)),
             *(_score_cell(rows_by.loc[o], weighting_label(*w), most_trials[w], trials, best_of.get(w) == o)
               for w in weightings)]
            for o in optimizers]
    parts = [markdown_table(header, body, ["l"] + ["r"] * len(weightings)),
             bullets(_table1_notes(frame, weightings, trials, rank_method, alpha))]
    if footnotes:
        parts.append("Significance tests:\n\n" + bullets(footnotes))
    if unmoved:
        parts.append(UNMOVED_HEADING + "\n\n" + bullets(unmoved))
    return "\n\n".join(parts)


def _name_cell(o: str, row: pd.Series, count: int) -> str:
    """'GPS [1.67]': the optimizer and its mean rank, over how many weightings if not all."""
    mean_rank = row["mean_rank"]
    if math.isnan(mean_rank):
        return display_name(o)
    name = f"{display_name(o)} [{mean_rank:.2f}]"
    if row["weightings_ranked"] < count:
        name += f" (over {int(row['weightings_ranked'])} of {count})"
    return name


def _score_cell(row: pd.Series, tag: str, most_trials: int, trials: bool, is_best: bool) -> str:
    n = int(row[f"{tag}_trials"])
    if n == 0:
        return "n/a"
    if trials:
        text = _median_text(row, tag, n, most_trials)
    else:
        text = f"{score_text(row[f'{tag}_score'])} [{int(row[f'{tag}_rank'])}]"
    if is_best:
        text = f"**{text}**"
    elif trials and _is_true(row[f"{tag}_same_as_best"]):
        text += " †"
    if int(row[f"{tag}_incomplete"]):
        text += " *"
    return text


def _median_text(row: pd.Series, tag: str, n: int, most_trials: int) -> str:
    """'1.25 [1.15-1.35] (rank 2)': median, interquartile range, rank, and odd trial counts."""
    q25, q75 = row[f"{tag}_q25"], row[f"{tag}_q75"]
    spread = "" if math.isinf(q25) else f" [{bound_text(q25)}-{bound_text(q75)}]"
    text = f"{score_text(row[f'{tag}_score'])}{spread} (rank {int(row[f'{tag}_rank'])})"
    if n != most_trials:
        text += f" n={n}"
    unstable = int(row[f"{tag}_unstable"])
    if unstable and n > 1:
        text += f", {unstable}/{n} unstable"
    return text


def _any_cell(frame: pd.DataFrame, weightings, key: str, test) -> bool:
    return bool(test(frame[[f"{weighting_label(*w)}_{key}" for w in weightings]]).to_numpy().any())


_RANK_METHODS = {
    "min": "tied scores share the best rank of their group and the next rank is skipped (1, 2, 2, 4)",
    "dense": "tied scores share a rank and the next rank follows on (1, 2, 2, 3), as in the paper's "
             "Table 1",
}


def _table1_notes(frame, weightings, trials, rank_method, alpha) -> list[str]:
    method = _RANK_METHODS.get(rank_method, f"ranks by scipy's '{rank_method}' method")
    if trials:
        notes = ["Cells: median [interquartile range, 25th-75th percentile] of the best score "
                 "over the trials, and the rank of the median in its column (lower is better); "
                 "beside the name, the mean of the optimizer's ranks.",
                 f"Bold: the column's best. †: not significantly different from the column's "
                 f"best at alpha = {alpha:g} (two-sided Mann-Whitney U, Holm-corrected)."]
    else:
        notes = ["Cells: the run's best score and [its rank in the column] (lower is better); "
                 "beside the name, [the mean of the optimizer's ranks]. Bold: the column's best.",
                 "One trial per optimizer and weighting: each cell is a single run, so no "
                 "significance test is possible; a study with several trials adds medians, "
                 "interquartile ranges and tests."]
    notes.append(f"Ranking: {method}. An unstable result (every evaluated design failed, score "
                 "+inf) ranks last.")
    if _any_cell(frame, weightings, "incomplete", lambda counts: counts > 0):
        notes.append("*: includes a run still in progress (not in runs.csv, budget not used up): "
                     "its best so far.")
    if _any_cell(frame, weightings, "trials", lambda counts: counts == 0):
        notes.append("n/a: no run of this optimizer for this weighting yet; its mean rank is over "
                     "the weightings it has.")
    return notes


# --------------------------------------------------------------------------- Table 2

def table2(study_or_bests) -> pd.DataFrame:
    """The paper's Table 2: per weighting, the run with the lowest best score (ties: the
    first in the paper's optimizer order, then by trial) and its design."""
    bests = bests_of(study_or_bests)
    rows = [_table2_row(w, bests[(bests["w_gf"] == w[0]) & (bests["w_rc"] == w[1])])
            for w in weightings_of(bests)]
    table = pd.DataFrame(rows, columns=_TABLE2_COLUMNS)
    holdout = getattr(study_or_bests, "holdout", [])
    return _with_holdout(table, holdout) if holdout else table


def _with_holdout(table: pd.DataFrame, holdout: list[dict]) -> pd.DataFrame:
    """Table 2 with each best's holdout.csv scores beside its own (study/holdout.py): a row is
    matched by its weighting and its design, bit for bit; n/a where none matches."""
    columns = {name: [] for name in HOLDOUT_COLUMNS}
    for _, row in table.iterrows():
        found = next((h for h in holdout if (h["w_gf"], h["w_rc"]) == (row["w_gf"], row["w_rc"])
                      and all(h[n] == row[c] for n, c in zip(design.NAMES, TABLE2_PARAMETER_COLUMNS))), None)
        columns["holdout_seeds"].append(found["holdout_seeds"] if found else "")
        for name in ("score", "ground_following", "ride_comfort"):
            columns[f"holdout_{name}"].append(found[name] if found else math.nan)
        columns["holdout_change"].append(_relative_change(found["score"], row["score"]) if found else math.nan)
    return table.assign(**columns)


def _relative_change(new: float, old: float) -> float:
    """new / old - 1; NaN where either is not finite or old is 0."""
    return new / old - 1.0 if math.isfinite(new) and math.isfinite(old) and old != 0 else math.nan


def _table2_row(w, runs: pd.DataFrame) -> dict:
    best = runs.iloc[int(np.argmin(runs["best_score"].to_numpy(dtype=float)))]
    return {
        "weighting": weighting_text(*w), "w_gf": w[0], "w_rc": w[1],
        "optimizer": best["optimizer"], "run_id": best["run_id"], "trial": int(best["trial"]),
        "seed": best["seed"], "best_call": int(best["best_call"]), "score": best["best_score"],
        "ground_following": best["ground_following"], "ride_comfort": best["ride_comfort"],
        "penalty": best["penalty"],
        **{col: best[name] for col, name in zip(TABLE2_PARAMETER_COLUMNS, design.NAMES)},
        "complete": bool(best["complete"]), "plausible": best["plausible"],
        "implausible_reasons": best["implausible_reasons"], "active_limits": best["active_limits"],
    }


def table2_markdown(table: pd.DataFrame) -> str:
    judged = bool(table["plausible"].notna().any())
    constrained = bool((table["active_limits"] != "").any())
    held_out = "holdout_score" in table.columns
    header = ["Weighting", "Algorithm", "Run", "Score", "GF", "RC [m/s^2]",
              *[f"{name} [{UNITS[name]}]" for name in design.NAMES],
              *(["Holdout score", "Holdout GF", "Holdout RC", "Change"] if held_out else []),
              *(["Plausible"] if judged else []), *(["Active limits"] if constrained else [])]
    body = [_table2_line(row, judged, constrained, held_out) for _, row in table.iterrows()]
    align = ["l", "l", "l"] + ["r"] * (3 + len(design.NAMES) + 4 * held_out) + ["l"] * (judged + constrained)
    return markdown_table(header, body, align) + "\n\n" + bullets(_table2_notes(table))


def _table2_line(row: pd.Series, judged: bool, constrained: bool, held_out: bool) -> list[str]:
    run = row["run_id"] + ("" if row["complete"] else " *")
    judgement = [plausibility_text(row)] if judged else []
    active = [row["active_limits"] or "none"] if constrained else []
    holdout = [score_text(row["holdout_score"]), f"{row['holdout_ground_following']:.4g}",
               f"{row['holdout_ride_comfort']:.4g}", _change_text(row["holdout_change"])] if held_out else []
    if math.isinf(row["score"]):
        return [row["weighting"], "(none stable)", run, score_text(row["score"]),
                *("n/a",) * (2 + len(design.NAMES)), *(["n/a"] * len(holdout)), *judgement, *active]
    return [row["weighting"], display_name(row["optimizer"]), run, score_text(row["score"]),
            f"{row['ground_following']:.4g}", f"{row['ride_comfort']:.4g}",
            *(f"{row[col]:.6g}" for col in TABLE2_PARAMETER_COLUMNS), *holdout, *judgement, *active]


def _change_text(change: float) -> str:
    return f"{100 * change:+.1f} %" if math.isfinite(change) else "n/a"


def plausibility_text(row, bold: bool = True) -> str:
    """'yes', or 'no: <reasons>' ('**no**' when bold, for Markdown; docs/constraints.md)."""
    if row["plausible"]:
        return "yes"
    no = "**no**" if bold else "no"
    return f"{no}: {row['implausible_reasons']}" if row["implausible_reasons"] else no


def _holdout_note(table: pd.DataFrame) -> str:
    seeds = next((s for s in table["holdout_seeds"] if s), "")
    return (f"Holdout score: the best ridden again on terrain seeds {seeds}, which no run rode "
            f"([study] holdout_seeds; holdout.csv). Change = holdout score / score - 1: the part of the "
            f"best's score that came from the study's own seeds, since a best picked from many designs "
            f"on the same seeds is the one luckiest on them.")


def _table2_notes(table: pd.DataFrame) -> list[str]:
    notes = ["Score = w_gf * GF + w_rc * RC + penalty (damping-ratio constraints), the mean over "
             "the study's terrain seeds; GF is the mean normalized tire-to-ground gap [-], RC the "
             "RMS frame acceleration. Parameters in the design vector's scaled units."]
    if (table["penalty"].fillna(0) > 0).any():
        pen = ", ".join(f"{r['weighting']} {r['penalty']:.4g}" for _, r in table.iterrows()
                        if r["penalty"] > 0 and not math.isinf(r["penalty"]))
        notes.append(f"Penalty included in the score: {pen}.")
    if (~table["complete"].astype(bool)).any():
        notes.append("*: run still in progress; its best so far.")
    if "holdout_score" in table.columns:
        notes.append(_holdout_note(table))
    if table["plausible"].notna().any():
        notes.append("Plausible: whether a rider could fit the design, by the study's [plausibility] "
                     "rules (docs/constraints.md); the reasons name every rule it breaks.")
    if (table["active_limits"] != "").any():
        notes.append("Active limits: the [constraints] limits the best sits on (within 1 %) or beyond: "
                     "they decide the answer.")
    return notes
