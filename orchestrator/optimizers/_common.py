"""Pieces shared by the algorithm generators.

Every algorithm is a generator function ``algo(x0, rng, **hyper)`` that yields a 2-D array of
points, shape (k, n), and is sent back a 1-D array of the k scores. Inside the generators the
call ``ys = yield from evaluate(points)`` stands where the book writes ``ys = f.(points)``.
"""

from __future__ import annotations

import numpy as np



def evaluate(points):
    """Hand ``points`` (one point or a (k, n) batch) to the caller; return their k scores.

    The caller may send any sequence of numbers; a NaN score is read as +inf, so that every
    comparison below has a definite answer.
    """
    batch = np.array(points, dtype=float, ndmin=2)  # a copy: later in-place moves cannot alter it
    scores = yield batch
    scores = np.asarray(scores, dtype=float).reshape(-1)
    if scores.shape[0] != batch.shape[0]:
        raise ValueError(f"expected {batch.shape[0]} scores, got {scores.shape[0]}")
    return np.where(np.isnan(scores), np.inf, scores)


def start_point(x0) -> np.ndarray:
    """The start point as a fresh 1-D float array (finite, at least one coordinate)."""
    x = np.array(x0, dtype=float).reshape(-1)
    if x.size == 0 or not np.all(np.isfinite(x)):
        raise ValueError(f"start point must be a non-empty finite vector, got {x0!r}")
    return x


def step_vector(step, n: int) -> np.ndarray:
    """The per-coordinate step vector: None means ones(n), a scalar is broadcast."""
    if step is None:
        return np.ones(n)
    v = np.array(step, dtype=float).reshape(-1)
    if v.size == 1:
        v = np.full(n, v[0])
    if v.size != n or not np.all(np.isfinite(v)) or np.any(v < 0):
        raise ValueError(f"step must be a non-negative finite scalar or vector of length {n}, got {step!r}")
    return v


def basis(i: int, n: int) -> np.ndarray:
    """Unit vector e_i (book Alg. 7.1), 0-based index."""
    e = np.zeros(n)
    e[i] = 1.0
    return e


def initial_population(x0: np.ndarray, step: np.ndarray, count: int, rng: np.random.Generator) -> np.ndarray:
    """The paper's random start population: x0 itself, then count - 1 points.

    Each coordinate j of a random point is x0[j] + step[j] * u with u uniform in [-1, 1], i.e. a
    uniform random fraction of that coordinate's step with a random sign. One draw of n uniforms
    per point, points in order.
    """
    pop = np.empty((count, x0.size))
    pop[0] = x0
    for j in range(1, count):
        pop[j] = x0 + step * rng.uniform(-1.0, 1.0, x0.size)
    return pop


def positive_int(value, name: str, minimum: int = 1) -> int:
    """Validate an integer hyper-parameter."""
    try:
        ok = not isinstance(value, bool) and int(value) == value and value >= minimum
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def positive_float(value, name: str) -> float:
    """Validate a strictly positive finite real hyper-parameter."""
    try:
        number = float(value)
    except (TypeError, ValueError):
        number = float("nan")
    if not np.isfinite(number) or number <= 0:
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return number
