"""The (eta, mu) design map by continuation on r(eta, mu) (issue #17): it matches independent
optimisations at random grid points, its slopes (energy multipliers, envelope theorem) match
central differences of the optimum, and its midpoint checks are what it reports."""

import numpy as np
import pytest

from railsusp_jax.design import CoDesignProblem, Continuation, DesignSpace, Eq17Actuator, optimize
from railsusp_jax.design._actuators import work_ratio_bound
from railsusp_jax.track import make_track


@pytest.fixture(scope="module")
def problem(params, section1):
    t = make_track(np.asarray(section1.distance[:801]), np.asarray(section1.lateral[:801]), name="section1-200m")
    return CoDesignProblem((t,), params, DesignSpace.create(("rho1", "rho2", "rho3", "rho4")))


@pytest.fixture(scope="module")
def dmap(problem):
    return optimize(problem, Continuation(np.linspace(0.1, 0.5, 7), np.linspace(0.0, 0.4, 5), nodes=6))


def test_map_matches_independent_optimisations(problem, dmap):
    rng = np.random.default_rng(1)
    for k in rng.choice(dmap.objective.size, size=3, replace=False):
        i, j = np.unravel_index(k, dmap.objective.shape)
        r = optimize(problem.at(eta=float(dmap.etas[i]), mu=float(dmap.mus[j])))
        assert dmap.objective[i, j] == pytest.approx(r.objective, rel=1e-4), (dmap.etas[i], dmap.mus[j])
    # every grid point is a function of r alone: equal r, equal value; the value falls as r grows
    order = np.argsort(dmap.s.ravel())
    y = dmap.objective.ravel()[order]
    assert np.all(np.diff(y) <= 1e-9 * np.abs(y[1:]))
    assert dmap.s == pytest.approx(work_ratio_bound(dmap.etas[:, None], dmap.mus[None, :]))


def test_reported_error_bound_is_the_largest_accepted_check(dmap):
    acc = [c["relative_error"] for c in dmap.checks if c["accepted"]]
    assert acc and dmap.error_bound == max(acc) <= dmap.tolerance
    assert all(c["relative_error"] > dmap.tolerance or c["regime_change"] for c in dmap.checks if not c["accepted"])
    # the check compares the interpolant of its two neighbours with an independent solve
    c = dmap.checks[0]
    assert abs(c["interpolated"] - c["solved"]) == pytest.approx(c["relative_error"] * abs(c["solved"]))


def test_slope_is_the_energy_multiplier_times_dc_dr(problem, dmap):
    """Envelope theorem, against central differences of the optimum itself (step study)."""
    n = next(nd for nd in dmap.nodes if nd.role == "node" and nd.energy_multiplier > 0.1)
    def y(s):
        return optimize(problem.at(eta=(1 - s) / (1 + s), mu=0.0), x0=n.x).objective
    errs = {h: abs((y(n.s + h) - y(n.s - h)) / (2 * h) - n.slope) / abs(n.slope) for h in (3e-2, 1e-2, 3e-3)}
    assert min(errs.values()) < 2e-3, errs
    # and the wrong sign or a missing factor would fail
    assert abs(n.slope) > 1.0


def test_design_map_refuses_a_nonzero_budget(problem):
    with pytest.raises(ValueError, match="budget: a design map needs the energy budget 0"):
        optimize(problem.at(budget=1.0), Continuation([0.2], [0.1]))


def test_eq17_map_runs_along_one_minus_mu(problem):
    """eq (17) energy W = E+ - (1 - mu) E-: the map's path is s = 1 - mu (eta plays no part)."""
    p17 = CoDesignProblem(problem.tracks, problem.p, DesignSpace.create(("rho1", "rho2", "rho3", "rho4", "c_eq")),
                          actuator=Eq17Actuator())
    m = optimize(p17, Continuation([0.35], np.linspace(0.0, 0.3, 4), nodes=3))
    assert m.axis == "1-mu" and m.s == pytest.approx(1.0 - m.mus[None, :])
    r = optimize(p17.at(mu=float(m.mus[2])))
    assert m.objective[0, 2] == pytest.approx(r.objective, rel=1e-4)
    assert np.all(np.diff(m.objective[0]) >= -1e-9 * np.abs(m.objective[0, 1:]))  # more loss, no better ride
    with pytest.raises(ValueError, match="etas: .*does not depend on eta"):
        optimize(p17, Continuation([0.2, 0.3], [0.1]))
