"""BudgetedSearch, minimize, the registry, reproducibility, replay and +inf handling."""

import math

import numpy as np

from orchestrator.design import PAPER_STEP
import pytest

from orchestrator.optimizers import (
    ALGORITHMS,
    BudgetedSearch,
    check_hyperparameters,
    default_hyperparameters,
    evaluate,
    minimize,
)

from _optimizer_testkit import ALL, STOCHASTIC, X0, paper_hyper, shifted_rosenbrock, sphere


def run(search, f):
    while (batch := search.ask()) is not None:
        search.tell([f(x) for x in batch])
    return search


# --- budget -------------------------------------------------------------------------------
@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("budget", [1, 7, 640])
def test_stops_at_exactly_the_budget(name, budget):
    search = BudgetedSearch(name, X0, budget=budget, seed=2, **paper_hyper(name))
    asked = 0
    while (batch := search.ask()) is not None:
        assert 1 <= batch.shape[0] <= search.remaining
        asked += batch.shape[0]
        search.tell([shifted_rosenbrock(x) for x in batch])
    assert search.done and search.calls == budget == asked
    assert len(search.history) == budget and search.history.x.shape == (budget, 8)
    assert list(search.history.call) == list(range(1, budget + 1))
    assert search.ask() is None
    with pytest.raises(RuntimeError):
        search.tell([0.0])


def test_zero_budget_and_argument_checks():
    search = BudgetedSearch("gps", X0, budget=0)
    assert search.done and search.ask() is None and search.best_f == math.inf
    assert np.array_equal(search.best_x, X0)
    with pytest.raises(ValueError):
        BudgetedSearch("gps", X0, budget=-1)
    with pytest.raises(ValueError):
        BudgetedSearch("gps", X0, seed=1.5)
    with pytest.raises(ValueError):
        BudgetedSearch("gps", [1.0, np.nan])
    search = BudgetedSearch("cma", X0, budget=20)
    with pytest.raises(ValueError):
        search.tell([1.0, 2.0])  # the batch has 11 points


def test_ask_twice_returns_same_batch_and_truncates():
    search = BudgetedSearch("cma", X0, budget=15, seed=0)
    a, b = search.ask(), search.ask()
    assert np.array_equal(a, b) and a.shape == (11, 8)
    search.tell([sphere(x) for x in a])
    assert search.ask().shape == (4, 8)  # the second generation cut to the last 4 calls


def test_history_best_and_distinct():
    search = run(BudgetedSearch("ccd", X0, budget=200), sphere)
    h = search.history
    assert search.best_f == h.f.min() and np.array_equal(search.best_x, h.x[np.argmin(h.f)])
    distinct = {row.tobytes() for row in h.x}
    assert search.n_distinct == len(distinct) < 200  # each line search repeats its start point
    calls, x, y = next(iter(h))
    assert calls == 1 and np.array_equal(x, X0) and y == sphere(X0)


def test_minimize_result():
    res = minimize(sphere, X0, "gps", budget=50, seed=3, step=PAPER_STEP)
    assert res.calls == 50 and len(res.history) == 50 and res.algorithm == "gps" and res.seed == 3
    assert res.best_f == sphere(res.best_x) == res.history.f.min()
    assert res.n_distinct == len({row.tobytes() for row in res.history.x})
    assert res.hyperparameters == {"step": PAPER_STEP, "reduction": 0.5, "order": "alternating"}


def test_custom_generator_function():
    def two_points(x0, rng, *, shift=1.0):
        ys = yield from evaluate([x0, x0 + shift])
        yield np.array([x0 - shift if ys[1] > ys[0] else x0 + 2 * shift])

    res = minimize(lambda x: float(np.sum(x)), [0.0, 0.0], two_points, budget=10, shift=0.5)
    assert res.calls == 3 and res.best_f == -1.0  # the generator ended before the budget
    with pytest.raises(ValueError, match="shift"):
        BudgetedSearch(two_points, [0.0], shfit=2.0)


# --- registry -----------------------------------------------------------------------------
def test_registry_and_defaults():
    assert set(ALGORITHMS) == {"ccd", "gps", "nms", "asa", "cma", "pso", "firefly"}
    assert default_hyperparameters("gps") == {"step": None, "reduction": 0.5, "order": "alternating"}
    assert default_hyperparameters("asa") == {"step": None, "t0": 1000.0, "ns": 20, "nt": 2, "gamma": 0.85, "c": 2.0}
    assert default_hyperparameters("cma")["sigma"] == 0.8
    assert default_hyperparameters("ccd")["s"] == 0.2 and default_hyperparameters("ccd")["k"] == 2.0
    assert default_hyperparameters("ccd")["line_search_calls"] == 20
    assert default_hyperparameters("pso")["population"] == 20
    assert default_hyperparameters("firefly")["population"] == 12
    assert PAPER_STEP.tolist() == [2.0, 2.0, 0.5, 0.5, 0.5, 0.5, 1.0, 1.0]


def test_check_hyperparameters():
    assert check_hyperparameters("pso", {"population": 10})["population"] == 10
    with pytest.raises(ValueError) as err:
        check_hyperparameters("gps", {"reductoin": 0.3})
    assert "'reductoin'" in str(err.value) and "step, reduction, order" in str(err.value)
    with pytest.raises(ValueError, match="unknown algorithm"):
        check_hyperparameters("simplex", {})
    with pytest.raises(ValueError, match="population"):
        BudgetedSearch("cma", X0, population=5)


def test_overrides_reach_the_algorithm():
    assert BudgetedSearch("pso", X0, population=10).ask().shape == (10, 8)
    assert BudgetedSearch("cma", X0, m=6).ask().shape == (7, 8)
    with pytest.raises(ValueError):
        BudgetedSearch("gps", X0, step=[1.0, 2.0])  # wrong length: fails at construction
    with pytest.raises(ValueError):
        BudgetedSearch("asa", X0, nt=0)


# --- reproducibility and replay -----------------------------------------------------------
@pytest.mark.parametrize("name", ALL)
def test_same_seed_same_history(name):
    a = minimize(shifted_rosenbrock, X0, name, budget=300, seed=11, **paper_hyper(name)).history
    b = minimize(shifted_rosenbrock, X0, name, budget=300, seed=11, **paper_hyper(name)).history
    assert np.array_equal(a.x, b.x) and np.array_equal(a.f, b.f)


@pytest.mark.parametrize("name", STOCHASTIC)
def test_different_seeds_differ(name):
    a = minimize(shifted_rosenbrock, X0, name, budget=100, seed=1, **paper_hyper(name)).history
    b = minimize(shifted_rosenbrock, X0, name, budget=100, seed=2, **paper_hyper(name)).history
    assert not np.array_equal(a.x, b.x)


@pytest.mark.parametrize("name", ALL)
def test_replay_reproduces_the_asks(name):
    hyper = paper_hyper(name)
    recorded = minimize(shifted_rosenbrock, X0, name, budget=640, seed=5, **hyper).history

    # Manual replay: feed the saved scores through tell() and compare every ask.
    fresh = BudgetedSearch(name, X0, budget=640, seed=5, **hyper)
    used = 0
    while (batch := fresh.ask()) is not None:
        k = batch.shape[0]
        assert np.array_equal(batch, recorded.x[used : used + k])
        fresh.tell(recorded.f[used : used + k])
        used += k
    assert used == 640 and np.array_equal(fresh.history.x, recorded.x)

    # Resume: replay part of the scores (checked against the points), then go on evaluating.
    resumed = BudgetedSearch(name, X0, budget=640, seed=5, **hyper)
    n_used = resumed.replay(recorded.f[:333], points=recorded.x[:333])
    assert n_used <= 333 and resumed.calls == n_used
    run(resumed, shifted_rosenbrock)
    assert np.array_equal(resumed.history.x, recorded.x) and resumed.best_f == recorded.f.min()


def test_replay_detects_divergence():
    recorded = minimize(sphere, X0, "nms", budget=50, seed=0, step=PAPER_STEP).history
    other = BudgetedSearch("nms", X0, budget=50, seed=1, step=PAPER_STEP)
    with pytest.raises(ValueError, match="diverged"):
        other.replay(recorded.f, points=recorded.x)


# --- +inf and NaN -------------------------------------------------------------------------
def half_space(x):
    """+inf on the half-space x[0] < 5.5, which cuts through the start region (X0[0] = 6)
    and hides the sphere's minimum; the constrained minimum is 30.25 + 0 elsewhere."""
    return float(np.sum(x**2)) if x[0] >= 5.5 else math.inf


@pytest.mark.parametrize("name", ALL)
def test_inf_on_half_the_space(name):
    with np.errstate(all="raise"):  # no invalid operation anywhere (inf - inf, 0 * inf, ...)
        res = minimize(half_space, X0, name, budget=640, seed=0, **paper_hyper(name))
    assert np.all(np.isfinite(res.history.x))
    assert np.isinf(res.history.f).any()  # the algorithm did step into the +inf region
    assert math.isfinite(res.best_f) and res.best_f < half_space(X0) and res.best_x[0] >= 5.5


@pytest.mark.parametrize("name", ALL)
def test_nan_scores_are_read_as_inf(name):
    nan_space = lambda x: math.nan if x[0] < 5.5 else float(np.sum(x**2))  # noqa: E731
    a = minimize(nan_space, X0, name, budget=200, seed=0, **paper_hyper(name))
    b = minimize(half_space, X0, name, budget=200, seed=0, **paper_hyper(name))
    assert not np.isnan(a.history.f).any()
    assert np.array_equal(a.history.x, b.history.x) and np.array_equal(a.history.f, b.history.f)


@pytest.mark.parametrize("name", ALL)
def test_all_inf_budget(name):
    with np.errstate(all="raise"):
        res = minimize(lambda x: math.inf, X0, name, budget=640, seed=0, **paper_hyper(name))
    assert res.best_f == math.inf and np.array_equal(res.best_x, X0)  # defined: the first point
    assert np.all(np.isfinite(res.history.x)) and res.calls == 640
