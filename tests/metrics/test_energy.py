import jax
import jax.numpy as jnp
import numpy as np

from railsusp_jax.controller import K_O_RHO, design_gain
from railsusp_jax.energy import (energy_flows, energy_from_result, energy_grid, energy_grid_from_works,
                                 energy_history, mechanical_works, actuator_signals)
from railsusp_jax.simulate import simulate
from railsusp_jax.system import closed_loop_system


def _run(params, track, substeps=1):
    K = design_gain(params, jnp.asarray(K_O_RHO))
    return simulate(closed_loop_system(params, K), track, params, substeps=substeps)


def test_energy_identity_holds(params, section1):
    res = _run(params, section1)
    U, zd = actuator_signals(res)
    Ap, Am = mechanical_works(U, zd, res.dt)
    for eta, mu in [(0.35, 0.0), (0.25, 0.1), (0.05, 0.5), (0.0, 0.0)]:
        e = energy_flows(U, zd, res.dt, eta, mu)
        W_id = (1 + eta) * Ap - (1 - mu) * (1 - eta) * Am
        assert abs(float(e["W"] - W_id)) <= 1e-10 * max(1.0, float(Ap + Am))
        assert float(e["E_plus"]) >= 0 >= float(e["E_minus"])
    # passive dampers only dissipate: all mechanical power is negative
    from railsusp_jax.system import passive_system
    rp = simulate(passive_system(params), section1, params)
    ep = energy_from_result(rp, 0.35, 0.0)
    assert float(ep["E_plus"]) == 0.0 and float(ep["E_minus"]) < 0


def test_eta_mu_grid_vmap_equals_pointwise(params, section1):
    res = _run(params, section1)
    U, zd = actuator_signals(res)
    etas = jnp.linspace(0.05, 0.5, 10)
    mus = jnp.linspace(0.0, 0.5, 11)
    G = jax.jit(energy_grid)(U, zd, res.dt, etas, mus)
    for i in (0, 3, 9):
        for j in (0, 5, 10):
            W = energy_flows(U, zd, res.dt, etas[i], mus[j])["W"]
            assert abs(float(G[i, j] - W)) < 1e-10 * abs(float(W)) + 1e-12
    Ap, Am = mechanical_works(U, zd, res.dt)
    np.testing.assert_allclose(np.asarray(energy_grid_from_works(Ap, Am, etas, mus)), np.asarray(G), rtol=1e-12,
                               atol=1e-9)


def test_history_ends_at_totals(params, section1):
    res = _run(params, section1)
    U, zd = actuator_signals(res)
    h = energy_history(U, zd, res.dt, 0.35, 0.1)
    e = energy_flows(U, zd, res.dt, 0.35, 0.1)
    for k in ("E_plus", "E_minus", "W"):
        assert abs(float(h[k][-1] - e[k])) < 1e-9 * abs(float(e[k])) + 1e-12
    assert np.all(np.diff(np.asarray(h["E_plus"])) >= -1e-9) and np.all(np.diff(np.asarray(h["E_minus"])) <= 1e-9)


def test_smoothed_abs_bias_is_bounded_and_small(params, section1):
    res = _run(params, section1)
    U, zd = actuator_signals(res)
    e0 = energy_flows(U, zd, res.dt, 0.35, 0.0)
    T = float(res.dt) * (U.shape[0] - 1)
    for w in (0.01, 0.1, 1.0):  # watts; the mean |U zdot| per actuator is only ~2-4 W on section1
        e = energy_flows(U, zd, res.dt, 0.35, 0.0, smooth_width=w)
        bias = abs(float(e["W"] - e0["W"]))
        bound = 2 * (1.35 + 0.65) * w * np.log(2) * T
        assert bias <= bound
    # documented figure: at the recommended 0.01 W the bias is below 0.1 J (measured 0.008 J)
    e1 = energy_flows(U, zd, res.dt, 0.35, 0.0, smooth_width=0.01)
    assert abs(float(e1["W"] - e0["W"])) < 0.1


def test_energy_sampling_convergence(params, section1):
    """W at the track's 0.25 m grid against a 4x finer grid (the FOH states are exact;
    only the trapezoidal quadrature of the power changes)."""
    W1 = float(energy_from_result(_run(params, section1, 1), 0.35, 0.0)["W"])
    W4 = float(energy_from_result(_run(params, section1, 4), 0.35, 0.0)["W"])
    Ep = float(energy_from_result(_run(params, section1, 4), 0.35, 0.0)["E_plus"])
    assert abs(W1 - W4) < 0.05 and abs(W1 - W4) < 1e-3 * Ep  # measured 0.001 J
