"""Nelder-Mead simplex method (book Alg. 7.7)."""

from __future__ import annotations

import numpy as np

from ._common import evaluate, initial_population, positive_float, start_point, step_vector


def nms(x0, rng, *, step=None, alpha=1.0, beta=2.0, gamma=0.5, initial_simplex=None):
    """Nelder-Mead from the paper's random start simplex, forever.

    step: scale of the start simplex: x0 plus n points x0 + step .* u, u uniform in [-1, 1]^n.
    alpha, beta, gamma: reflection, expansion, contraction (book: 1, 2, 0.5). The shrink moves
        every point but the best halfway to it, as in the book.
    initial_simplex: optional explicit (n + 1, n) start simplex, used instead of the random one
        (then rng is not used).

    Batches: the start simplex (n + 1 points) and a shrink (n points) are each one batch; every
    other call is one point. The book's stop on the spread of the simplex scores is replaced by
    the caller's budget. Sorting is stable, so +inf vertices sort last in their order.
    """
    x = start_point(x0)
    n = x.size
    alpha = positive_float(alpha, "alpha")
    beta = positive_float(beta, "beta")
    gamma = positive_float(gamma, "gamma")
    if initial_simplex is None:
        S = initial_population(x, step_vector(step, n), n + 1, rng)
    else:
        S = np.array(initial_simplex, dtype=float)
        if S.shape != (n + 1, n) or not np.all(np.isfinite(S)):
            raise ValueError(f"initial_simplex must be a finite ({n + 1}, {n}) array, got shape {S.shape}")

    y_arr = yield from evaluate(S)
    while True:
        p = np.argsort(y_arr, kind="stable")  # lowest to highest
        S, y_arr = S[p], y_arr[p]
        xl, yl = S[0].copy(), y_arr[0]  # lowest
        xh, yh = S[-1].copy(), y_arr[-1]  # highest
        ys = y_arr[-2]  # second-highest
        xm = S[:-1].mean(axis=0)  # centroid of all but the worst
        xr = xm + alpha * (xm - xh)  # reflection
        yr, = yield from evaluate(xr)

        if yr < yl:  # reflection beats the best: try going further
            xe = xm + beta * (xr - xm)  # expansion
            ye, = yield from evaluate(xe)
            S[-1], y_arr[-1] = (xe, ye) if ye < yr else (xr, yr)
        elif yr >= ys:  # reflection no better than the second worst: contract
            if yr < yh:
                xh, yh = xr, yr
                S[-1], y_arr[-1] = xr, yr
            xc = xm + gamma * (xh - xm)  # contraction toward the (possibly new) worst
            yc, = yield from evaluate(xc)
            if yc > yh:  # contraction failed: shrink everything toward the best
                S[1:] = (S[1:] + xl) / 2
                y_arr[1:] = yield from evaluate(S[1:])
            else:
                S[-1], y_arr[-1] = xc, yc
        else:
            S[-1], y_arr[-1] = xr, yr
