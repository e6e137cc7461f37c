"""Spectral (frequency-domain) ride and closed-form expected energy against long time-domain runs.
(The CLI tests that lived here: tests/cli/test_cli_spectral.py.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax.control import K_O_RHO, close_loop, lqr_design
from railsusp_jax.metrics import energy, ride_indices
from railsusp_jax.metrics import frequency as spectral
from railsusp_jax.model import passive
from railsusp_jax.simulate import simulate
from railsusp_jax.track import synthesize_track
from tests._helpers import central_difference

BAND = (3.0, 70.0)


@pytest.fixture(scope="module")
def long_track():
    """100 km (2000 s at 50 m/s) from the same PSD: estimation scatter of RMS ~1-2 %."""
    return synthesize_track("german-low", 100000.0, 0.25, 1.0, BAND, seed=5)


@pytest.fixture(scope="module")
def grid():
    om = spectral.omega_grid(50.0, BAND, 6000)
    return om, spectral.track_psd_time("german-low", om, 50.0, 1.0, BAND)


@pytest.mark.parametrize("controller", ["passive", "lqr"])
def test_spectral_ride_within_3_percent_of_time_domain(params, long_track, grid, controller):
    om, St = grid
    sysm = passive(params) if controller == "passive" else close_loop(
        params, lqr_design(params, jnp.asarray(K_O_RHO)).K)
    sr = spectral.spectral_ride(sysm, St, om)
    ri = ride_indices(simulate(sysm, long_track))
    for k in ("yc", "yc1", "yc2", "yca", "psic", "thetac"):
        assert abs(float(sr[k] / ri[k]) - 1) < 0.03, k


@pytest.mark.parametrize("eta,mu", [(0.25, 0.0), (0.45, 0.1), (0.1, 0.3)])
def test_expected_energy_rate_within_5_percent(params, long_track, grid, eta, mu):
    om, St = grid
    sysm = close_loop(params, lqr_design(params, jnp.asarray(K_O_RHO)).K)
    e = spectral.expected_energy_rate(sysm, St, om, eta, mu)
    res = simulate(sysm, long_track)
    T = float(res.dt) * (res.y.shape[0] - 1)
    et = energy(res, eta, mu)
    assert abs(float(e.W) / (float(et.W) / T) - 1) < 0.05
    for k in ("E_plus", "E_minus"):
        assert abs(float(getattr(e, k)) / (float(getattr(et, k)) / T) - 1) < 0.05


def test_expected_energy_gradient_wrt_rho(params, grid):
    om, St = grid

    def W(rho):
        sysm = close_loop(params, lqr_design(params, rho).K)
        return spectral.expected_energy_rate(sysm, St, om, 0.25, 0.0).W

    f = jax.jit(W)
    g = jax.jit(jax.grad(W))(jnp.asarray(K_O_RHO))
    for k in range(4):
        fd = central_difference(f, K_O_RHO, k)
        assert abs(float(g[k]) - fd) <= 1e-4 * abs(fd), k


def _lu_response(A, E, C, D, omega):
    """The resolvent by one dense solve per frequency (numpy): the oracle of the eigenbasis path."""
    n = A.shape[0]
    return np.stack([C @ np.linalg.solve(1j * w * np.eye(n) - A, E) + D for w in omega])


def test_eigenbasis_frequency_response_and_its_jvp_match_dense_solves(params):
    """C (jwI - A)^-1 E + D by the eigen-decomposition equals one dense solve per frequency, and its custom JVP
    equals a central difference of the dense solves (step study: the difference settles at h ~ 1e-6); on a
    Jordan block (singular eigenvectors) the LU fallback gives the dense answer too."""
    from railsusp_jax.metrics._frequency import _resolvent_outputs

    sysm = close_loop(params, lqr_design(params, K_O_RHO).K)
    A, E, C, D = (np.asarray(v) for v in (sysm.A, sysm.E, sysm.C, sysm.D))
    om = np.geomspace(1.0, 600.0, 97)
    H = np.asarray(_resolvent_outputs(*(jnp.asarray(v) for v in (A, E, C, D)), jnp.asarray(om)))
    ref = _lu_response(A, E, C, D, om)
    assert np.max(np.abs(H - ref)) <= 1e-10 * np.max(np.abs(ref))
    rng = np.random.default_rng(4)
    dA = rng.standard_normal(A.shape) * np.abs(A).max() * 1e-4
    dC = rng.standard_normal(C.shape) * np.abs(C).max() * 1e-4
    _, t = jax.jvp(lambda a, c: _resolvent_outputs(a, jnp.asarray(E), c, jnp.asarray(D), jnp.asarray(om)),
                   (jnp.asarray(A), jnp.asarray(C)), (jnp.asarray(dA), jnp.asarray(dC)))
    t = np.asarray(t)
    errs = {}
    for h in (1e-3, 1e-4, 1e-5, 1e-6):
        fd = (_lu_response(A + h * dA, E, C + h * dC, D, om) - _lu_response(A - h * dA, E, C - h * dC, D, om)) / (2 * h)
        errs[h] = np.max(np.abs(fd - t)) / np.max(np.abs(t))
    assert min(errs.values()) < 1e-7, errs
    J = -np.eye(5) + np.diag(np.full(4, 3.0), 1)  # one Jordan block: the eigenbasis path fails its residual
    Ej, Cj, Dj = rng.standard_normal((5, 2)), rng.standard_normal((3, 5)), np.zeros((3, 2))
    Hj = np.asarray(_resolvent_outputs(*(jnp.asarray(v) for v in (J, Ej, Cj, Dj)), jnp.asarray(om)))
    refj = _lu_response(J, Ej, Cj, Dj, om)
    assert np.max(np.abs(Hj - refj)) <= 1e-10 * np.max(np.abs(refj))
    dJ = rng.standard_normal(J.shape) * 1e-3
    _, tj = jax.jvp(lambda a: _resolvent_outputs(a, jnp.asarray(Ej), jnp.asarray(Cj), jnp.asarray(Dj), jnp.asarray(om)),
                    (jnp.asarray(J),), (jnp.asarray(dJ),))
    h = 1e-6
    fdj = (_lu_response(J + h * dJ, Ej, Cj, Dj, om) - _lu_response(J - h * dJ, Ej, Cj, Dj, om)) / (2 * h)
    assert np.max(np.abs(fdj - np.asarray(tj))) <= 1e-6 * np.max(np.abs(fdj))


def test_loop_frequency_response_equals_the_closed_loop_one_with_its_derivatives(params):
    """The loop form (rank-2 tangent in the gain) equals frequency_response(close_loop(plant, K)) in value and
    in its JVP w.r.t. the LQR weights (through K), and its general JVP path (a plant matrix varied) matches
    central differences (step study)."""
    from railsusp_jax.model import active_plant

    plant = active_plant(params)
    om = jnp.asarray(np.geomspace(1.0, 600.0, 97))

    def both(logr):
        sol = lqr_design(plant, jnp.exp(logr))
        return (spectral.loop_frequency_response(sol.plant, sol.K, om),
                spectral.frequency_response(close_loop(params, sol), om))

    x = jnp.log(jnp.asarray(K_O_RHO))
    (a, b), (ta, tb) = jax.jvp(both, (x,), (jnp.array([1.0, -0.5, 0.3, 0.2]),))
    assert float(jnp.max(jnp.abs(a - b))) <= 1e-12 * float(jnp.max(jnp.abs(b)))
    assert float(jnp.max(jnp.abs(ta - tb))) <= 1e-10 * float(jnp.max(jnp.abs(tb)))
    K = lqr_design(plant, K_O_RHO).K

    def g(s):
        return spectral.loop_frequency_response(eqx_replace_A(plant, plant.A * (1 + s)), K, om)

    _, t = jax.jvp(g, (0.0,), (1.0,))
    errs = {h: float(jnp.max(jnp.abs((g(h) - g(-h)) / (2 * h) - t)) / jnp.max(jnp.abs(t)))
            for h in (1e-4, 1e-5, 1e-6, 1e-7)}
    assert min(errs.values()) < 1e-7, errs


def eqx_replace_A(plant, A):
    import equinox as eqx
    return eqx.tree_at(lambda p: p.A, plant, A)
