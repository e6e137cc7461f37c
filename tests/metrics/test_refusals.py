"""Issue #25: the energies refuse loss coefficients outside [0, 1] (traced ones give NaN), and the
spectral grid refuses a band with LMIN >= LMAX or LMIN <= 0 and too few frequency points."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.metrics import energy_grid, energy_history, mechanical_works, omega_grid
from railsusp_jax.metrics import frequency


@pytest.fixture(scope="module")
def sim():
    """A run's actuator signals (forces and stroke velocities of both actuators; no simulation needed)."""
    y = np.random.default_rng(3).normal(size=(401, 4)) * np.array([500.0, 500.0, 0.01, 0.01])
    return rs.Simulation(y=jnp.asarray(y), x_final=jnp.zeros(2), dt=jnp.asarray(0.005),
                         outputs=("U1", "U2", "zdot1", "zdot2"))


@pytest.mark.parametrize("eta,mu,needle", [(2.0, 0.0, "eta"), (0.35, -1.0, "mu"), (2.0, -1.0, "eta"),
                                           (math.nan, 0.0, "eta"), (0.35, math.inf, "mu"), ("0.3", 0.0, "eta")])
def test_energy_refuses_loss_coefficients_outside_the_unit_interval(sim, eta, mu, needle):
    """rs.energy(sim, eta=2, mu=-1) returned numbers at 32e2feb."""
    with pytest.raises(ValueError, match=rf"^{needle}: a loss coefficient must"):
        rs.energy(sim, eta=eta, mu=mu)


def test_the_closed_interval_is_accepted(sim):
    w = mechanical_works(sim)
    e = rs.energy(sim, eta=1.0, mu=1.0)  # every loss: E- = 0, E+ = 2 A+
    assert float(e.E_minus) == 0.0 and float(e.W) == pytest.approx(2 * float(w.plus), rel=1e-12)
    with pytest.raises(ValueError, match="mu"):
        energy_grid(w, [0.1, 0.2], [0.0, 1.5])
    with pytest.raises(ValueError, match="eta"):
        energy_history(sim, -0.1, 0.0)
    with pytest.raises(ValueError, match="mu"):
        rs.eq14_from_works(1.0, 1.0, 0.3, 1.01)


def test_traced_loss_coefficients_give_nan_outside_and_exact_derivatives_inside(sim):
    W = jax.jit(lambda e: rs.energy(sim, e, 0.1).W)
    assert np.isnan(W(1.5)) and np.isfinite(W(0.35))
    w = mechanical_works(sim)
    # W = (1 + eta) A+ - (1 - mu)(1 - eta) A-: dW/deta = A+ + (1 - mu) A-
    g = jax.grad(lambda e: rs.energy(sim, e, 0.1).W)(0.35)
    assert float(g) == pytest.approx(float(w.plus + 0.9 * w.minus), rel=1e-12)


@pytest.mark.parametrize("band,needle", [((80.0, 3.0), "LMIN < LMAX"), ((0.0, 70.0), "LMIN < LMAX"),
                                         ((-3.0, 70.0), "LMIN < LMAX"), ((3.0, math.inf), "finite"),
                                         ((3.0, 3.0), "LMIN < LMAX")])
def test_the_spectral_grid_refuses_a_bad_band(band, needle):
    """--band 80:3 was accepted and 0:70 raised ZeroDivisionError at 32e2feb."""
    with pytest.raises(ValueError, match=rf"^band_m: .*{needle}"):
        omega_grid(50.0, band, 4000)


@pytest.mark.parametrize("points", [1, 2, 49, 100.0])
def test_the_spectral_grid_refuses_too_few_points(points):
    """--points 1 gave y_ca 0.00 and W nan at 32e2feb."""
    with pytest.raises(ValueError, match=rf"^points: at least {frequency.MIN_FREQUENCY_POINTS} frequency points"):
        omega_grid(50.0, (3.0, 70.0), points)
    assert omega_grid(50.0, (3.0, 70.0), frequency.MIN_FREQUENCY_POINTS).shape == (50,)


@pytest.mark.parametrize("rms", [0.0, -1.0, math.nan])
def test_the_track_spectrum_refuses_a_bad_rms(rms):
    om = omega_grid(50.0, (3.0, 70.0), 100)
    with pytest.raises(ValueError, match="rms_mm"):
        frequency.track_psd_time("german-low", om, 50.0, rms, (3.0, 70.0))
