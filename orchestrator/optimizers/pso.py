"""Particle swarm optimization (book Algs. 9.11, 9.12)."""

from __future__ import annotations

import numpy as np

from ._common import evaluate, initial_population, positive_int, start_point, step_vector


def pso(x0, rng, *, step=None, population=20, w=1.0, c1=1.0, c2=1.0):
    """Particle swarm from the paper's random start population, initial velocities zero, forever.

    step: scale of the start population: x0 plus population - 1 points x0 + step .* u.
    population: number of particles (paper: 10 to 20; default 20).
    w, c1, c2: inertia, own-best and global-best coefficients (book: 1, 1, 1).

    Batches: the start population is one batch of p calls. Each sweep is one batch of 2p calls
    [x_1 + v_1, xbest_1, x_2 + v_2, xbest_2, ...]: the book's ``y < f(P.x_best)`` re-evaluates
    each personal best (a repeat call, counted), and every point of the sweep is known at its
    start, since a particle's new position uses only its own velocity. The returned scores are
    then replayed particle by particle in the book's order: draw r1, r2, update the velocity
    with the global best as left by the particles before it, then the global and personal bests.
    """
    x = start_point(x0)
    n = x.size
    p = positive_int(population, "population", 1)
    w, c1, c2 = float(w), float(c1), float(c2)

    X = initial_population(x, step_vector(step, n), p, rng)  # positions
    V = np.zeros((p, n))  # velocities
    X_best = X.copy()  # personal bests (the book keeps points only, not their scores)

    ys = yield from evaluate(X)
    x_best, y_best = X_best[0].copy(), np.inf  # global best
    for i in range(p):
        if ys[i] < y_best:
            x_best, y_best = X[i].copy(), ys[i]

    while True:
        X_next = X + V
        batch = np.empty((2 * p, n))
        batch[0::2], batch[1::2] = X_next, X_best
        scores = yield from evaluate(batch)
        for i in range(p):
            r1, r2 = rng.random(n), rng.random(n)
            X[i] = X_next[i]
            V[i] = w * V[i] + c1 * r1 * (X_best[i] - X[i]) + c2 * r2 * (x_best - X[i])
            y = scores[2 * i]
            if y < y_best:
                x_best, y_best = X[i].copy(), y
            if y < scores[2 * i + 1]:  # the book's y < f(P.x_best)
                X_best[i] = X[i]
