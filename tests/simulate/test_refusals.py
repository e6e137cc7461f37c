"""Issue #25: ``simulate`` refuses what the CLI refuses - an unstable system (naming the speed and the
largest real part) and a track no longer than the vehicle (naming the length and the minimum); traced
calls return NaN instead (the returned status), and jit/grad through a checked run still work."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs


@pytest.fixture(scope="module")
def track():
    return rs.bundled_track("section1").crop(0.0, 200.0)


def test_a_passive_vehicle_above_its_critical_speed_is_refused(track):
    """It returned y_ca 38.9 m/s^2 at 32e2feb (the CLI refused it)."""
    with pytest.raises(rs.UnstableSystemError, match=r"V = 130 m/s \(max Re lambda = [0-9.e+-]+ 1/s"):
        rs.simulate(rs.passive(rs.VehicleParams(speed=130.0)), track)


@pytest.mark.parametrize("length", [5.0, 20.0])
def test_a_track_no_longer_than_the_vehicle_is_refused(track, length):
    """A 5 m track returned a 21-sample Simulation at 32e2feb."""
    with pytest.raises(ValueError, match=rf"track: 'section1' is {length:.2f} m long, shorter than the vehicle: "
                                         r"the minimum is its wheelset span 20.50 m"):
        rs.simulate(rs.passive(rs.VehicleParams()), track.crop(0.0, length))


def test_the_minimum_follows_the_vehicle(track):
    short = rs.VehicleParams(bogie_pivot_half_spacing=5.0)  # span 2l + 2a = 12.5 m
    assert rs.simulate(rs.passive(short), track.crop(0.0, 15.0)).y.shape[0] == 61
    with pytest.raises(ValueError, match="12.50 m"):
        rs.simulate(rs.passive(short), track.crop(0.0, 12.0))


def test_traced_runs_return_nan_where_a_check_fails_and_the_same_run_where_it_passes(track):
    run = jax.jit(lambda v, check: rs.simulate(rs.passive(rs.VehicleParams(speed=v)), track, check=check).y,
                  static_argnums=1)
    assert np.all(np.isnan(run(130.0, True))) and np.all(np.isfinite(run(130.0, False)))
    np.testing.assert_array_equal(run(50.0, True), run(50.0, False))
    short = jax.jit(lambda t: rs.simulate(rs.passive(rs.VehicleParams()), t).y)
    assert np.all(np.isnan(short(track.crop(0.0, 10.0))))


def test_grad_through_a_checked_run_is_exact(track):
    def rms(v):
        sim = rs.simulate(rs.passive(rs.VehicleParams(speed=v)), track)
        return jnp.sqrt(jnp.mean(sim["yc_dd"] ** 2))

    vg = jax.jit(jax.value_and_grad(rms))
    (y, g), h = vg(50.0), 1e-3
    assert np.isfinite(float(y)) and np.isfinite(float(g))
    assert float(g) == pytest.approx(float(vg(50.0 + h)[0] - vg(50.0 - h)[0]) / (2 * h), rel=1e-5)


@pytest.mark.parametrize("speed", [0.0, -1.0])
def test_speeds_that_are_no_speed_are_refused(speed):
    with pytest.raises(ValueError, match="speed"):
        rs.VehicleParams(speed=speed)


def test_an_absurd_speed_is_refused_as_unstable(track):
    with pytest.raises(rs.UnstableSystemError, match="V = 1e\\+06 m/s"):
        rs.simulate(rs.passive(rs.VehicleParams(speed=1e6)), track)


@pytest.mark.parametrize("substeps", [0, 1.5, True])
def test_bad_substeps_are_refused(track, substeps):
    with pytest.raises(ValueError, match="substeps"):
        rs.simulate(rs.passive(rs.VehicleParams()), track, substeps=substeps)
