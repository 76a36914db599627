"""Shared test problems and helpers for the optimizer tests."""

import numpy as np

from orchestrator.design import PAPER_STEP


#: The paper's default design point, used as the start point of every test problem.
X0 = np.array([6.0, 20.0, 1.0, 1.0, 1.0, 1.0, 2.0, -2.0])
#: Optimum of the shifted test problems, away from X0 in every coordinate.
X_STAR = np.array([4.0, 17.0, 2.0, 0.5, 1.5, 0.2, 3.0, -1.0])

ALL = ("ccd", "gps", "nms", "asa", "cma", "pso", "firefly")
STOCHASTIC = ("nms", "asa", "cma", "pso", "firefly")
USES_STEP = ("gps", "nms", "asa", "pso", "firefly")


def sphere(x):
    """Sphere centred at the origin: f(X0) = 448."""
    return float(np.sum(np.asarray(x) ** 2))


def shifted_sphere(x):
    return float(np.sum((np.asarray(x) - X_STAR) ** 2))


def shifted_rosenbrock(x):
    """8-D Rosenbrock moved so that its minimum (0) is at X_STAR: f(X0) ~ 3.0e4."""
    z = np.asarray(x) - X_STAR + 1.0
    return float(np.sum(100.0 * (z[1:] - z[:-1] ** 2) ** 2 + (1.0 - z[:-1]) ** 2))


def paper_hyper(name):
    """The study's usual override: the paper's step vector where the algorithm takes one."""
    return {"step": PAPER_STEP} if name in USES_STEP else {}


def drive(gen, f):
    """Run a finite sub-generator (e.g. a line search) to its end with a scalar function of the
    point; return (its return value, the list of points it asked for)."""
    asked = []
    try:
        batch = next(gen)
        while True:
            asked.extend(batch)
            batch = gen.send([f(x) for x in batch])
    except StopIteration as stop:
        return stop.value, asked
