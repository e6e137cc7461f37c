import jax
import jax.numpy as jnp
import numpy as np

from railsusp_jax.control import K_O_RHO, close_loop, lqr_design
from railsusp_jax.metrics import (actuator_signals, cumulative_trapezoid, energy, energy_grid, energy_history,
                                  mechanical_works, trapezoid)
from railsusp_jax.model import eq14_power_parts
from railsusp_jax.simulate import simulate


def _run(params, track, substeps=1):
    K = lqr_design(params, jnp.asarray(K_O_RHO)).K
    return simulate(close_loop(params, K), track, substeps=substeps)


def _power_parts_energy(res, eta, mu):
    """Eq (14) integrated power by power (per-actuator parts, trapezoidal): E+, E-, W."""
    U, zd = actuator_signals(res)
    pos, neg = eq14_power_parts(U * zd, eta, mu)
    Ep, Em = jnp.sum(trapezoid(pos, res.dt)), jnp.sum(trapezoid(neg, res.dt))
    return Ep, Em, Ep + Em


def test_energy_identity_holds(params, section1):
    res = _run(params, section1)
    w = mechanical_works(res)
    Ap, Am = w.plus, w.minus
    for eta, mu in [(0.35, 0.0), (0.25, 0.1), (0.05, 0.5), (0.0, 0.0)]:
        e = energy(res, eta, mu)
        W_id = (1 + eta) * Ap - (1 - mu) * (1 - eta) * Am
        assert abs(float(e.W - W_id)) <= 1e-10 * max(1.0, float(Ap + Am))
        assert float(e.E_plus) >= 0 >= float(e.E_minus)
        # energy() uses the works identity; the power-by-power integral of eq (14) agrees with it
        Ep, Em, W = _power_parts_energy(res, eta, mu)
        assert abs(float(W - W_id)) <= 1e-10 * max(1.0, float(Ap + Am))
        assert float(Ep) >= 0 >= float(Em)
    # passive dampers only dissipate: all mechanical power is negative
    from railsusp_jax.model import passive
    rp = simulate(passive(params), section1)
    ep = energy(rp, 0.35, 0.0)
    assert float(ep.E_plus) == 0.0 and float(ep.E_minus) < 0


def test_eta_mu_grid_vmap_equals_pointwise(params, section1):
    res = _run(params, section1)
    etas = jnp.linspace(0.05, 0.5, 10)
    mus = jnp.linspace(0.0, 0.5, 11)
    G = jax.jit(energy_grid)(mechanical_works(res), etas, mus)
    for i in (0, 3, 9):
        for j in (0, 5, 10):
            W = energy(res, etas[i], mus[j]).W
            assert abs(float(G[i, j] - W)) < 1e-10 * abs(float(W)) + 1e-12
    # the grid from the works identity equals the power integrated at every grid point (vmapped)
    G_power = jax.jit(jax.vmap(lambda e: jax.vmap(lambda m: _power_parts_energy(res, e, m)[2])(mus)))(etas)
    np.testing.assert_allclose(np.asarray(G), np.asarray(G_power), rtol=1e-12, atol=1e-9)


def test_history_ends_at_totals(params, section1):
    res = _run(params, section1)
    h = energy_history(res, 0.35, 0.1)
    e = energy(res, 0.35, 0.1)
    # energy_history returns W(t) only; E+(t) and E-(t) from the same per-actuator parts
    U, zd = actuator_signals(res)
    pos, neg = eq14_power_parts(U * zd, 0.35, 0.1)
    hp, hm = cumulative_trapezoid(pos.sum(axis=1), res.dt), cumulative_trapezoid(neg.sum(axis=1), res.dt)
    np.testing.assert_allclose(np.asarray(hp + hm), np.asarray(h), rtol=0, atol=1e-9 * abs(float(e.W)) + 1e-12)
    for k, hk in (("E_plus", hp), ("E_minus", hm), ("W", h)):
        assert abs(float(hk[-1] - getattr(e, k))) < 1e-9 * abs(float(getattr(e, k))) + 1e-12
    assert np.all(np.diff(np.asarray(hp)) >= -1e-9) and np.all(np.diff(np.asarray(hm)) <= 1e-9)


def test_smoothed_abs_bias_is_bounded_and_small(params, section1):
    res = _run(params, section1)
    e0 = energy(res, 0.35, 0.0)
    T = float(res.dt) * (res.y.shape[0] - 1)
    for w in (0.01, 0.1, 1.0):  # watts; the mean |U zdot| per actuator is only ~2-4 W on section1
        e = energy(res, 0.35, 0.0, smooth_width=w)
        bias = abs(float(e.W - e0.W))
        bound = 2 * (1.35 + 0.65) * w * np.log(2) * T
        assert bias <= bound
    # documented figure: at the recommended 0.01 W the bias is below 0.1 J (measured 0.008 J)
    e1 = energy(res, 0.35, 0.0, smooth_width=0.01)
    assert abs(float(e1.W - e0.W)) < 0.1


def test_energy_sampling_convergence(params, section1):
    """W at the track's 0.25 m grid against a 4x finer grid (the FOH states are exact;
    only the trapezoidal quadrature of the power changes)."""
    W1 = float(energy(_run(params, section1, 1), 0.35, 0.0).W)
    W4 = float(energy(_run(params, section1, 4), 0.35, 0.0).W)
    Ep = float(energy(_run(params, section1, 4), 0.35, 0.0).E_plus)
    assert abs(W1 - W4) < 0.05 and abs(W1 - W4) < 1e-3 * Ep  # measured 0.001 J
