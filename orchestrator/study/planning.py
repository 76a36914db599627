"""Planning a study: its optimizer runs and the search each one makes.

A *run* is one optimizer on one weighting in one trial, with its own random seed; the
study's canonical order (optimizer, weighting, trial) names and orders them everywhere.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import design
from ..optimizers import BudgetedSearch, SearchSpace, normalized_space, search_options

PAPER_ORDER = ("ccd", "gps", "nms", "asa", "cma", "pso", "firefly")
PRESET_KEY = "hyperparameters"   # [optimizers] hyperparameters = "paper" | "tuned"


@dataclass(frozen=True)
class RunSpec:
    """One optimizer run of the study."""
    optimizer: str
    weights: tuple[float, float]
    trial: int
    random_seed: int           # the optimizer's (the CSV column `seed`), not a terrain seed
    hyperparameters: dict

    @property
    def run_id(self) -> str:
        return f"{self.optimizer}_w{self.weights[0]:g}-{self.weights[1]:g}_t{self.trial}"


def runs_of(c: dict) -> list[RunSpec]:
    """Every (optimizer, weighting, trial), in the study's canonical order."""
    s = c["study"]
    return [RunSpec(name, tuple(w), trial, s["seed"] + trial, c["optimizers"][name])
            for name in s["optimizers"] for w in s["weightings"] for trial in range(s["trials"])]


def search_space(c: dict) -> SearchSpace | None:
    """The normalized space of the ``tuned`` preset: the [constraints] bounds mapped to [0, 1],
    the other coordinates measured in the paper's steps; None for ``paper``."""
    if c["optimizers"][PRESET_KEY] == "paper":
        return None
    bounds = c["constraints"]["bounds"]
    lower = [bounds.get(name, [math.nan])[0] for name in design.NAMES]
    upper = [bounds.get(name, [math.nan, math.nan])[1] for name in design.NAMES]
    return normalized_space(design.PAPER_STEP, lower, upper)


def search_of(c: dict, spec: RunSpec) -> BudgetedSearch:
    """The search of one run of the study, as its config and preset describe it."""
    return BudgetedSearch(spec.optimizer, np.array(c["study"]["start"]), budget=c["study"]["budget"],
                          seed=spec.random_seed, **search_options(c["optimizers"][PRESET_KEY], search_space(c)),
                          **spec.hyperparameters)
