"""Firefly algorithm (book Alg. 9.13)."""

from __future__ import annotations

import math

import numpy as np

from ._common import evaluate, initial_population, positive_int, start_point, step_vector


def firefly(x0, rng, *, step=None, population=12, beta=1.0, alpha=0.1, gamma=1.0):
    """Fireflies from the paper's random start population, forever.

    step: scale of the start population: x0 plus population - 1 points x0 + step .* u.
    population: number of fireflies p; one sweep costs 2 p^2 calls, so the default 12 (576
        calls for two sweeps) is the largest p for which two full sweeps fit in 640 calls.
    beta: attraction (book: 1); alpha: random walk scale (book: 0.1);
    gamma: brightness(r) = exp(-gamma r^2) (book: gamma = 1).

    For every ordered pair (a, b), a over the outer loop and b the inner one (a == b included,
    as in the book), yield the batch [x_b, x_a]: the book's ``f(b) < f(a)``, two calls, most of
    them repeats. If b is brighter, a moves toward b plus alpha * N(0, I) (the normal draw is
    made only then). Positions change inside the loop, so pairs cannot be batched further.
    """
    x = start_point(x0)
    n = x.size
    p = positive_int(population, "population", 1)
    beta, alpha, gamma = float(beta), float(alpha), float(gamma)

    P = initial_population(x, step_vector(step, n), p, rng)
    while True:
        for ia in range(p):
            for ib in range(p):
                yb, ya = yield from evaluate(P[[ib, ia]])
                if yb < ya:
                    r = np.linalg.norm(P[ib] - P[ia])
                    P[ia] += beta * math.exp(-gamma * r**2) * (P[ib] - P[ia]) + alpha * rng.standard_normal(n)
