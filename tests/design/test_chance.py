"""The chance constraint "quantile:Q" (issue #26): its binomial arithmetic against scipy.stats.binom,
the refusal of too few realisations, and the smoothed order statistic (bound and gradient)."""

import jax
import numpy as np
import pytest
import scipy.stats

from railsusp_jax.design import CoDesignProblem
from railsusp_jax.design._chance import (allowed_violations, binomial_quantile, clopper_pearson_lower,
                                         min_realisations, smooth_order_statistic)
from railsusp_jax.design._problem import parse_energy_constraint
from railsusp_jax.studies import TrackClass
from tests._helpers import best_fd_error, fd_step_study

CASES = [(n, q, b) for n in (30, 128, 299, 1000) for q in (0.5, 0.95, 0.99) for b in (0.01, 0.05)]


@pytest.mark.parametrize("n,q,beta", CASES)
def test_allowed_violations_is_the_largest_r_of_the_binomial_bound(n, q, beta):
    r = allowed_violations(n, q, beta)
    if r is None:
        assert scipy.stats.binom.cdf(0, n, 1 - q) > beta
        assert n < min_realisations(q, beta)
    else:
        assert scipy.stats.binom.cdf(r, n, 1 - q) <= beta < scipy.stats.binom.cdf(r + 1, n, 1 - q)


@pytest.mark.parametrize("q", [0.5, 0.8, 0.9, 0.95, 0.99, 0.995])
@pytest.mark.parametrize("beta", [0.01, 0.05, 0.1])
def test_min_realisations_is_the_least_n_with_q_to_the_n_below_beta(q, beta):
    n = min_realisations(q, beta)
    assert scipy.stats.binom.cdf(0, n, 1 - q) <= beta < scipy.stats.binom.cdf(0, n - 1, 1 - q)
    assert allowed_violations(n, q, beta) == 0 and allowed_violations(n - 1, q, beta) is None


@pytest.mark.parametrize("n,p", [(128, 0.99), (128, 0.95), (64, 0.9), (500, 0.3)])
def test_binomial_quantile_and_clopper_pearson_against_scipy(n, p):
    assert binomial_quantile(0.01, n, p) == scipy.stats.binom.ppf(0.01, n, p)
    for k in (1, n // 2, n - 3, n):
        lo = clopper_pearson_lower(k, n, 0.99)
        assert scipy.stats.binom.sf(k - 1, n, lo) == pytest.approx(0.01, rel=1e-9)  # P(X >= k; lo) = 1 %
    assert clopper_pearson_lower(0, n) == 0.0


def test_too_few_realisations_are_refused_naming_the_minimum(params):
    tracks = TrackClass("german-low", 16, 150.0).training()
    with pytest.raises(ValueError, match=r"quantile:0.99 at confidence 0.95 \(beta 0.05\) needs at least 299 "
                                         r"realisations, got 16"):
        CoDesignProblem(tuple(tracks), params, "rho", batch_tracks=True, energy_constraint="quantile:0.99")
    with pytest.raises(ValueError, match="needs at least 90 realisations"):
        CoDesignProblem(tuple(tracks), params, "rho", energy_constraint="quantile:0.95:beta=0.01")
    ok = CoDesignProblem(tuple(tracks), params, "rho", energy_constraint="quantile:0.8")  # min 14 at 0.95
    assert ok.allowed_violations == allowed_violations(16, 0.8, 0.05)


@pytest.mark.parametrize("spec", ["quantile:1", "quantile:0.9:beta=0.7", "quantile:0.9:alpha=0.1",
                                  "gaussian:0.9:beta=0.1", "median", "quantile:x"])
def test_bad_energy_constraints_are_refused(spec):
    with pytest.raises(ValueError, match="energy_constraint"):
        parse_energy_constraint(spec)


@pytest.mark.parametrize("r", [0, 1, 4])
def test_smoothed_order_statistic_bounds_the_exact_one(r):
    rng = np.random.default_rng(r)
    for _ in range(8):
        w = rng.normal(size=40) * 0.01
        w[:3] = w[3] + rng.uniform(0, 2e-4, 3)  # a bunch at the top
        t = float(smooth_order_statistic(w, r))
        exact = np.sort(w)[::-1][r]
        # (to round-off) an upper bound, conservative by at most h ln((2r+1)(2(N-r)-1)) (the module docstring's bound, N = 40)
        assert exact - 1e-15 <= t <= exact + 2e-4 * np.log((2 * r + 1) * (2 * (40 - r) - 1)) + 1e-12


@pytest.mark.parametrize("r", [0, 2])
def test_smoothed_order_statistic_gradient_matches_central_differences(r):
    w = np.random.default_rng(7).normal(size=30) * 0.01
    g = np.asarray(jax.grad(lambda v: smooth_order_statistic(v, r))(w))
    assert g.sum() == pytest.approx(1.0, abs=1e-12) and (g >= 0).all()
    jf = np.asarray(jax.jacfwd(lambda v: smooth_order_statistic(v, r))(w))
    np.testing.assert_allclose(jf, g, rtol=1e-10, atol=1e-14)
    top = np.argsort(w)[::-1][: r + 3]
    for i in top:  # the entries with weight; the others are ~0 in both
        def f(t, i=i):
            z = w.copy()
            z[i] = t
            return float(smooth_order_statistic(z, r))
        study = fd_step_study(f, w[i], steps=(1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6))
        assert best_fd_error(g[i], study, floor=1e-6) < 1e-6, (i, g[i], study)
