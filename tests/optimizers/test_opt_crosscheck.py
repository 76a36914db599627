"""Cross-checks against reference implementations (scipy's Nelder-Mead, pycma)."""

import cma  # a test dependency (pyproject [test]): a missing pycma fails, it does not skip
import numpy as np
import pytest
import scipy.optimize

from orchestrator.design import PAPER_STEP

from orchestrator.optimizers import cma_weights, minimize

from _optimizer_testkit import X0, shifted_rosenbrock, shifted_sphere, sphere


def scipy_nelder_mead_calls(f, simplex, maxfev):
    calls = []

    def logged(x):
        calls.append(np.array(x, dtype=float))
        return f(x)

    scipy.optimize.minimize(
        logged,
        simplex[0],
        method="Nelder-Mead",
        options=dict(initial_simplex=simplex, maxfev=maxfev, xatol=0.0, fatol=0.0, adaptive=False),
    )
    return np.array(calls)


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("f", [shifted_sphere, shifted_rosenbrock])
def test_nelder_mead_matches_scipy_call_by_call(f, seed):
    # Same start simplex, same coefficients (scipy's rho=1, chi=2, psi=0.5, sigma=0.5 are the
    # book's alpha, beta, gamma and the halving shrink). With these coefficients the two
    # variants take the same branch in every case but two ties (see the README), so the whole
    # call sequence coincides up to round-off: the formulas are written differently
    # (x_m + (x_m - x_h) vs 2 x_m - x_h, and so on).
    rng = np.random.default_rng(seed)
    simplex = X0 + np.array(PAPER_STEP) * rng.uniform(-1, 1, (9, 8))
    simplex[0] = X0
    ref = scipy_nelder_mead_calls(f, simplex, 640)
    ours = minimize(f, X0, "nms", budget=640, initial_simplex=simplex).history
    assert ref.shape == ours.x.shape == (640, 8)
    assert np.array_equal(ref[:9], ours.x[:9])  # the start simplex, in order
    assert np.max(np.abs(ref - ours.x)) < 1e-8  # every one of the 640 calls
    assert min(f(x) for x in ref) == pytest.approx(ours.f.min(), rel=1e-6, abs=1e-12)


def pycma_best(f, x0, sigma0, budget, seed):
    """pycma with its own defaults, stopped after exactly ``budget`` calls."""
    es = cma.CMAEvolutionStrategy(x0, sigma0, {"seed": seed, "verbose": -9, "tolfun": 0, "tolx": 0, "tolfunhist": 0})
    best, calls = np.inf, 0
    while calls < budget:
        X = es.ask()
        y = [f(x) for x in X[: budget - calls]]
        calls += len(y)
        best = min(best, min(y))
        if len(y) == len(X):
            es.tell(X, y)
    return best


def test_cma_constants_match_pycma_where_the_formulas_agree():
    es = cma.CMAEvolutionStrategy(np.zeros(8), 0.8, {"verbose": -9})
    ws, mu_eff, c_sigma, d_sigma, c_Sigma, c1, c_mu, E = cma_weights(10, 5, 8)
    assert es.popsize == 10 and es.sp.weights.mu == 5
    assert np.allclose(np.asarray(es.sp.weights)[:5], ws[:5], rtol=1e-12)
    assert es.sp.weights.mueff == pytest.approx(mu_eff, rel=1e-12)
    assert es.sp.c1 == pytest.approx(c1, rel=1e-12)
    assert es.sp.cc == pytest.approx(c_Sigma, rel=1e-12)
    assert es.const.chiN == pytest.approx(E, rel=1e-12)
    # Where pycma's (newer) defaults differ from the book's, say so: c_sigma has + 3 instead of
    # + 5 in its denominator, c_mu adds 0.25 in its numerator, and the negative weights follow.
    assert es.adapt_sigma.cs == pytest.approx((mu_eff + 2) / (8 + mu_eff + 3), rel=1e-12)
    assert es.sp.cmu == pytest.approx(min(1 - c1, 2 * (0.25 + mu_eff - 2 + 1 / mu_eff) / (100 + mu_eff)), rel=1e-12)
    assert es.sp.cmu > c_mu


@pytest.mark.parametrize("f, budget", [(sphere, 640), (shifted_rosenbrock, 640), (sphere, 2000)])
def test_cma_reaches_what_pycma_reaches(f, budget):
    # Same problem, start mean and sigma0 = 0.8, same number of calls (ours includes the mean
    # in each generation, 11 calls per generation against pycma's 10). Progress is measured in
    # orders of magnitude gained, log10(f(x0) / best), median over 5 seeds; the two agree
    # within 25 %.
    ours = np.median([minimize(f, X0, "cma", budget=budget, seed=s).best_f for s in range(5)])
    ref = np.median([pycma_best(f, X0, 0.8, budget, seed=s + 1) for s in range(5)])
    progress_ours, progress_ref = np.log10(f(X0) / ours), np.log10(f(X0) / ref)
    assert progress_ours > 1 and progress_ref > 1
    assert 0.8 <= progress_ours / progress_ref <= 1.25, (ours, ref)
