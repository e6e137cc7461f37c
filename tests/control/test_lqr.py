"""Output-weighted LQR of eqs (10)-(13): weights, Table I ride ratios, K_o vs the frugal gain, speed.
(The CLI test that lived here: tests/cli/test_cli_lqr.py.)"""

import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.control import K_FRUGAL_RHO, K_O_RHO, close_loop, lqr_design, lqr_weights
from railsusp_jax.metrics import energy, ride_indices
from railsusp_jax.model import passive
from railsusp_jax.simulate import simulate

# Table I: active / passive y_ca
PAPER_RATIO = {"section1": 27.8 / 64.0, "section2": 44.3 / 99.2, "section3": 90.1 / 199.0}


def test_weights_structure(params):
    A, B, Q, R, N = lqr_weights(params, jnp.asarray(K_O_RHO))
    W = np.block([[np.asarray(Q), np.asarray(N)], [np.asarray(N).T, np.asarray(R)]])
    assert np.min(np.linalg.eigvalsh(W)) > -1e-12 * np.max(np.abs(W))
    # R = D'Q1D + rho4 I: the rho4 part dominates the diagonal at 4e-11
    assert np.all(np.diag(np.asarray(R)) > 4e-11)


@pytest.mark.parametrize("name", ["section1", "section2", "section3"])
def test_table_I_ratio_stability_and_strokes(params, name):
    track = rs.bundled_track(name)
    sol = lqr_design(params, jnp.asarray(K_O_RHO))
    K = sol.K
    assert np.max(np.asarray(sol.E).real) < 0
    act = ride_indices(simulate(close_loop(params, K), track))
    pas = ride_indices(simulate(passive(params), track))
    ratio = float(act["yca"] / pas["yca"])
    assert abs(ratio / PAPER_RATIO[name] - 1) < 0.10, ratio
    assert float(act["secondary_max"]) < 0.060 and float(act["primary_max"]) < 0.010


def test_kp_is_frugal_and_worse_ride(params, section1):
    r = {}
    for name, rho in [("o", K_O_RHO), ("p", K_FRUGAL_RHO)]:
        res = simulate(close_loop(params, lqr_design(params, jnp.asarray(rho)).K), section1)
        r[name] = (float(ride_indices(res)["yca"]), float(energy(res, 0.35, 0.15).W))
    assert r["p"][0] > r["o"][0] and r["p"][1] < r["o"][1]


def test_gain_redesigned_at_speed(params):
    K50 = lqr_design(params, jnp.asarray(K_O_RHO)).K
    K40 = lqr_design(params.replace(speed=40.0), jnp.asarray(K_O_RHO)).K
    assert np.linalg.norm(np.asarray(K50 - K40)) > 1e-6 * np.linalg.norm(np.asarray(K50))


def test_readme_example_gradient_both_modes_and_central_difference():
    """The README's example: ``jax.grad`` and ``jax.jacfwd`` of y_ca through lqr_design both work (one Riccati rule,
    its JVP transposed by JAX for reverse mode) and agree per component (1e-8), and d y_ca / d log rho4 matches a
    central difference (step study: the error falls like h^2 to ~1e-9 at h ~ 1e-4, then round-off).
    On 150 m instead of the README's 500 m: eager grad + jacfwd take ~22 s on 500 m and ~6 s on 150 m on two
    CPU cores; 150 m still holds every wheelset delay (82 samples, 20.5 m)."""
    import jax

    track = rs.bundled_track("section1").crop(0.0, 150.0)
    p = rs.VehicleParams().replace(speed=45.0)

    def yca(w):
        return rs.ride(rs.simulate(rs.close_loop(p, rs.lqr_design(p, w)), track)).yca

    w = rs.OutputWeights()
    g = jax.grad(yca)(w)
    J = jax.jacfwd(yca)(w)
    assert isinstance(g, rs.OutputWeights) and isinstance(J, rs.OutputWeights)
    for k in ("rho1", "rho2", "rho3", "rho4"):
        a, b = float(getattr(g, k)), float(getattr(J, k))
        assert np.isfinite(a) and a != 0.0, k
        assert abs(a - b) <= 1e-8 * abs(a), (k, a, b)
    an = float(g.rho4) * w.rho4  # d y_ca / d log rho4
    errs = {}
    for h in (1e-2, 1e-3, 1e-4):
        up, dn = (rs.OutputWeights(w.rho1, w.rho2, w.rho3, w.rho4 * np.exp(s)) for s in (h, -h))
        errs[h] = abs(float(yca(up) - yca(dn)) / (2 * h) / an - 1)
    assert errs[1e-3] < 0.02 * errs[1e-2], errs  # h^2
    assert min(errs.values()) < 1e-7, errs
