"""Tunings read from saved results: study folders and design CSV files.

An input is either a study directory (``results/<study>/``: the best run of each weighting
from its runs.csv, or every run) or a CSV file with the eight design columns (one tuning
per row: a study's runs.csv, evaluations.csv or reports/table2.csv, or a hand-written
file). `read_design_csv` is the one reader of a design CSV: a cell that is not a number is
an error naming the file, line and column.
"""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from .. import design
from ..files import quoted_cell, read_csv_exact
from ..problem import numbered_repeats, weighting_text
from ..study.reading import OPTIMIZER_ORDER, load_study
from ..study.folder import StudyFolder

TUNING_COLUMNS = ["label", "source", "run_id", "optimizer", "w_gf", "w_rc", "saved_score",
                  "saved_ground_following", "saved_ride_comfort", *design.NAMES]

# Alternative column names accepted in a CSV input, first match wins.
_SCORE_NAMES = ("saved_score", "score", "best_score")
_GF_NAMES = ("saved_ground_following", "ground_following", "best_ground_following")
_RC_NAMES = ("saved_ride_comfort", "ride_comfort", "best_ride_comfort", "ride_comfort [m/s^2]")


def study_name(directory: Path) -> str:
    """The study's name from its config.toml, else the folder's name."""
    try:
        return StudyFolder(directory).name
    except (OSError, ValueError):
        return Path(directory).resolve().name


def _runs_of_study(directory: Path) -> pd.DataFrame:
    """runs.csv of a study in the tuning columns; from evaluations.csv while none exists."""
    runs_path = directory / "runs.csv"
    if runs_path.is_file():
        try:
            runs = read_csv_exact(runs_path)
        except (pd.errors.EmptyDataError, pd.errors.ParserError, UnicodeDecodeError) as error:
            raise ValueError(f"'{directory}': cannot read runs.csv ({error})") from None
        needed = ["run_id", "optimizer", "w_gf", "w_rc", "best_score", *design.NAMES]
        missing = [c for c in needed if c not in runs.columns]
        if missing:
            raise ValueError(f"'{directory}': runs.csv lacks the column(s) {', '.join(missing)}")
        runs = runs.rename(columns={"best_score": "saved_score",
                                    "best_ground_following": "saved_ground_following",
                                    "best_ride_comfort": "saved_ride_comfort"})
    elif (directory / "evaluations.csv").is_file():
        runs = load_study(directory).bests.rename(columns={
            "best_score": "saved_score", "ground_following": "saved_ground_following",
            "ride_comfort": "saved_ride_comfort"})
    else:
        raise ValueError(f"'{directory}' is a directory but not a study: it has neither runs.csv nor "
                         "evaluations.csv. Give a study directory (made by 'python -m orchestrator run') "
                         f"or a CSV file with the design columns {', '.join(design.NAMES)}")
    if runs.empty:
        raise ValueError(f"'{directory}': the study has no runs yet")
    for column in ("w_gf", "w_rc", "saved_score", *design.NAMES):
        runs[column] = pd.to_numeric(runs[column], errors="coerce")
    runs["saved_score"] = runs["saved_score"].fillna(math.inf)
    runs["run_id"] = runs["run_id"].astype(str)
    runs["optimizer"] = runs["optimizer"].astype(str)
    return runs


def _from_study(directory: Path, all_runs: bool) -> pd.DataFrame:
    name = study_name(directory)
    runs = _runs_of_study(directory)
    order = {o: i for i, o in enumerate(OPTIMIZER_ORDER)}
    runs = runs.assign(_order=runs["optimizer"].map(order).fillna(len(order)))
    runs = runs.sort_values(["w_gf", "w_rc", "_order"], ascending=[False, True, True], kind="stable")
    if not all_runs:
        picked = []
        for _, group in runs.groupby(["w_gf", "w_rc"], sort=False):
            picked.append(group.iloc[int(np.argmin(group["saved_score"].to_numpy(dtype=float)))])
        runs = pd.DataFrame(picked)
    rows = []
    for _, run in runs.iterrows():
        weighting = weighting_text(run["w_gf"], run["w_rc"])
        label = f"{name}: {run['run_id']}" if all_runs else f"{name}: {run['optimizer']} {weighting}"
        rows.append({"label": label, "source": name, "run_id": run["run_id"],
                     "optimizer": run["optimizer"], "w_gf": run["w_gf"], "w_rc": run["w_rc"],
                     "saved_score": run["saved_score"],
                     "saved_ground_following": run.get("saved_ground_following", math.nan),
                     "saved_ride_comfort": run.get("saved_ride_comfort", math.nan),
                     **{n: run[n] for n in design.NAMES}})
    return pd.DataFrame(rows, columns=TUNING_COLUMNS)


def _design_columns(table: pd.DataFrame) -> dict[str, str]:
    """Design parameter -> column: 'k1' or, as in table2.csv, 'k1 [kN/m]'."""
    found = {}
    for name in design.NAMES:
        for column in table.columns:
            text = str(column).strip()
            if text == name or text.startswith(name + " ["):
                found[name] = column
                break
    return found


def _first(table: pd.DataFrame, names) -> pd.Series:
    for name in names:
        if name in table.columns:
            return pd.to_numeric(table[name], errors="coerce")
    return pd.Series(math.nan, index=table.index)


def read_design_csv(path: Path, keep: tuple[str, ...] = ()) -> pd.DataFrame:
    """The tunings of a design CSV, one per row, in TUNING_COLUMNS; the design values read
    back exactly as written (repr round trip), so a study's design scores as it did. The
    columns named in keep follow, as the file has them (empty where it has none)."""
    path = Path(path)
    try:
        table = read_csv_exact(path)
    except pd.errors.EmptyDataError:
        raise ValueError(f"'{path}' is empty: a tunings CSV has a header with the design columns "
                         f"{', '.join(design.NAMES)} and one row per tuning") from None
    except (pd.errors.ParserError, UnicodeDecodeError) as error:
        raise ValueError(f"'{path}' is not a readable CSV file: {error}") from None
    columns = _design_columns(table)
    missing = [n for n in design.NAMES if n not in columns]
    if missing:
        raise ValueError(f"'{path}' lacks the design column(s) {', '.join(missing)}; a tunings CSV "
                         f"names the parameters {', '.join(design.NAMES)} (scaled units: kN/m, "
                         "kN.s/m, m/s), one tuning per row")
    if table.empty:
        raise ValueError(f"'{path}' has a header but no tuning rows")
    raw = table[[columns[n] for n in design.NAMES]]
    values = raw.apply(pd.to_numeric, errors="coerce")
    values.columns = list(design.NAMES)
    bad = values.isna().to_numpy()
    if bad.any():
        row, column = (int(i) for i in np.argwhere(bad)[0])
        cell = raw.iloc[row, column]
        what = "is empty" if pd.isna(cell) else f"has {quoted_cell(cell)}, which is not a number"
        raise ValueError(f"'{path}' line {row + 2}, column {columns[design.NAMES[column]]}: the cell {what}; "
                         f"give the design value in {design.PARAMETERS[column].unit}")
    if "label" in table.columns:
        labels = table["label"].astype(str)
    elif "run_id" in table.columns:
        labels = table["run_id"].astype(str)
    else:
        labels = pd.Series([f"{path.stem} row {i}" for i in range(len(table))], index=table.index)
    out = pd.DataFrame({
        "label": labels, "source": path.stem,
        "run_id": table["run_id"].astype(str) if "run_id" in table.columns else "",
        "optimizer": table["optimizer"].astype(str) if "optimizer" in table.columns else "",
        "w_gf": _first(table, ("w_gf",)), "w_rc": _first(table, ("w_rc",)),
        "saved_score": _first(table, _SCORE_NAMES),
        "saved_ground_following": _first(table, _GF_NAMES),
        "saved_ride_comfort": _first(table, _RC_NAMES),
    })
    for name in design.NAMES:
        out[name] = values[name].to_numpy(dtype=float)
    for name in keep:
        out[name] = table[name] if name in table.columns else ""
    return out[TUNING_COLUMNS + list(keep)]


def load_tunings(inputs, all_runs: bool = False) -> pd.DataFrame:
    """The tunings of the inputs, one row each, with the columns of TUNING_COLUMNS.

    A study directory gives the best run of each weighting from its runs.csv, labelled
    '<study name>: <optimizer> [w_gf, w_rc]' (every run with ``all_runs``, labelled
    '<study name>: <run_id>'). A CSV file gives each of its rows, labelled by its 'label'
    or 'run_id' column, else '<file stem> row N' (N from 0). Labels are made unique."""
    return tunings_and_origins(inputs, all_runs)[0]


def tunings_and_origins(inputs, all_runs: bool = False) -> tuple[pd.DataFrame, list[Path]]:
    """load_tunings, and for each row the input it came from."""
    if isinstance(inputs, (str, os.PathLike)):
        inputs = [inputs]
    inputs = list(inputs)
    if not inputs:
        raise ValueError("nothing to compare: give one or more study directories or tunings CSV files")
    frames, origins = [], []
    for item in inputs:
        path = Path(item)
        if path.is_dir():
            frames.append(_from_study(path, all_runs))
        elif path.is_file():
            frames.append(read_design_csv(path))
        else:
            raise FileNotFoundError(f"'{item}': no such study directory or CSV file")
        origins += [path] * len(frames[-1])
    table = pd.concat(frames, ignore_index=True)
    table["label"] = numbered_repeats(table["label"])
    return table, origins


def parse_weighting(text: str) -> tuple[float, float]:
    """'0.5,0.5' (or '[0.5, 0.5]') -> (0.5, 0.5)."""
    parts = text.strip().strip("[]").split(",")
    try:
        w_gf, w_rc = (float(p) for p in parts)
    except ValueError:
        raise ValueError(f"--weighting {text}: give two weights w_gf,w_rc such as 0.5,0.5") from None
    return w_gf, w_rc


def weightings_of(table: pd.DataFrame) -> list[tuple[float, float]]:
    """The weightings the table's rows name (none without w_gf, w_rc values), in order."""
    pairs = dict.fromkeys(zip(table["w_gf"], table["w_rc"]))
    return [(w_gf, w_rc) for w_gf, w_rc in pairs if pd.notna(w_gf) and pd.notna(w_rc)]


def weightings_text(table: pd.DataFrame) -> str:
    return ", ".join(f"{w_gf:g},{w_rc:g}" for w_gf, w_rc in weightings_of(table))


def pick_tuning(table: pd.DataFrame, where: str, row: str | None, weighting: tuple[float, float] | None) -> pd.Series:
    """One tuning of a table: row N (from 0) of the table, or its lowest saved score ('best'),
    among the rows of one weighting when weighting is given. 'best' over several weightings
    is an error: their scores do not share a scale."""
    if weighting is not None:
        chosen = table[(table["w_gf"] == weighting[0]) & (table["w_rc"] == weighting[1])]
        if chosen.empty:
            raise ValueError(f"{where} has no tuning of weighting {weighting[0]:g},{weighting[1]:g}; its "
                             f"weightings are {weightings_text(table) or 'not given (no w_gf, w_rc columns)'}")
        table, row = chosen, row or "best"
    if row is None:
        if len(table) != 1:
            raise ValueError(f"{where} has {len(table)} rows: choose one with --row N (from 0), --row best "
                             f"or --weighting W")
        return table.iloc[0]
    if row == "best":
        if len(weightings_of(table)) > 1 and weighting is None:
            raise ValueError(f"{where} holds tunings of several weightings ({weightings_text(table)}): their "
                             f"scores do not compare; choose one with --weighting, e.g. --weighting 0.5,0.5")
        scores = table["saved_score"].to_numpy(dtype=float)
        if np.isnan(scores).all():
            raise ValueError(f"{where} has no score column to find the best row by")
        return table.iloc[int(np.nanargmin(scores))]
    try:
        return table.iloc[int(row)]
    except (ValueError, IndexError):
        raise ValueError(f"--row {row}: not a row of {where} (0 to {len(table) - 1}, or best)") from None


def tuning_design(tuning: pd.Series):
    return design.as_vector(tuning[list(design.NAMES)].to_numpy(dtype=float))
