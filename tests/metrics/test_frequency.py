"""Spectral (frequency-domain) ride and closed-form expected energy against long time-domain runs.
(The CLI tests that lived here: tests/cli/test_cli_spectral.py.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax.control import K_O_RHO, closed_loop_system, design_gain
from railsusp_jax.metrics import energy, ride_indices
from railsusp_jax.metrics import frequency as spectral
from railsusp_jax.model import passive_system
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
    sysm = passive_system(params) if controller == "passive" else closed_loop_system(
        params, design_gain(params, jnp.asarray(K_O_RHO)))
    sr = spectral.spectral_ride(sysm, St, om)
    ri = ride_indices(simulate(sysm, long_track))
    for k in ("yc", "yc1", "yc2", "yca", "psic", "thetac"):
        assert abs(float(sr[k] / ri[k]) - 1) < 0.03, k


@pytest.mark.parametrize("eta,mu", [(0.25, 0.0), (0.45, 0.1), (0.1, 0.3)])
def test_expected_energy_rate_within_5_percent(params, long_track, grid, eta, mu):
    om, St = grid
    sysm = closed_loop_system(params, design_gain(params, jnp.asarray(K_O_RHO)))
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
        sysm = closed_loop_system(params, design_gain(params, rho))
        return spectral.expected_energy_rate(sysm, St, om, 0.25, 0.0).W

    f = jax.jit(W)
    g = jax.jit(jax.grad(W))(jnp.asarray(K_O_RHO))
    for k in range(4):
        fd = central_difference(f, K_O_RHO, k)
        assert abs(float(g[k]) - fd) <= 1e-4 * abs(fd), k
