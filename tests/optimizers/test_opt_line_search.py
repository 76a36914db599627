"""bracket_minimum + fibonacci_search, the line search of CCD."""

import math

import numpy as np
import pytest

from orchestrator.optimizers import bracket_minimum, fibonacci_search, line_search
from orchestrator.optimizers.line_search import GOLDEN

from _optimizer_testkit import drive


def fib(k):
    """Fibonacci numbers with F(1) = F(2) = 1."""
    a, b = 1, 1
    for _ in range(k - 1):
        a, b = b, a + b
    return a


def scalar_phi(g):
    """phi(alpha) as the sub-generator the line-search stages expect, over a scalar g."""

    def phi(alpha):
        (y,) = yield np.array([[alpha]])
        return y

    return phi


def run_scalar(gen_fn, g, *args, **kwargs):
    value, asked = drive(gen_fn(scalar_phi(g), *args, **kwargs), lambda p: g(p[0]))
    return value, [p[0] for p in asked]


# Quadratics: (minimizer, curvature). Minimizers near, far, and behind the start alpha = 0.
QUADRATICS = [(0.05, 1.0), (0.37, 3.0), (-0.9, 0.5), (3.3, 2.0), (12.0, 0.1), (-40.0, 1e-3), (0.2, 7.0)]


def test_fibonacci_ratio_matches_fibonacci_numbers():
    # rho_n = 1 / (phi (1 - s^(n+1)) / (1 - s^n)) is F(n) / F(n+1) (Binet's formula).
    s = (1 - math.sqrt(5)) / (1 + math.sqrt(5))
    for n in range(1, 25):
        rho = 1 / (GOLDEN * (1 - s ** (n + 1)) / (1 - s**n))
        assert rho == pytest.approx(fib(n) / fib(n + 1), rel=1e-12)


@pytest.mark.parametrize("n", [2, 3, 5, 10, 17])
@pytest.mark.parametrize("m, c", QUADRATICS[:4])
def test_fibonacci_search_interval_bound(n, m, c):
    a, b = m - 1.7, m + 2.9  # an asymmetric bracket around the minimizer
    (lo, hi), asked = run_scalar(fibonacci_search, lambda t: c * (t - m) ** 2, a, b, n)
    assert len(asked) == n
    # Bound: (1 + eps) (b - a) / F(n + 1), eps = 0.01 (the last step's offset).
    assert hi - lo <= (1 + 0.01) * (b - a) / fib(n + 1) * (1 + 1e-12)
    assert lo <= m <= hi


@pytest.mark.parametrize("m, c", QUADRATICS)
def test_bracket_minimum_brackets_the_minimizer(m, c):
    (lo, hi), asked = run_scalar(bracket_minimum, lambda t: c * (t - m) ** 2, 0.0, s=0.2, k=2.0)
    assert lo < m < hi
    assert asked[0] == 0.0 and asked[1] == pytest.approx(0.2)


@pytest.mark.parametrize("m, c", QUADRATICS)
def test_line_search_within_fibonacci_bound_of_its_calls(m, c):
    g = lambda t: c * (t - m) ** 2  # noqa: E731
    (lo, hi), bracket_calls = run_scalar(bracket_minimum, g, 0.0, s=0.2, k=2.0, max_calls=15)
    n_fib = 20 - len(bracket_calls)
    assert n_fib >= 5

    (x_best, y_best), asked = drive(line_search(np.array([0.0]), np.array([1.0])), lambda p: g(p[0]))
    assert len(asked) == 20  # bracket and Fibonacci share exactly 20 calls
    assert [p[0] for p in asked[: len(bracket_calls)]] == bracket_calls
    # The best point evaluated is within the final Fibonacci interval of the minimizer:
    # |alpha_best - alpha*| <= (1 + eps) (hi - lo) / F(n_fib + 1).
    assert abs(x_best[0] - m) <= (1 + 0.01) * (hi - lo) / fib(n_fib + 1)
    # ... and it is the best of all the points the search asked for.
    assert y_best == min(g(p[0]) for p in asked)
    assert y_best == g(x_best[0])


def test_line_search_moves_along_the_direction_only():
    x = np.array([1.0, -2.0, 3.0])
    d = np.array([0.0, 1.0, 0.0])
    f = lambda p: (p[1] - 0.7) ** 2 + p[0] ** 2 + p[2] ** 2  # noqa: E731
    (x_best, _), asked = drive(line_search(x, d), f)
    asked = np.array(asked)
    assert np.all(asked[:, 0] == 1.0) and np.all(asked[:, 2] == 3.0)
    assert np.array_equal(asked[0], x)  # the first call is the current point itself
    # bracket [1.4, 6.2] (in alpha) after 6 calls, 14 Fibonacci calls: 4.8 * 1.01 / F(15) < 0.008
    assert x_best[1] == pytest.approx(0.7, abs=0.008)


def test_capped_bracket_leaves_calls_to_fibonacci_and_returns_best_point():
    # A strictly decreasing line never closes the bracket: bracketing stops at 15 calls
    # (20 minus min_fibonacci_calls = 5) and Fibonacci gets the last 5.
    g = lambda t: -t  # noqa: E731
    (lo, hi), bracket_calls = run_scalar(bracket_minimum, g, 0.0, s=0.2, k=2.0, max_calls=15)
    assert len(bracket_calls) == 15
    a, b = bracket_calls[-2], bracket_calls[-1]
    assert (lo, hi) == (a, b + (b - a) * 2.0)  # from a to where the next step would probe

    (x_best, y_best), asked = drive(line_search(np.array([0.0]), np.array([1.0])), lambda p: g(p[0]))
    assert len(asked) == 20
    assert x_best[0] == max(p[0] for p in asked)
    assert y_best == -x_best[0]


def test_line_search_keeps_current_point_when_nothing_is_better():
    # All probes are +inf except the start: the search returns the start point, score finite.
    f = lambda p: 1.0 if p[0] == 0.0 else math.inf  # noqa: E731
    (x_best, y_best), asked = drive(line_search(np.array([0.0]), np.array([1.0])), f)
    assert len(asked) == 20
    assert x_best[0] == 0.0 and y_best == 1.0


def test_line_search_rejects_impossible_sharing():
    with pytest.raises(ValueError):
        drive(line_search(np.array([0.0]), np.array([1.0]), calls=6, min_fibonacci_calls=5), lambda p: 0.0)
