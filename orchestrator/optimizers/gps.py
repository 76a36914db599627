"""Generalized pattern search (book Alg. 7.6), opportunistic with dynamic ordering."""

from __future__ import annotations

from ._common import basis, evaluate, positive_float, start_point, step_vector

DIRECTION_ORDERS = ("alternating", "positive_first")


def gps(x0, rng, *, step=None, reduction=0.5, order="alternating"):
    """Pattern search over the directions +/- e_i with one step per coordinate.

    step: initial step vector alpha, applied elementwise (x + alpha .* d); paper: PAPER_STEP.
    reduction: factor gamma applied to alpha when no direction improves (book: 0.5).
    order: initial direction list, "alternating" = [+e1, -e1, +e2, -e2, ...] or
        "positive_first" = [+e1, ..., +en, -e1, ..., -en].
    rng is unused (GPS is deterministic) but kept for the common signature.

    One point per call: the scan stops at the first improvement, so points cannot be batched
    without changing which calls are made. The book's stop on alpha < eps is replaced by the
    caller's budget.
    """
    x = start_point(x0)
    n = x.size
    alpha = step_vector(step, n)
    gamma = positive_float(reduction, "reduction")
    if order == "alternating":
        D = [sign * basis(i, n) for i in range(n) for sign in (1.0, -1.0)]
    elif order == "positive_first":
        D = [sign * basis(i, n) for sign in (1.0, -1.0) for i in range(n)]
    else:
        raise ValueError(f"order must be one of {DIRECTION_ORDERS}, got {order!r}")

    y, = yield from evaluate(x)
    while True:
        improved = False
        for i, d in enumerate(D):
            x_new = x + alpha * d
            y_new, = yield from evaluate(x_new)
            if y_new < y:  # opportunistic: take the first improvement
                x, y, improved = x_new, y_new, True
                D.insert(0, D.pop(i))  # dynamic ordering: the successful direction goes first
                break
        if not improved:
            alpha = alpha * gamma
