"""Each algorithm on the test problems, and against the structure of the book's listing."""

import math

import numpy as np

from orchestrator.design import PAPER_STEP
import pytest

from orchestrator.optimizers import BudgetedSearch, cma_weights, corana_update, minimize
from orchestrator.optimizers.asa import score_change

from _optimizer_testkit import (
    ALL,
    X0,
    paper_hyper,
    shifted_rosenbrock,
    sphere,
)

# Upper bounds on best_f / f(X0) after 640 calls, for seeds 0, 1, 2. Honest margins: each is
# a few times above the worst ratio observed. sphere: f(X0) = 448; Rosenbrock: f(X0) ~ 3.0e4.
# ASA at the paper's T0 = 1000 is almost a random walk on these scales; Firefly with the book's
# exp(-r^2) brightness barely attracts at the start population's distances and gets 2 sweeps.
MARGINS = {
    "ccd": (1e-6, 1e-3),
    "gps": (1e-6, 1e-3),
    "nms": (0.05, 0.01),
    "asa": (0.9, 0.05),
    "cma": (1e-4, 1e-3),
    "pso": (0.3, 0.02),
    "firefly": (0.97, 0.9),
}


@pytest.mark.parametrize("name", ALL)
@pytest.mark.parametrize("problem", [0, 1], ids=["sphere", "rosenbrock"])
def test_improves_on_start_point(name, problem):
    f = (sphere, shifted_rosenbrock)[problem]
    bound = MARGINS[name][problem]
    for seed in range(3):
        res = minimize(f, X0, name, budget=640, seed=seed, **paper_hyper(name))
        assert res.calls == 640
        assert res.best_f <= bound * f(X0), (seed, res.best_f)
        assert res.best_f == f(res.best_x)
        assert res.best_f == res.history.f.min()


@pytest.mark.parametrize("name", ["cma", "nms"])
def test_tight_tolerance_on_sphere_with_larger_budget(name):
    for seed in range(2):
        res = minimize(sphere, X0, name, budget=2000, seed=seed, **paper_hyper(name))
        assert res.best_f < 1e-8


# --- CCD ----------------------------------------------------------------------------------
def test_ccd_cycles_line_searches_of_20_calls():
    h = minimize(shifted_rosenbrock, X0, "ccd", budget=640).history
    x = X0
    for j in range(32):  # 4 cycles of 8 coordinates
        block = h.x[20 * j : 20 * (j + 1)]
        i = j % 8
        assert np.array_equal(block[0], x)  # each line search starts at the current point
        others = np.delete(block, i, axis=1)
        assert np.all(others == np.delete(x, i))  # and moves along e_i only
        x = block[np.argmin(h.f[20 * j : 20 * (j + 1)])]  # to its best point


def test_ccd_is_deterministic_and_ignores_seed():
    a = minimize(sphere, X0, "ccd", budget=100, seed=0).history
    b = minimize(sphere, X0, "ccd", budget=100, seed=99).history
    assert np.array_equal(a.x, b.x)


# --- GPS ----------------------------------------------------------------------------------
def test_gps_opportunistic_dynamic_ordering_by_hand():
    f = lambda x: (x[0] - 1) ** 2 + (x[1] + 0.5) ** 2  # noqa: E731
    h = minimize(f, [0.0, 0.0], "gps", budget=11).history
    expected = [
        (0, 0),
        (1, 0),  # +e1 improves: move, +e1 stays first
        (2, 0), (0, 0), (1, 1), (1, -1),  # nothing improves (1, -1 ties): halve the steps
        (1.5, 0), (0.5, 0), (1, 0.5), (1, -0.5),  # -e2 improves: it moves to the front
        (1, -1),  # ... and is tried first
    ]
    assert np.array_equal(h.x, np.array(expected, dtype=float))


def test_gps_positive_first_order_and_per_coordinate_steps():
    h = minimize(lambda x: 1.0, X0, "gps", budget=17, step=PAPER_STEP, order="positive_first").history
    deltas = h.x[1:] - X0
    expected = np.vstack([np.diag(PAPER_STEP), -np.diag(PAPER_STEP)])
    assert np.array_equal(deltas, expected)


# --- NMS ----------------------------------------------------------------------------------
def test_nms_start_simplex_and_batches():
    search = BudgetedSearch("nms", X0, budget=640, seed=5, step=PAPER_STEP)
    first = search.ask()
    assert first.shape == (9, 8) and np.array_equal(first[0], X0)
    assert np.all(np.abs(first[1:] - X0) <= np.array(PAPER_STEP))
    while (batch := search.ask()) is not None:
        search.tell([shifted_rosenbrock(x) for x in batch])
    sizes = np.bincount(search.history.batch)
    assert sizes[0] == 9 and set(sizes[1:-1]) <= {1, 8}  # single moves, or a shrink of 8 points


def test_nms_explicit_simplex_is_used():
    S = X0 + np.eye(9, 8)
    h = minimize(sphere, X0, "nms", budget=9, initial_simplex=S).history
    assert np.array_equal(h.x, S)


# --- ASA ----------------------------------------------------------------------------------
def test_corana_update_by_hand():
    v = corana_update(np.ones(3), np.array([20.0, 10.0, 0.0]), np.full(3, 2.0), 20)
    assert np.allclose(v, [3.0, 1.0, 1.0 / 3.0])


def test_asa_score_change_never_nan():
    assert score_change(np.inf, np.inf) == 0.0
    assert score_change(np.inf, 1.0) == np.inf
    assert score_change(1.0, np.inf) == -np.inf
    assert score_change(2.0, 0.5) == 1.5


def test_asa_proposals_move_one_coordinate_in_turn():
    h = minimize(shifted_rosenbrock, X0, "asa", budget=400, seed=3, step=PAPER_STEP).history
    assert np.array_equal(h.x[0], X0)
    for k in range(1, 400):
        # The current point is always an earlier call; proposal k changes coordinate (k-1) % n.
        i = (k - 1) % 8
        current = np.all(np.delete(h.x[:k], i, axis=1) == np.delete(h.x[k], i), axis=1)
        assert current.any(), k
        if k <= 160:  # before the first step update (ns * n = 160 proposals): |move| <= step
            assert np.any(np.abs(h.x[:k][current, i] - h.x[k, i]) <= PAPER_STEP[i]), k


# --- CMA-ES -------------------------------------------------------------------------------
def test_cma_weights_and_constants():
    ws, mu_eff, c_sigma, d_sigma, c_Sigma, c1, c_mu, E = cma_weights(10, 5, 8)
    assert ws[:5].sum() == pytest.approx(1.0) and np.all(np.diff(ws) < 0)
    assert ws[5:].sum() == pytest.approx(-(1 + c1 / c_mu))  # the active variant's negative weights
    assert mu_eff == pytest.approx(1 / np.sum(ws[:5] ** 2))
    assert c_sigma == pytest.approx((mu_eff + 2) / (8 + mu_eff + 5))
    assert E == pytest.approx(np.sqrt(8) * (1 - 1 / 32 + 1 / (21 * 64)))
    passive = cma_weights(10, 5, 8, active=False)[0]
    assert np.all(passive[5:] == 0) and np.array_equal(passive[:5], ws[:5])


def test_cma_generation_batch_is_mean_then_samples():
    search = BudgetedSearch("cma", X0, budget=640, seed=0)
    batch = search.ask()
    assert batch.shape == (11, 8) and np.array_equal(batch[0], X0)  # m = 4 + floor(3 ln 8) = 10
    while (batch := search.ask()) is not None:
        search.tell([sphere(x) for x in batch])
    sizes = np.bincount(search.history.batch)
    assert set(sizes[:-1]) == {11} and sizes[-1] == 640 - 11 * 58
    no_mean = minimize(sphere, X0, "cma", budget=30, evaluate_mean=False).history
    assert set(np.bincount(no_mean.batch)[:-1]) == {10}


# --- PSO ----------------------------------------------------------------------------------
def pso_reference(f, x0, step, p, rng, budget, w=1.0, c1=1.0, c2=1.0):
    """Serial, unbatched PSO exactly as the book's listing (positions drawn like the package)."""
    calls = []

    class Spent(Exception):
        pass

    def F(x):
        if len(calls) == budget:
            raise Spent
        calls.append(np.array(x, dtype=float))
        return f(x)

    n = len(x0)
    xs = [np.array(x0, dtype=float)] + [x0 + step * rng.uniform(-1, 1, n) for _ in range(p - 1)]
    population = [{"x": x.copy(), "v": np.zeros(n), "x_best": x.copy()} for x in xs]
    try:
        x_best, y_best = population[0]["x_best"].copy(), np.inf
        for P in population:
            y = F(P["x"])
            if y < y_best:
                x_best, y_best = P["x"].copy(), y
        while True:
            for P in population:
                r1, r2 = rng.random(n), rng.random(n)
                P["x"] = P["x"] + P["v"]
                P["v"] = w * P["v"] + c1 * r1 * (P["x_best"] - P["x"]) + c2 * r2 * (x_best - P["x"])
                y = F(P["x"])
                if y < y_best:
                    x_best, y_best = P["x"].copy(), y
                if y < F(P["x_best"]):
                    P["x_best"] = P["x"].copy()
    except Spent:
        return np.array(calls)


@pytest.mark.parametrize("population", [10, 20])
def test_pso_batched_sweeps_equal_the_serial_listing(population):
    step = np.array(PAPER_STEP)
    ref = pso_reference(shifted_rosenbrock, X0, step, population, np.random.default_rng(7), 640)
    ours = minimize(shifted_rosenbrock, X0, "pso", budget=640, seed=7, step=PAPER_STEP, population=population)
    assert np.array_equal(ours.history.x, ref)


def test_pso_first_sweep_is_all_repeats():
    search = BudgetedSearch("pso", X0, budget=640, seed=1, step=PAPER_STEP)
    start = search.ask()
    assert start.shape == (20, 8) and np.array_equal(start[0], X0)
    search.tell([sphere(x) for x in start])
    sweep = search.ask()
    assert sweep.shape == (40, 8)
    assert np.array_equal(sweep[0::2], start) and np.array_equal(sweep[1::2], start)  # v = 0
    search.tell([sphere(x) for x in sweep])
    assert search.n_distinct == 20
    later = search.ask()
    assert np.array_equal(later[1::2], start)  # personal bests: re-evaluations of known points


# --- Firefly ------------------------------------------------------------------------------
def firefly_reference(f, x0, step, p, rng, budget, beta=1.0, alpha=0.1):
    calls = []

    def F(x):
        calls.append(np.array(x, dtype=float))
        return f(x)

    n = len(x0)
    pop = [np.array(x0, dtype=float)] + [x0 + step * rng.uniform(-1, 1, n) for _ in range(p - 1)]
    while len(calls) < budget:
        for a in pop:
            for b in pop:
                if F(b) < F(a):
                    r = np.linalg.norm(b - a)
                    # math.exp as in firefly.py: np.exp may differ from it in the last bit, and
                    # over 640 calls that drift would hide or fake a pairing-order difference.
                    a[:] += beta * math.exp(-(r**2)) * (b - a) + alpha * rng.standard_normal(n)
    return np.array(calls[:budget])


def test_firefly_pairs_equal_the_serial_listing():
    step = np.array(PAPER_STEP)
    ref = firefly_reference(shifted_rosenbrock, X0, step, 12, np.random.default_rng(4), 640)
    ours = minimize(shifted_rosenbrock, X0, "firefly", budget=640, seed=4, step=PAPER_STEP)
    assert np.array_equal(ours.history.x, ref)
    sizes = np.bincount(ours.history.batch)
    assert set(sizes) == {2} and len(sizes) == 320


def test_firefly_self_pairs_are_repeats():
    h = minimize(sphere, X0, "firefly", budget=2 * 144, seed=0, step=PAPER_STEP).history
    pairs = h.x.reshape(144, 2, 8)
    assert np.array_equal(pairs[0, 0], X0)
    for k in range(144):
        a, b = divmod(k, 12)
        if a == b:
            assert np.array_equal(pairs[k, 0], pairs[k, 1])
