"""Two facts the design maps build on (issue #17), asserted on their own:

- the linear closed loop's mechanical works scale with the square of the track amplitude, so A+/A- (and
  with it whether a design is self-powered) does not depend on the track's level;
- with the ideal actuator W <= 0 is exactly A+/A- <= r(eta, mu) = (1 - mu)(1 - eta)/(1 + eta), so two
  (eta, mu) pairs with the same r have the same best ride and the same optimal design.
"""

import numpy as np
import pytest

from railsusp_jax.control import K_O_RHO
from railsusp_jax.design import CoDesignProblem, DesignSpace, optimize
from railsusp_jax.metrics import eq14_from_works
from railsusp_jax.studies import lqr_study
from railsusp_jax.track import make_track


def _r(eta, mu):
    return (1 - mu) * (1 - eta) / (1 + eta)


def test_works_scale_with_the_square_of_the_amplitude(params, short_track):
    base = lqr_study(params, short_track, np.asarray(K_O_RHO))
    for c in (0.37, 2.9):
        t = make_track(np.asarray(short_track.distance), c * np.asarray(short_track.lateral), name="scaled")
        s = lqr_study(params, t, np.asarray(K_O_RHO))
        for k in ("A_plus", "A_minus"):
            assert float(s[k]) == pytest.approx(c**2 * float(base[k]), rel=1e-10), (c, k)
        assert float(s["A_plus"]) / float(s["A_minus"]) == pytest.approx(
            float(base["A_plus"]) / float(base["A_minus"]), rel=1e-10)
        assert float(s["yca"]) == pytest.approx(c * float(base["yca"]), rel=1e-10)


def test_self_powered_iff_work_ratio_below_r(params, short_track):
    s = lqr_study(params, short_track, np.asarray(K_O_RHO))
    ratio = float(s["A_plus"]) / float(s["A_minus"])
    for eta, mu in ((0.2, 0.0), (0.35, 0.0), (0.3, 0.1), (0.1, 0.4), (0.45, 0.05)):
        W = float(eq14_from_works(s["A_plus"], s["A_minus"], eta, mu).W)
        assert (W <= 0) == (ratio <= _r(eta, mu)), (eta, mu, W, ratio, _r(eta, mu))


def test_best_ride_depends_on_eta_and_mu_only_through_r(params, section1):
    """The optimum at (eta, mu) = (0.35, 0) and at the (eta', 0.1) with the same r coincide."""
    t = make_track(np.asarray(section1.distance[:801]), np.asarray(section1.lateral[:801]), name="section1-200m")
    problem = CoDesignProblem((t,), params, DesignSpace.create(("rho13", "rho2", "rho4")))
    r = _r(0.35, 0.0)
    mu2 = 0.1
    q = r / (1 - mu2)  # (1 - eta) / (1 + eta) = q
    eta2 = (1 - q) / (1 + q)
    assert _r(eta2, mu2) == pytest.approx(r, rel=1e-14)
    a, b = optimize(problem.at(eta=0.35, mu=0.0)), optimize(problem.at(eta=eta2, mu=mu2))
    assert "W[section1-200m]" in a.active and "W[section1-200m]" in b.active
    assert b.objective == pytest.approx(a.objective, rel=1e-6)
    np.testing.assert_allclose(b.x, a.x, atol=1e-4)
    # and a different r gives a different optimum (the test can fail)
    c = optimize(problem.at(eta=0.25, mu=0.0))
    assert abs(c.objective - a.objective) > 1e-3
