"""The co-design problem: its Jacobian (forward mode) = reverse mode = central differences; design space."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax.design import (CoDesignProblem, DesignSpace, ElectromechanicalActuator, parse_bounds,
                                 parse_vary)
from railsusp_jax.model import ActuatorParams


def test_parse_vary_and_errors():
    assert parse_vary("rho,c_eq") == ("rho1", "rho2", "rho3", "rho4", "c_eq")
    assert parse_vary("rho13,actuator") == ("rho13", "k_t", "n", "r_arm")
    with pytest.raises(ValueError, match="vary: unknown design variable 'kt'"):
        parse_vary("rho,kt")
    with pytest.raises(ValueError, match="not both"):
        DesignSpace.create(("c_eq", "n"))
    with pytest.raises(ValueError, match="0 < lo < hi"):
        DesignSpace.create(("k_t",), bounds=parse_bounds("k_t=1:0.5"))
    with pytest.raises(ValueError, match="NAME=LO:HI"):
        parse_bounds("k_t=1")


def test_actuator_mapping_and_c_eq():
    sp = DesignSpace.create(("k_t", "c_eq", "r_arm"))
    x = jnp.log(jnp.array([0.4, 5e4, 2.0]))
    act = sp.actuator_of(x)
    assert float(act.back_emf_constant) == pytest.approx(0.4)  # k_e follows k_t
    assert float(act.c_eq) == pytest.approx(5e4, rel=1e-12)  # c_eq free: n follows
    assert float(act.screw_pitch) == pytest.approx(0.4 / np.sqrt(5e4 * 2.0), rel=1e-12)
    assert sp.describe(x, actuator_entries=True)["c_eq"] == pytest.approx(5e4)



def test_pi_gain_names_and_legacy_aliases():
    """PI gains are pi_kp / pi_ki; the names K_p / K_i of before the redesign are still accepted."""
    assert parse_vary("pi") == ("pi_kp", "pi_ki")
    assert parse_vary("K_p,K_i") == ("pi_kp", "pi_ki")
    assert parse_bounds("K_p=1:10") == {"pi_kp": (1.0, 10.0)}
    sp = DesignSpace.create(("K_p", "pi_ki"))
    assert sp.names == ("pi_kp", "pi_ki")
    x = jnp.log(jnp.array([4.0, 0.2]))
    act = sp.actuator_of(x)
    assert float(act.pi_proportional_gain) == pytest.approx(4.0, rel=1e-12)
    assert float(act.pi_integral_gain) == pytest.approx(0.2, rel=1e-12)
    d = sp.describe(x, actuator_entries=True)
    assert d["pi_kp"] == d["K_p"] == pytest.approx(4.0) and d["pi_ki"] == d["K_i"] == pytest.approx(0.2)

def _fd_jacobian(fun, x, h):
    cols = []
    for k in range(x.size):
        e = np.zeros(x.size)
        e[k] = h
        cols.append((np.asarray(fun(jnp.asarray(x + e))) - np.asarray(fun(jnp.asarray(x - e)))) / (2 * h))
    return np.stack(cols, axis=1)


@pytest.fixture(scope="module")
def track100(section1):
    from railsusp_jax.track import make_track
    return make_track(section1.distance[:401], section1.lateral[:401], name="section1-100m")


def test_jacobian_ideal_forward_reverse_fd(params, track100):
    """Step study (log coordinates, max relative error over entries > 1e-3 of the largest; on 400 m):
    h = 1e-2: 6e-5, 1e-3: 8e-7, 1e-4: 1.8e-8, 1e-5: 2.5e-7 (round-off); h = 1e-4 is used."""
    prob = CoDesignProblem((track100,), params, DesignSpace.create(("rho13", "rho2", "rho4"))).at(eta=0.35, mu=0.1)
    x = prob.space.x0() + np.array([0.1, -0.05])
    v, J = jax.jit(lambda z: prob.jacobian(z))(jnp.asarray(x))
    Jr = jax.jit(jax.jacrev(lambda z: prob.vector(z)))(jnp.asarray(x))
    np.testing.assert_allclose(J, Jr, rtol=1e-9, atol=1e-9 * np.abs(J).max())
    Jfd = _fd_jacobian(jax.jit(lambda z: prob.vector(z)), x, 1e-4)
    big = np.abs(J) > 1e-3 * np.abs(J).max()
    assert np.max(np.abs(Jfd - J)[big] / np.abs(J)[big]) < 1e-5


def test_jacobian_electromechanical_fd(params, track100):
    """k_t, n, r_arm and rho4 through the 46-state loop (incl. the KS aggregates of peak speed and
    torque, and the damping).

    Step study (as above, with the exact peaks as constraints): h = 1e-2: 0.35, 1e-3: 3e-3,
    1e-4: 3e-5, 1e-5: 1.4e-6 - a peak (max over samples) is only piecewise smooth, so the step
    must stay below the distance to the next switch of the arg-max; h = 1e-5 is used."""
    prob = CoDesignProblem((track100,), params, DesignSpace.create(("rho4", "k_t", "n", "r_arm")),
                           actuator=ElectromechanicalActuator()).at(eta=0.35, mu=0.15)
    x = prob.space.x0()
    v, J = jax.jit(lambda z: prob.jacobian(z))(jnp.asarray(x))
    Jfd = _fd_jacobian(jax.jit(lambda z: prob.vector(z)), x, 1e-5)
    big = np.abs(J) > 1e-3 * np.abs(J).max()
    assert np.max(np.abs(Jfd - J)[big] / np.abs(J)[big]) < 1e-5
    names = ["objective"] + prob.constraint_names()
    assert len(names) == v.shape[0] and "damping" in names


def test_bad_problem_inputs(params, short_track):
    with pytest.raises(ValueError, match="no actuator parameters"):
        CoDesignProblem((short_track,), params, DesignSpace.create(("rho4", "k_t")))
    with pytest.raises(ValueError, match="objective: term"):
        CoDesignProblem((short_track,), params, DesignSpace.create(("rho4",)), objective=(("ycb", 1.0),))
    assert ActuatorParams().c_eq > 0
    with pytest.raises(ValueError, match="actuator"):  # not an actuator strategy (the old actuator_model name)
        CoDesignProblem((short_track,), params, DesignSpace.create(("rho4",)), actuator="hydraulic")
