"""Output-weighted LQR of eqs (10)-(13): weights, Table I ride ratios, K_o vs the frugal gain, speed.
(The CLI test that lived here: tests/cli/test_cli_lqr.py.)"""

import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.control import K_FRUGAL_RHO, K_O_RHO, closed_loop_system, design_gain, lqr_design, lqr_weights
from railsusp_jax.metrics import energy, ride_indices
from railsusp_jax.model import passive_system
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
    act = ride_indices(simulate(closed_loop_system(params, K), track))
    pas = ride_indices(simulate(passive_system(params), track))
    ratio = float(act["yca"] / pas["yca"])
    assert abs(ratio / PAPER_RATIO[name] - 1) < 0.10, ratio
    assert float(act["secondary_max"]) < 0.060 and float(act["primary_max"]) < 0.010


def test_kp_is_frugal_and_worse_ride(params, section1):
    r = {}
    for name, rho in [("o", K_O_RHO), ("p", K_FRUGAL_RHO)]:
        res = simulate(closed_loop_system(params, design_gain(params, jnp.asarray(rho))), section1)
        r[name] = (float(ride_indices(res)["yca"]), float(energy(res, 0.35, 0.15).W))
    assert r["p"][0] > r["o"][0] and r["p"][1] < r["o"][1]


def test_gain_redesigned_at_speed(params):
    K50 = design_gain(params, jnp.asarray(K_O_RHO))
    K40 = design_gain(params.replace(speed=40.0), jnp.asarray(K_O_RHO))
    assert np.linalg.norm(np.asarray(K50 - K40)) > 1e-6 * np.linalg.norm(np.asarray(K50))
