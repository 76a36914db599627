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
- ``summary.md``: a short report that gathers all of the above.

A study still running is reported as far as it got: a run found in ``evaluations.csv`` but
not yet in ``runs.csv`` is *in progress*, its best so far is used and marked.
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from . import design
from .config import PAPER_ORDER
from .evaluation import format_seed_list
from .results import EVALUATION_COLUMNS, RUN_COLUMNS, naming

__all__ = [
    "ALPHA",
    "EVALUATION_COLUMNS",
    "OPTIMIZER_ORDER",
    "RUN_COLUMNS",
    "NotAStudyError",
    "Study",
    "Table1",
    "holm",
    "load_study",
    "quantile",
    "run_bests",
    "table1",
    "table2",
    "weighting_label",
    "weighting_text",
    "write_reports",
]

OPTIMIZER_ORDER = PAPER_ORDER
DISPLAY_NAMES = {"ccd": "CCD", "gps": "GPS", "nms": "NMS", "asa": "ASA", "cma": "CMA",
                 "pso": "PSO", "firefly": "Firefly"}
ALPHA = 0.05          # significance level of the tests in Table 1

# Columns without which nothing can be reported.
_ESSENTIAL = ("run_id", "optimizer", "w_gf", "w_rc", "trial", "call", "score", *design.NAMES)
UNITS = {p.name: p.unit for p in design.PARAMETERS}


class NotAStudyError(FileNotFoundError):
    """The directory holds no study (no evaluations.csv)."""


# --------------------------------------------------------------------------- formatting

def weighting_label(w_gf: float, w_rc: float) -> str:
    """'w0.5-0.5': the weighting's tag in file and column names."""
    return f"w{w_gf:g}-{w_rc:g}"


def _one_decimal(value: float) -> str:
    return f"{value:.1f}" if round(value, 1) == value else f"{value:g}"


def weighting_text(w_gf: float, w_rc: float) -> str:
    """'[0.5, 0.5]': the weighting as the paper writes it."""
    return f"[{_one_decimal(w_gf)}, {_one_decimal(w_rc)}]"


def display_name(optimizer: str) -> str:
    return DISPLAY_NAMES.get(optimizer, optimizer)


def _score_text(value: float) -> str:
    """A score as Table 1 prints it: 4 significant digits, '(unstable)' for +inf."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "n/a"
    if math.isinf(value):
        return "(unstable)"
    return f"{value:.4g}"


def _bound_text(value: float) -> str:
    return "inf" if math.isinf(value) else f"{value:.4g}"


def _p_text(p: float) -> str:
    if p is None or math.isnan(p):
        return "n/a"
    return f"{p:.3g}" if p >= 1e-4 else f"{p:.1e}"


def markdown_table(header: list[str], rows: list[list[str]], align: list[str] | None = None) -> str:
    """A GitHub-flavoured Markdown table; align holds 'l' or 'r' per column."""
    align = align or ["l"] * len(header)
    rule = ["---:" if a == "r" else "---" for a in align]

    def line(cells):
        return "| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |"

    return "\n".join([line(header), "| " + " | ".join(rule) + " |", *map(line, rows)])


# --------------------------------------------------------------------------- statistics

def quantile(values, q: float) -> float:
    """Linear-interpolation quantile (numpy's default) that handles +inf: inf is larger than
    every finite value, and a quantile falling between a finite value and inf is inf."""
    v = np.sort(np.asarray(values, dtype=float))
    if v.size == 0:
        return math.nan
    position = q * (v.size - 1)
    low, high = math.floor(position), math.ceil(position)
    fraction = position - low
    if fraction == 0 or v[low] == v[high]:
        return float(v[low])
    if math.isinf(v[high]):
        return math.inf
    return float(v[low] + (v[high] - v[low]) * fraction)


def holm(p_values) -> np.ndarray:
    """Holm's step-down adjustment of a family of p-values (NaN entries are left out)."""
    p = np.asarray(p_values, dtype=float)
    adjusted = np.full(p.shape, math.nan)
    valid = np.flatnonzero(~np.isnan(p))
    m = valid.size
    running = 0.0
    for rank, index in enumerate(valid[np.argsort(p[valid], kind="stable")]):
        running = max(running, min(1.0, (m - rank) * p[index]))
        adjusted[index] = running
    return adjusted


def _rank_data(values) -> np.ndarray:
    """The values with +inf replaced by one finite number above every finite value: the
    rank-based tests then see an unstable run as the worst, all unstable runs tied."""
    v = np.asarray(values, dtype=float)
    finite = v[np.isfinite(v)]
    top = float(np.max(np.abs(finite))) if finite.size else 1.0
    return np.where(np.isposinf(v), 2.0 * top + 1.0, v)


def _smallest_p_trials(comparisons: int, alpha: float = ALPHA) -> int:
    """The fewest trials per optimizer with which a Holm-corrected two-sided exact
    Mann-Whitney test can reach significance at all (smallest p = 2 / C(2n, n))."""
    n = 1
    while 2.0 * max(comparisons, 1) / math.comb(2 * n, n) >= alpha:
        n += 1
    return n


# --------------------------------------------------------------------------- reading a study

@dataclass
class Study:
    """A study directory read from its files."""
    directory: Path
    name: str
    config: dict
    evaluations: pd.DataFrame
    runs: pd.DataFrame | None          # runs.csv, None when it does not exist yet
    budget: int | None                 # calls per run, from the config (None if not given)
    bests: pd.DataFrame                # one row per run, from evaluations.csv (see run_bests)
    notes: list[str] = field(default_factory=list)

    @property
    def weightings(self) -> list[tuple[float, float]]:
        """The weightings present, in the paper's order (from [1, 0] to [0, 1])."""
        pairs = {(float(a), float(b)) for a, b in zip(self.bests["w_gf"], self.bests["w_rc"])}
        return sorted(pairs, key=lambda w: (-w[0], w[1]))

    @property
    def optimizers(self) -> list[str]:
        return _ordered_optimizers(self.bests["optimizer"])

    @property
    def incomplete(self) -> pd.DataFrame:
        return self.bests[~self.bests["complete"]]


def _ordered_optimizers(names) -> list[str]:
    present = set(map(str, names))
    known = [o for o in OPTIMIZER_ORDER if o in present]
    return known + sorted(present - set(known))


def _read_csv(path: Path) -> pd.DataFrame:
    try:
        return pd.read_csv(path, on_bad_lines="skip", keep_default_na=True,
                           dtype={"failed_seeds": str, "reason": str})
    except pd.errors.EmptyDataError:
        return pd.DataFrame()
    except (OSError, pd.errors.ParserError, UnicodeDecodeError) as error:
        raise ValueError(f"cannot read {path.name}: {error}") from None


def _as_bool(series: pd.Series) -> pd.Series:
    if series.dtype == bool:
        return series
    text = series.astype(str).str.strip().str.lower()
    return text.isin(("true", "1", "yes"))


def _clean_evaluations(table: pd.DataFrame, notes: list[str]) -> pd.DataFrame:
    missing = [c for c in _ESSENTIAL if c not in table.columns]
    if missing:
        raise ValueError(f"evaluations.csv lacks the column(s) {', '.join(missing)}; "
                         f"its columns are {', '.join(map(str, table.columns)) or 'none'}")
    table = table.copy()
    for column in ("w_gf", "w_rc", "trial", "seed", "call", "batch", *design.NAMES,
                   "ground_following", "ride_comfort", "penalty", "score", "wall_time"):
        if column in table.columns:
            table[column] = pd.to_numeric(table[column], errors="coerce")
    required = ["run_id", "optimizer", "w_gf", "w_rc", "trial", "call", "score"]
    broken = table[required].isna().any(axis=1)
    if broken.any():
        notes.append(f"{int(broken.sum())} unreadable row(s) of evaluations.csv were skipped "
                     "(a row cut short while the study was writing it?)")
        table = table[~broken]
    table["run_id"] = table["run_id"].astype(str)
    table["optimizer"] = table["optimizer"].astype(str)
    table["trial"] = table["trial"].astype(int)
    table["call"] = table["call"].astype(int)
    for column in ("failed", "cached"):
        if column in table.columns:
            table[column] = _as_bool(table[column])
    table["score"] = table["score"].fillna(math.inf)
    duplicated = table.duplicated(["run_id", "call"], keep="last")
    if duplicated.any():
        notes.append(f"{int(duplicated.sum())} repeated (run_id, call) row(s) of evaluations.csv "
                     "were ignored (the last copy is kept)")
        table = table[~duplicated]
    return table.sort_values(["run_id", "call"], kind="stable").reset_index(drop=True)


def run_bests(evaluations: pd.DataFrame, runs: pd.DataFrame | None = None,
              budget: int | None = None) -> pd.DataFrame:
    """One row per run from evaluations.csv: its best score and design (the first call that
    reached the lowest score), its calls so far, and whether the run is complete (listed in
    runs.csv, or it has reached the budget)."""
    columns = ["run_id", "optimizer", "w_gf", "w_rc", "trial", "seed", "best_score", "best_call",
               *design.NAMES, "ground_following", "ride_comfort", "penalty", "calls",
               "last_call", "complete"]
    if evaluations.empty:
        return pd.DataFrame(columns=columns)
    finished = set(runs["run_id"].astype(str)) if runs is not None and "run_id" in runs else set()
    rows = []
    for run_id, group in evaluations.groupby("run_id", sort=False):
        group = group.sort_values("call", kind="stable")
        scores = group["score"].to_numpy(dtype=float)
        best = group.iloc[int(np.argmin(scores))]        # first minimum; all inf: the first call
        first = group.iloc[0]
        rows.append({
            "run_id": run_id, "optimizer": first["optimizer"], "w_gf": float(first["w_gf"]),
            "w_rc": float(first["w_rc"]), "trial": int(first["trial"]),
            "seed": first["seed"] if "seed" in group else math.nan,
            "best_score": float(best["score"]), "best_call": int(best["call"]),
            **{name: float(best[name]) for name in design.NAMES},
            "ground_following": float(best.get("ground_following", math.nan)),
            "ride_comfort": float(best.get("ride_comfort", math.nan)),
            "penalty": float(best.get("penalty", math.nan)),
            "calls": int(len(group)), "last_call": int(group["call"].max()),
            "complete": run_id in finished or (budget is not None and int(group["call"].max()) >= budget),
        })
    table = pd.DataFrame(rows, columns=columns)
    order = {name: i for i, name in enumerate(_ordered_optimizers(table["optimizer"]))}
    table["_order"] = table["optimizer"].map(order)
    table = table.sort_values(["_order", "w_gf", "w_rc", "trial"], ascending=[True, False, True, True],
                              kind="stable")
    return table.drop(columns="_order").reset_index(drop=True)


def _config_value(config: dict, key: str, sections=("study", "optimizers", "optimizer", "run")):
    for section in sections:
        table = config.get(section)
        if isinstance(table, dict) and key in table:
            return table[key]
    return config.get(key)


def _check_runs(runs: pd.DataFrame, bests: pd.DataFrame, notes: list[str]) -> None:
    """Cross-check runs.csv against what evaluations.csv holds."""
    if "run_id" not in runs.columns:
        notes.append("runs.csv has no run_id column: it was ignored")
        return
    runs = runs.copy()
    runs["run_id"] = runs["run_id"].astype(str)
    by_id = bests.set_index("run_id")
    orphans = sorted(set(runs["run_id"]) - set(by_id.index))
    if orphans:
        notes.append(f"runs.csv lists {len(orphans)} run(s) with no row in evaluations.csv: "
                     + ", ".join(orphans))
    for _, run in runs.iterrows():
        if run["run_id"] not in by_id.index:
            continue
        mine = by_id.loc[run["run_id"]]
        saved = pd.to_numeric(pd.Series([run.get("best_score")]), errors="coerce").iloc[0]
        if pd.notna(saved) and not (saved == mine["best_score"]
                                    or math.isclose(saved, mine["best_score"], rel_tol=1e-9)):
            notes.append(f"{run['run_id']}: runs.csv gives best_score {saved:.6g}, "
                         f"evaluations.csv {mine['best_score']:.6g}; the tables use evaluations.csv")
        calls = pd.to_numeric(pd.Series([run.get("calls")]), errors="coerce").iloc[0]
        if pd.notna(calls) and int(calls) != mine["calls"]:
            notes.append(f"{run['run_id']}: runs.csv counts {int(calls)} calls, "
                         f"evaluations.csv holds {mine['calls']}")


def load_study(study_dir) -> Study:
    """Read a study directory; NotAStudyError if it has no evaluations.csv."""
    directory = Path(study_dir)
    evaluations_path = directory / "evaluations.csv"
    if not directory.is_dir():
        raise NotAStudyError(f"'{directory}' is not a directory; a study directory is made by "
                             "'python -m orchestrator run' (under results/<study name>/)")
    if not evaluations_path.is_file():
        raise NotAStudyError(f"'{directory}' is not a study directory: it has no evaluations.csv. "
                             "A study writes evaluations.csv (and runs.csv, config.toml) as it runs: "
                             "produce one with 'python -m orchestrator run [CONFIG]', which writes "
                             "to results/<study name>/")
    notes: list[str] = []
    config: dict = {}
    config_path = directory / "config.toml"
    if config_path.is_file():
        try:
            config = tomllib.loads(config_path.read_text())
        except (tomllib.TOMLDecodeError, UnicodeDecodeError) as error:
            notes.append(f"config.toml could not be read ({error}); defaults are used")
    else:
        notes.append("no config.toml: the study name is the directory's and model constants are "
                     "the defaults")
    name = str(_config_value(config, "name", ("study",)) or directory.resolve().name)
    raw = _read_csv(evaluations_path)
    evaluations = _clean_evaluations(raw, notes) if len(raw.columns) else \
        pd.DataFrame(columns=list(EVALUATION_COLUMNS))
    runs = None
    runs_path = directory / "runs.csv"
    if runs_path.is_file():
        runs = _read_csv(runs_path)
        if "run_id" in runs.columns:
            runs["run_id"] = runs["run_id"].astype(str)
    budget = _config_value(config, "budget")
    try:
        budget = int(budget) if budget is not None else None
    except (TypeError, ValueError):
        budget = None
    bests = run_bests(evaluations, runs, budget)
    if runs is not None:
        _check_runs(runs, bests, notes)
    else:
        notes.append("no runs.csv yet (the study writes it when every run is done): a run is "
                     "counted complete once it has used its budget" + ("" if budget else
                                                                       ", which config.toml does not give"))
    return Study(directory, name, config, evaluations, runs, budget, bests, notes)


# --------------------------------------------------------------------------- Table 1

@dataclass
class Table1:
    frame: pd.DataFrame           # table1.csv: one row per optimizer
    tests: pd.DataFrame           # table1_tests.csv: the significance tests (trials only)
    markdown: str                 # the table with its footnotes
    trials: bool                  # more than one trial in some cell
    rank_method: str


def _cell_values(bests: pd.DataFrame, optimizer: str, weighting) -> tuple[np.ndarray, pd.DataFrame]:
    w_gf, w_rc = weighting
    cell = bests[(bests["optimizer"] == optimizer) & (bests["w_gf"] == w_gf) & (bests["w_rc"] == w_rc)]
    return cell["best_score"].to_numpy(dtype=float), cell


def table1(study_or_bests, rank_method: str = "dense", alpha: float = ALPHA) -> Table1:
    """The paper's Table 1 from the runs' best scores.

    ``rank_method`` is passed to scipy.stats.rankdata: 'min' (ties share the best rank of
    the group, the next rank is skipped: 1, 2, 2, 4) or 'dense' (1, 2, 2, 3; the numbering
    the paper's Table 1 uses)."""
    bests = study_or_bests.bests if isinstance(study_or_bests, Study) else study_or_bests
    study = study_or_bests if isinstance(study_or_bests, Study) else None
    weightings = sorted({(float(a), float(b)) for a, b in zip(bests["w_gf"], bests["w_rc"])},
                        key=lambda w: (-w[0], w[1]))
    optimizers = _ordered_optimizers(bests["optimizer"])
    cells = {(o, w): _cell_values(bests, o, w) for o in optimizers for w in weightings}
    trials = any(len(values) > 1 for values, _ in cells.values())

    rows = {o: {"optimizer": o} for o in optimizers}
    ranks = {}
    for w in weightings:
        tag = weighting_label(*w)
        present = [o for o in optimizers if len(cells[(o, w)][0])]
        centre = {o: quantile(cells[(o, w)][0], 0.5) for o in present}
        if present:
            ranked = stats.rankdata([centre[o] for o in present], method=rank_method)
            ranks[w] = dict(zip(present, (float(r) for r in ranked)))
        for o in optimizers:
            values, cell = cells[(o, w)]
            row = rows[o]
            row[f"{tag}_score"] = centre.get(o, math.nan)
            row[f"{tag}_rank"] = ranks.get(w, {}).get(o, math.nan)
            row[f"{tag}_trials"] = len(values)
            row[f"{tag}_q25"] = quantile(values, 0.25) if len(values) else math.nan
            row[f"{tag}_q75"] = quantile(values, 0.75) if len(values) else math.nan
            row[f"{tag}_unstable"] = int(np.isinf(values).sum())
            row[f"{tag}_incomplete"] = int((~cell["complete"].astype(bool)).sum()) if len(cell) else 0
            row[f"{tag}_p_holm"] = math.nan
            row[f"{tag}_same_as_best"] = math.nan
    for o in optimizers:
        mine = [ranks[w][o] for w in weightings if o in ranks.get(w, {})]
        rows[o]["mean_rank"] = float(np.mean(mine)) if mine else math.nan
        rows[o]["weightings_ranked"] = len(mine)

    tests, footnotes = [], []
    underpowered: dict[tuple[int, int], list[str]] = {}
    best_of = {}
    for w in weightings:
        present = [o for o in optimizers if len(cells[(o, w)][0])]
        if not present:
            continue
        tag, text = weighting_label(*w), weighting_text(*w)
        # The column's best: rank 1; among tied medians the lower mean rank-score, then order.
        top = [o for o in present if ranks[w][o] == 1.0]
        best = min(top, key=lambda o: (float(np.mean(_rank_data(cells[(o, w)][0]))),
                                       optimizers.index(o)))
        best_of[w] = best
        if not trials:
            continue
        groups = {o: _rank_data(cells[(o, w)][0]) for o in present}
        everything = np.concatenate(list(groups.values()))
        if len(present) >= 2 and len(everything) > len(present):
            h, p = stats.kruskal(*groups.values()) if np.ptp(everything) > 0 else (math.nan, 1.0)
            h, p = float(h), float(p) if not math.isnan(p) else 1.0
            tests.append({"weighting": text, "w_gf": w[0], "w_rc": w[1], "test": "kruskal-wallis",
                          "optimizer": "all", "versus": "", "n": len(everything), "n_best": math.nan,
                          "statistic": h, "p_value": p, "p_holm": math.nan, "same_as_best": math.nan})
            note = f"Kruskal-Wallis across {len(present)} optimizers: H = {h:.3g}, p = {_p_text(p)}"
        else:
            note = "Kruskal-Wallis: needs two optimizers and more than one trial"
        others = [o for o in present if o != best]
        raw_p = []
        for o in others:
            a, b = groups[o], groups[best]
            if np.ptp(np.concatenate((a, b))) == 0:
                u, p = math.nan, 1.0            # identical samples: no evidence of a difference
            else:
                result = stats.mannwhitneyu(a, b, alternative="two-sided")
                u, p = float(result.statistic), float(result.pvalue)
                p = 1.0 if math.isnan(p) else p
            raw_p.append(p)
            tests.append({"weighting": text, "w_gf": w[0], "w_rc": w[1], "test": "mann-whitney-u",
                          "optimizer": o, "versus": best, "n": len(a), "n_best": len(b),
                          "statistic": u, "p_value": p})
        adjusted = holm(raw_p)
        for o, p_adj in zip(others, adjusted):
            rows[o][f"{tag}_p_holm"] = float(p_adj)
            rows[o][f"{tag}_same_as_best"] = bool(p_adj >= alpha)
            for test in tests:
                if test["test"] == "mann-whitney-u" and test["optimizer"] == o and test["weighting"] == text:
                    test["p_holm"] = float(p_adj)
                    test["same_as_best"] = bool(p_adj >= alpha)
        rows[best][f"{tag}_same_as_best"] = True
        pairs = ", ".join(f"{display_name(o)} p = {_p_text(p)}" for o, p in zip(others, adjusted))
        footnotes.append(f"{text}: {note}. Mann-Whitney U (two-sided) against the best, "
                         f"{display_name(best)}, Holm-corrected over {len(others)} comparison(s)"
                         + (f": {pairs}." if pairs else ": no other optimizer."))
        sizes = [len(groups[o]) for o in present]
        needed = _smallest_p_trials(len(others), alpha)
        if others and min(sizes) < needed:
            underpowered.setdefault((min(sizes), needed), []).append(text)

    for (size, needed), texts in underpowered.items():
        footnotes.append(f"{', '.join(texts)}: with {size} trial(s) per optimizer no Holm-corrected "
                         f"Mann-Whitney p-value can fall below {alpha:g} (the smallest two-sided exact "
                         f"p-value is 2 / C(2n, n)); {needed} trials per optimizer are the fewest with "
                         "which a difference can be significant.")

    columns = ["optimizer", "mean_rank", "weightings_ranked"]
    for w in weightings:
        tag = weighting_label(*w)
        columns += [f"{tag}_{k}" for k in ("score", "rank", "trials", "q25", "q75", "unstable",
                                           "incomplete", "p_holm", "same_as_best")]
    frame = pd.DataFrame([rows[o] for o in optimizers], columns=columns)
    test_columns = ["weighting", "w_gf", "w_rc", "test", "optimizer", "versus", "n", "n_best",
                    "statistic", "p_value", "p_holm", "same_as_best"]
    tests = pd.DataFrame(tests, columns=test_columns)

    markdown = _table1_markdown(frame, weightings, optimizers, trials, rank_method, best_of,
                                footnotes, alpha, study)
    return Table1(frame, tests, markdown, trials, rank_method)


def _is_true(value) -> bool:
    return isinstance(value, (bool, np.bool_)) and bool(value)


def _table1_markdown(frame, weightings, optimizers, trials, rank_method, best_of, footnotes,
                     alpha, study) -> str:
    rows_by = frame.set_index("optimizer")
    header = ["Algorithm [mean rank]"] + [weighting_text(*w) for w in weightings]
    body = []
    any_incomplete = any_missing = False
    for o in optimizers:
        row = rows_by.loc[o]
        mean_rank = row["mean_rank"]
        name = f"{display_name(o)} [{mean_rank:.2f}]" if not math.isnan(mean_rank) else display_name(o)
        if row["weightings_ranked"] < len(weightings) and not math.isnan(mean_rank):
            name += f" (over {int(row['weightings_ranked'])} of {len(weightings)})"
            any_missing = True
        cells = [name]
        for w in weightings:
            tag = weighting_label(*w)
            n = int(row[f"{tag}_trials"])
            if n == 0:
                cells.append("n/a")
                any_missing = True
                continue
            score, rank = row[f"{tag}_score"], int(row[f"{tag}_rank"])
            if trials:
                q25, q75 = row[f"{tag}_q25"], row[f"{tag}_q75"]
                spread = "" if math.isinf(q25) else f" [{_bound_text(q25)}-{_bound_text(q75)}]"
                text = f"{_score_text(score)}{spread} (rank {rank})"
                if n != max(int(v) for v in frame[f"{tag}_trials"]):
                    text += f" n={n}"
                unstable = int(row[f"{tag}_unstable"])
                if unstable and n > 1:
                    text += f", {unstable}/{n} unstable"
            else:
                text = f"{_score_text(score)} [{rank}]"
            if best_of.get(w) == o:
                text = f"**{text}**"
            elif trials and _is_true(row[f"{tag}_same_as_best"]):
                text += " †"
            if int(row[f"{tag}_incomplete"]):
                text += " *"
                any_incomplete = True
            cells.append(text)
        body.append(cells)
    parts = [markdown_table(header, body, ["l"] + ["r"] * len(weightings))]
    notes = []
    method = {"min": "tied scores share the best rank of their group and the next rank is skipped "
                     "(1, 2, 2, 4)",
              "dense": "tied scores share a rank and the next rank follows on (1, 2, 2, 3), as in "
                       "the paper's Table 1"}.get(rank_method, f"ranks by scipy's '{rank_method}' method")
    if trials:
        notes.append("Cells: median [interquartile range, 25th-75th percentile] of the best score "
                     "over the trials, and the rank of the median in its column (lower is better); "
                     "beside the name, the mean of the optimizer's ranks.")
        notes.append(f"Bold: the column's best. †: not significantly different from the column's "
                     f"best at alpha = {alpha:g} (two-sided Mann-Whitney U, Holm-corrected).")
    else:
        notes.append("Cells: the run's best score and [its rank in the column] (lower is better); "
                     "beside the name, [the mean of the optimizer's ranks]. Bold: the column's best.")
        notes.append("One trial per optimizer and weighting: each cell is a single run, so no "
                     "significance test is possible; a study with several trials adds medians, "
                     "interquartile ranges and tests.")
    notes.append(f"Ranking: {method}. An unstable result (every evaluated design failed, score "
                 "+inf) ranks last.")
    if any_incomplete:
        notes.append("*: includes a run still in progress (not in runs.csv, budget not used up): "
                     "its best so far.")
    if any_missing:
        notes.append("n/a: no run of this optimizer for this weighting yet; its mean rank is over "
                     "the weightings it has.")
    parts.append("\n".join(f"- {n}" for n in notes))
    if footnotes:
        parts.append("Significance tests:\n\n" + "\n".join(f"- {f}" for f in footnotes))
    return "\n\n".join(parts)


# --------------------------------------------------------------------------- Table 2

# Plain parameter names, so that table2.csv is itself a tunings file (compare, simulate
# --from-csv); the units are in table2.md's header and in the docs.
TABLE2_PARAMETER_COLUMNS = list(design.NAMES)


def table2(study_or_bests) -> pd.DataFrame:
    """The paper's Table 2: per weighting, the run with the lowest best score (ties: the
    first in the paper's optimizer order, then by trial) and its design."""
    bests = study_or_bests.bests if isinstance(study_or_bests, Study) else study_or_bests
    columns = ["weighting", "w_gf", "w_rc", "optimizer", "run_id", "trial", "seed", "best_call",
               "score", "ground_following", "ride_comfort", "penalty",
               *TABLE2_PARAMETER_COLUMNS, "complete"]
    rows = []
    weightings = sorted({(float(a), float(b)) for a, b in zip(bests["w_gf"], bests["w_rc"])},
                        key=lambda w: (-w[0], w[1]))
    for w in weightings:
        group = bests[(bests["w_gf"] == w[0]) & (bests["w_rc"] == w[1])]
        best = group.iloc[int(np.argmin(group["best_score"].to_numpy(dtype=float)))]
        rows.append({
            "weighting": weighting_text(*w), "w_gf": w[0], "w_rc": w[1],
            "optimizer": best["optimizer"], "run_id": best["run_id"], "trial": int(best["trial"]),
            "seed": best["seed"], "best_call": int(best["best_call"]), "score": best["best_score"],
            "ground_following": best["ground_following"], "ride_comfort": best["ride_comfort"],
            "penalty": best["penalty"],
            **{col: best[name] for col, name in zip(TABLE2_PARAMETER_COLUMNS, design.NAMES)},
            "complete": bool(best["complete"]),
        })
    return pd.DataFrame(rows, columns=columns)


def table2_markdown(table: pd.DataFrame) -> str:
    header = ["Weighting", "Algorithm", "Run", "Score", "GF", "RC [m/s^2]",
              *[f"{name} [{UNITS[name]}]" for name in design.NAMES]]
    body = []
    for _, row in table.iterrows():
        unstable = math.isinf(row["score"])
        body.append([row["weighting"], display_name(row["optimizer"]) if not unstable else "(none stable)",
                     row["run_id"] + ("" if row["complete"] else " *"),
                     _score_text(row["score"]),
                     *(("n/a",) * 2 if unstable else (f"{row['ground_following']:.4g}",
                                                      f"{row['ride_comfort']:.4g}")),
                     *(("n/a",) * len(design.NAMES) if unstable else
                       (f"{row[col]:.6g}" for col in TABLE2_PARAMETER_COLUMNS))])
    notes = ["Score = w_gf * GF + w_rc * RC + penalty (damping-ratio constraints), the mean over "
             "the study's terrain seeds; GF is the mean normalized tire-to-ground gap [-], RC the "
             "RMS frame acceleration. Parameters in the design vector's scaled units."]
    if (table["penalty"].fillna(0) > 0).any():
        pen = ", ".join(f"{r['weighting']} {r['penalty']:.4g}" for _, r in table.iterrows()
                        if r["penalty"] > 0 and not math.isinf(r["penalty"]))
        notes.append(f"Penalty included in the score: {pen}.")
    if (~table["complete"].astype(bool)).any():
        notes.append("*: run still in progress; its best so far.")
    return markdown_table(header, body, ["l", "l", "l"] + ["r"] * (3 + len(design.NAMES))) + \
        "\n\n" + "\n".join(f"- {n}" for n in notes)


# --------------------------------------------------------------------------- figures

def best_so_far(evaluations: pd.DataFrame, run_id: str) -> pd.Series:
    """Best score so far at each call 1..last call of a run (index: call)."""
    run = evaluations[evaluations["run_id"] == run_id].sort_values("call")
    series = run.set_index("call")["score"].astype(float).cummin()
    return series.reindex(range(1, int(series.index.max()) + 1)).ffill()


def convergence_histories(study: Study, weighting) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Per optimizer, (calls, best-so-far) of its run, or the median over its trials at each
    call. A trial shorter than the longest (a run still in progress) keeps its last best score
    from its last call on, so that the curve ends at the median Table 1 reports."""
    histories = {}
    for o in study.optimizers:
        runs = study.bests[(study.bests["optimizer"] == o) & (study.bests["w_gf"] == weighting[0])
                           & (study.bests["w_rc"] == weighting[1])]
        if runs.empty:
            continue
        curves = [best_so_far(study.evaluations, run_id) for run_id in runs["run_id"]]
        calls = np.arange(1, max(int(c.index.max()) for c in curves) + 1)
        stacked = np.vstack([c.reindex(calls).ffill().to_numpy(dtype=float) for c in curves])
        if len(curves) == 1:
            best = stacked[0]
            name = display_name(o)
        else:
            best = np.array([quantile(column, 0.5) for column in stacked.T])
            name = f"{display_name(o)} (median of {len(curves)} trials)"
        histories[name] = (calls, best)
    return histories


def _model_constants(config: dict) -> dict[str, float]:
    from .evaluation import ModelConstants
    constants = dataclasses.asdict(ModelConstants())
    model = config.get("model") if isinstance(config.get("model"), dict) else {}
    for key, value in model.items():
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            constants[key] = float(value)
    return constants


def _implied_k1(trace: pd.DataFrame, ramp: float) -> float:
    x1 = trace["x1"].to_numpy(dtype=float)
    multiplier = np.exp(-ramp * (x1 + 1.0)) + np.exp(ramp * x1) + 1.0
    ratio = trace["k1_mod"].to_numpy(dtype=float) / multiplier
    ratio = ratio[np.isfinite(ratio)]
    return float(np.median(ratio)) if ratio.size else math.nan


def _trace_figures(study: Study, best: pd.DataFrame, out: Path, notes: list[str]) -> list[tuple[str, list[Path]]]:
    from . import plots
    constants = _model_constants(study.config)
    figures = []
    traces_dir = study.directory / "traces"
    for _, row in best.iterrows():
        tag, text = weighting_label(row["w_gf"], row["w_rc"]), row["weighting"]
        if math.isinf(row["score"]):
            continue
        files = sorted(traces_dir.glob(f"best_{tag}_seed*.csv")) if traces_dir.is_dir() else []
        if not files:
            notes.append(f"no trace of the best {text} design in traces/ (best_{tag}_seed<N>.csv; the "
                         "study writes them when it finishes): its run figures are skipped")
            continue
        x = [row[col] for col in TABLE2_PARAMETER_COLUMNS]
        params = {**constants, **design.to_fmu_parameters(x)}
        for path in files:
            seed = path.stem.rsplit("_seed", 1)[-1]
            try:
                trace = pd.read_csv(path)
                if "x1" in trace and "k1_mod" in trace:
                    k1 = _implied_k1(trace, constants.get("ramp_rate", 10.0))
                    if not math.isclose(k1, params["k1"], rel_tol=1e-3):
                        notes.append(f"{path.name}: the trace's spring rate ({k1 / 1000:.4g} kN/m) is not "
                                     f"the best {text} design's ({params['k1'] / 1000:.4g} kN/m); the "
                                     "trace is of another design (written before the current best?)")
                stem = f"best_{tag}_seed{seed}"
                title = f"Best {text} ({display_name(row['optimizer'])}, {row['run_id']}), seed {seed}"
                figures.append((f"{text}, seed {seed}", plots.plot_run(trace, params, out, stem, title)))
            except (KeyError, ValueError, OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as error:
                notes.append(f"{path.name}: no figures ({error})")
    return figures


# --------------------------------------------------------------------------- the report

def _write(path: Path, text: str) -> Path:
    path.write_text(text if text.endswith("\n") else text + "\n", encoding="utf-8")
    return path


def _expected_runs(study: Study) -> int | None:
    optimizers = _config_value(study.config, "optimizers")
    weightings = _config_value(study.config, "weightings")
    trials = _config_value(study.config, "trials")
    try:
        count = len(optimizers) if isinstance(optimizers, (list, tuple)) else None
        count = count * len(weightings) if count and isinstance(weightings, (list, tuple)) else None
        return count * int(trials if trials is not None else 1) if count else None
    except (TypeError, ValueError):
        return None


def write_reports(study_dir, rank_method: str = "dense") -> list[Path]:
    """Regenerate every report of the study in ``study_dir/reports/``; returns the paths
    written. Raises NotAStudyError when ``study_dir`` has no evaluations.csv."""
    study = load_study(study_dir)
    out = study.directory / "reports"
    out.mkdir(parents=True, exist_ok=True)
    with naming(out):        # pandas' and matplotlib's failed writes name no file
        return _write_all(study, out, rank_method)


def _write_all(study: Study, out: Path, rank_method: str) -> list[Path]:
    from . import plots
    notes = list(study.notes)
    written: list[Path] = []

    if study.bests.empty:
        text = (f"# Study `{study.name}`\n\nNo objective call recorded yet: evaluations.csv is empty. "
                "Run the study ('python -m orchestrator run') and report again.\n")
        return [_write(out / "summary.md", text)]

    t1 = table1(study, rank_method)
    t1.frame.to_csv(out / "table1.csv", index=False)
    written.append(out / "table1.csv")
    if t1.trials:
        t1.tests.to_csv(out / "table1_tests.csv", index=False)
        written.append(out / "table1_tests.csv")
    title1 = "Table 1: weighted objective values" + (" (median over trials)" if t1.trials else "")
    written.append(_write(out / "table1.md", f"# {study.name}: {title1}\n\n{t1.markdown}"))

    t2 = table2(study)
    t2.to_csv(out / "table2.csv", index=False)
    written.append(out / "table2.csv")
    t2_md = table2_markdown(t2)
    written.append(_write(out / "table2.md", f"# {study.name}: Table 2: best design points\n\n{t2_md}"))

    convergence = []
    for w in study.weightings:
        path = out / f"convergence_{weighting_label(*w)}.png"
        title = f"{study.name}: convergence, weights [GF, RC] = {weighting_text(*w)}"
        convergence.append((weighting_text(*w), plots.plot_convergence(convergence_histories(study, w),
                                                                       path, title)))
    written += [p for _, p in convergence]
    final = t1.frame.set_index("optimizer")[[f"{weighting_label(*w)}_score" for w in study.weightings]]
    final.index = [display_name(o) for o in final.index]
    final.columns = [weighting_text(*w) for w in study.weightings]
    final_path = plots.plot_final_scores(
        final, out / "final_scores.png",
        f"{study.name}: best score per optimizer" + (" (median over trials)" if t1.trials else ""))
    written.append(final_path)
    traces = _trace_figures(study, t2, out, notes)
    written += [p for _, paths in traces for p in paths]

    written.append(_write(out / "summary.md", _summary(study, t1, t2_md, convergence, final_path,
                                                      traces, notes)))
    return written


def _summary(study: Study, t1: Table1, t2_md: str, convergence, final_path, traces, notes) -> str:
    ev, bests = study.evaluations, study.bests
    trials = sorted(set(bests["trial"]))
    lines = [f"# Study `{study.name}`", ""]
    budget = study.budget if study.budget else int(bests["last_call"].max())
    budget_source = "" if study.budget else " (the most calls of any run so far; no budget in config.toml)"
    seeds = _config_value(study.config, "seeds", ("evaluation",))
    lines += [f"- Budget: {budget} objective calls per run{budget_source}",
              "- Weightings [w_gf, w_rc]: " + ", ".join(weighting_text(*w) for w in study.weightings),
              "- Optimizers: " + ", ".join(display_name(o) for o in study.optimizers),
              f"- Trials per optimizer and weighting: {len(trials)}"]
    if isinstance(seeds, list):
        lines.append(f"- Terrain seeds scored per design point: {format_seed_list(seeds)} ({len(seeds)})")
    complete = int(bests["complete"].sum())
    expected = _expected_runs(study)
    status = f"- Runs: {complete} complete, {len(bests) - complete} in progress"
    if expected is not None and expected > len(bests):
        status += f", {expected - len(bests)} not started (of {expected})"
    lines.append(status)
    lines.append("")

    if len(bests) > complete:
        lines += ["## Incomplete runs", "",
                  "These runs have rows in evaluations.csv but are not finished (not in runs.csv, "
                  "budget not used up); the tables use their best so far.", ""]
        lines.append(markdown_table(
            ["Run", "Calls so far", "Best so far"],
            [[r["run_id"], f"{r['calls']}" + (f" of {study.budget}" if study.budget else ""),
              _score_text(r["best_score"])] for _, r in study.incomplete.iterrows()],
            ["l", "r", "r"]))
        lines.append("")

    lines += ["## Table 1: weighted objective values", "", t1.markdown, "",
              "## Table 2: best design points", "", t2_md, "", "## Figures", ""]
    lines += [f"- Convergence {text}: [{p.name}]({p.name})" for text, p in convergence]
    lines.append(f"- Final best scores: [{final_path.name}]({final_path.name})")
    for text, paths in traces:
        lines.append(f"- Best design {text}: " + ", ".join(f"[{p.stem.rsplit('_', 1)[-1]}]({p.name})"
                                                         for p in paths))
    lines += ["", "## Calls", ""]
    cached = ev["cached"] if "cached" in ev else pd.Series(False, index=ev.index)
    failed = ev["failed"] if "failed" in ev else np.isinf(ev["score"])
    distinct = int(ev.drop_duplicates(list(design.NAMES)).shape[0])
    reason = ev["reason"].fillna("").astype(str) if "reason" in ev else pd.Series("", index=ev.index)
    unphysical = reason.str.startswith("unphysical")
    lines += [f"- Objective calls: {len(ev)}",
              f"- Distinct design points: {distinct} (over the whole study)",
              f"- Simulated points (calls not answered from the cache): {int((~cached & ~unphysical).sum())}",
              f"- Failed calls (score +inf): {int(failed.sum())}"
              + (f", of which {int(unphysical.sum())} unphysical (sign constraints, not simulated)"
                 if unphysical.any() else "")]
    if "wall_time" in ev:
        lines.append(f"- Wall time of the calls: {float(ev['wall_time'].fillna(0).sum()):.1f} s")
    if study.runs is not None and {"distinct_points", "simulated_points"} <= set(study.runs.columns):
        runs = study.runs
        lines.append(f"- Per run (runs.csv): distinct points {int(runs['distinct_points'].sum())}, "
                     f"simulated points {int(runs['simulated_points'].sum())} in total")
    if "reason" in ev and failed.any():
        # Group reasons that differ only in their numbers ("k2 = -5.4 must be > 0").
        reasons = ev.loc[failed, "reason"].fillna("").astype(str).str.slice(0, 160)
        reasons = reasons.str.replace(r"-?\b\d+(?:\.\d+)?(?:e[-+]?\d+)?\b", "#", regex=True)
        counts = reasons.value_counts().head(5)
        lines += ["", "Most frequent failure reasons (# stands for a number):", ""]
        lines += [f"- {count} x {reason or '(no reason recorded)'}" for reason, count in counts.items()]
    if notes:
        lines += ["", "## Notes", ""] + [f"- {n}" for n in notes]
    return "\n".join(lines) + "\n"
