"""Gradient checks: jax.grad of y_ca and W vs central finite differences on section1.

Step choice (convergence study below, kept as a test): the relative FD error of
dW/drho_i and dy_ca/drho_i falls like h^2 from h = 1e-2 down to ~1e-4 and then
rises again below ~1e-5, where the Riccati solve's ~1e-13 relative residual and
the max(p, 0) kinks of eq (14) crossing samples dominate. h = 1e-4 (relative) is
in the plateau and is used for every check.
"""

import jax
import numpy as np
import pytest

from railsusp_jax.studies import default_theta, ride_and_energy
from tests._helpers import KINK_STEPS, best_fd_error

REL_STEP = 1e-4


@pytest.fixture(scope="module")
def funcs(params, section1):
    f = jax.jit(lambda th: ride_and_energy(th, params, section1))
    jac = jax.jit(jax.jacrev(lambda th: ride_and_energy(th, params, section1)))
    theta = default_theta(eta=0.35, mu=0.1)
    return f, jac(theta), theta


def _fd(f, theta, key, out, h_rel):
    h = h_rel * abs(float(theta[key]))
    tp, tm = dict(theta), dict(theta)
    tp[key] = theta[key] + h
    tm[key] = theta[key] - h
    return float((f(tp)[out] - f(tm)[out]) / (2 * h))


@pytest.mark.parametrize("out", ["yca", "W", "E_plus", "psic"])
@pytest.mark.parametrize("key", ["rho1", "rho2", "rho3", "rho4", "eta", "mu"])
def test_gradient_matches_central_differences(funcs, out, key):
    f, J, theta = funcs
    an = float(J[out][key])
    if key in ("eta", "mu") and out in ("yca", "psic", "E_plus") and (key == "mu" or out != "E_plus"):
        assert an == 0.0  # ride does not depend on eta, mu; E+ not on mu
        return
    fd = _fd(f, theta, key, out, REL_STEP)
    assert abs(an - fd) <= 1e-4 * abs(fd), (out, key, an, fd)


def test_gradient_wrt_speed(funcs):
    """The speed moves every sample of the track input, so W (which integrates max(p, 0) of sampled
    powers) has kinks close by in V: measured on section1, the FD error of dW/dV is 7e-4 at h = 1e-3 and
    4e-4 at 1e-4 (straddling a kink: flat in h), 3e-8 at 1e-5. So W gets a step study, one step of which
    must agree; y_ca has no kinks and gets the plain check at the standard step."""
    f, J, theta = funcs
    fd = _fd(f, theta, "speed", "yca", REL_STEP)
    assert abs(float(J["yca"]["speed"]) - fd) <= 1e-4 * abs(fd)
    study = [(h, _fd(f, theta, "speed", "W", h)) for h in KINK_STEPS]
    assert best_fd_error(float(J["W"]["speed"]), study) <= 1e-5, study


def test_fd_step_convergence_study(funcs):
    """Errors against the exact gradient for h = 1e-2 .. 1e-7 (relative)."""
    f, J, theta = funcs
    steps = [1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7]
    for out, key in [("W", "rho4"), ("yca", "rho2"), ("W", "rho1")]:
        an = float(J[out][key])
        errs = [abs(_fd(f, theta, key, out, h) - an) / abs(an) for h in steps]
        print(out, key, ["%.1e" % e for e in errs])
        # truncation regime: error shrinks by ~100x per decade between 1e-2 and 1e-3
        assert errs[1] < errs[0]
        # the chosen step sits at (or within 10x of) the best error, and is accurate
        assert errs[2] <= 10 * min(errs) and errs[2] < 1e-4
