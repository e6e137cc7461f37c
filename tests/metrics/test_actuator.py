"""Electromechanical runs: force tracking, ride vs ideal, energy convergence, engines, gradients.
(The CLI and case-runner tests that lived here: tests/cli/test_cli_electromechanical.py,
tests/studies/test_cases_electromechanical.py.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO, close_loop, lqr_design
from railsusp_jax.metrics import c_eq_at_zero_energy, electrical_energy, electrical_from_works, eq17_energy
from railsusp_jax.model import ActuatorParams
from railsusp_jax.simulate import DiffraxSimulator, FOHSimulator, wheelset_inputs
from railsusp_jax.studies._batch import em_study, lqr_study
from tests._helpers import central_difference, fd_step_study

ACT = ActuatorParams()


def test_force_tracking_and_ride_close_to_ideal(params, section1):
    s = em_study(params, ACT, section1, jnp.asarray(K_O_RHO), substeps=4)
    assert float(s["tracking_error"]) < 0.02
    ideal = lqr_study(params, section1, jnp.asarray(K_O_RHO))
    for k in ("yc", "yc1", "yc2", "yca", "psic", "thetac"):
        assert abs(float(s[k] / ideal[k]) - 1) < 0.02, k


def test_energy_converges_with_substeps(params, section1):
    W = {}
    for n in (4, 16):
        s = em_study(params, ACT, section1, jnp.asarray(K_O_RHO), substeps=n)
        W[n] = float(electrical_from_works(s["P_plus"], s["P_minus"], 0.15).W)
    assert abs(W[4] - W[16]) < max(0.005 * abs(W[16]), 0.1), W


def test_foh_and_diffrax_agree(params, short_track):
    K = lqr_design(params, jnp.asarray(K_O_RHO)).K
    sysm = close_loop(params, K, ACT)
    w, dt = wheelset_inputs(short_track, params, substeps=4)
    a = FOHSimulator()(sysm, w, dt)
    b = jax.jit(DiffraxSimulator(rtol=1e-9, atol=1e-11))(sysm, w, dt)
    Wa, Wb = (float(electrical_energy(r, 0.0).W) for r in (a, b))
    assert abs(Wa - Wb) < 1e-4 * max(abs(Wa), 1.0)
    k = sysm.outputs.index("yc_dd")
    ya, yb = np.asarray(a.y[:, k]), np.asarray(b.y[:, k])
    assert np.max(np.abs(ya - yb)) < 1e-5 * np.max(np.abs(ya))


GRAD_PARAMS = ["torque_constant", "back_emf_constant", "screw_pitch", "winding_resistance", "winding_inductance",
               "motor_inertia", "pi_proportional_gain", "pi_integral_gain"]


@pytest.fixture(scope="module")
def em_grad(params):
    track = rs.bundled_track("section3")

    def f(act, rho):
        s = em_study(params, act, track, rho, substeps=4)
        W = electrical_from_works(s["P_plus"], s["P_minus"], 0.15).W
        return {"W": W, "yca": s["yca"]}

    fj = jax.jit(f)
    J = jax.jit(jax.jacrev(f, argnums=(0, 1)))(ACT, jnp.asarray(K_O_RHO))
    return fj, J


# FD step study per parameter (tests/_helpers.fd_step_study). W_elec integrates the positive and
# negative parts of the sampled electrical power, so it is smooth only between the parameter values
# at which a sample crosses zero: a central difference straddling such a kink is off by an amount
# that does not shrink with h. Measured on section3 for l_arm: relative FD error 5.9e-3 at h = 1e-3
# and at 1e-4 (flat: a kink within 1e-4 of x0), 4e-5 at 1e-5, 7e-4 at 1e-6 (round-off); for pi_kp
# 4e-3, 3e-4, 6e-6, 7e-5. W_elec is only weakly sensitive to K_i (dW/dln K_i ~ 0.08 J out of ~50 J):
# there round-off grows as 1/h below h = 1e-3 (study below). One step of the study must agree with
# the exact gradient to 1e-4, plus the FD round-off floor 1e-12 |f| / h of the simulation.


@pytest.mark.parametrize("name", GRAD_PARAMS)
def test_gradient_wrt_actuator_parameters(em_grad, name):
    f, J = em_grad
    rho = jnp.asarray(K_O_RHO)
    x0 = getattr(ACT, name)
    f0 = f(ACT, rho)
    for out in ("W", "yca"):
        g = lambda x: f(ACT.replace(**{name: x}), rho)[out]  # noqa: E731
        study = fd_step_study(g, x0, (1e-3, 1e-4, 1e-5))
        an = float(getattr(J[out][0], name))
        ok = [abs(an - fd) <= 1e-4 * abs(fd) + 1e-12 * abs(float(f0[out])) / (hr * x0) for hr, fd in study]
        assert any(ok), (name, out, an, study)


def test_fd_noise_floor_study_for_weak_sensitivity(em_grad):
    """The FD error for dW/dK_i grows as the step shrinks below 1e-3: round-off, not AD."""
    f, J = em_grad
    rho = jnp.asarray(K_O_RHO)
    x0 = ACT.pi_integral_gain
    an = float(J["W"][0].pi_integral_gain)
    errs = []
    for hr in (1e-3, 1e-5):
        h = hr * x0
        fd = float((f(ACT.replace(pi_integral_gain=x0 + h), rho)["W"]
                    - f(ACT.replace(pi_integral_gain=x0 - h), rho)["W"]) / (2 * h))
        errs.append(abs(fd - an) / abs(an))
    assert errs[0] < 1e-4 < errs[1]


def test_gradient_wrt_rho_through_actuator(em_grad):
    f, J = em_grad
    for k in range(4):
        fd = central_difference(lambda r: f(ACT, r)["W"], K_O_RHO, k)
        assert abs(float(J["W"][1][k]) - fd) <= 1e-4 * abs(fd)


def test_eq17_zero_energy_c_eq_by_newton(params, section1):
    from railsusp_jax.metrics import actuator_signals
    from railsusp_jax.simulate import simulate
    res = simulate(close_loop(params, lqr_design(params, jnp.asarray(K_O_RHO)).K), section1)
    U, zd = actuator_signals(res)
    c = c_eq_at_zero_energy(res, mu=0.0)
    assert abs(float(eq17_energy(res, c).W)) < 1e-6
    # mu = 0: W17 is (1/c) int U^2 + int U zdot, so c* = int U^2 / (-int U zdot)
    from railsusp_jax.metrics import trapezoid
    c_closed = float(jnp.sum(trapezoid(U**2, res.dt)) / -jnp.sum(trapezoid(U * zd, res.dt)))
    assert abs(c / c_closed - 1) < 1e-8
    # d W17 / d c_eq vs central differences
    g = float(jax.grad(lambda cc: eq17_energy(res, cc, 0.15).W)(7.7e4))
    h = 7.7e4 * 1e-5
    fd = float((eq17_energy(res, 7.7e4 + h, 0.15).W - eq17_energy(res, 7.7e4 - h, 0.15).W) / (2 * h))
    assert abs(g - fd) < 1e-4 * abs(fd)
    assert c > c_eq_at_zero_energy(res, mu=0.0) * 0.999  # consistent
    assert c_eq_at_zero_energy(res, mu=0.15) > c  # storage losses need a larger c_eq


def test_saturation_option(params, short_track):
    """Infinite limits reproduce the linear loop; finite limits hold at every sample."""
    import jax
    from railsusp_jax.control import saturated_system
    from railsusp_jax.model import active_plant
    from railsusp_jax.simulate import simulate
    K = lqr_design(params, jnp.asarray(K_O_RHO)).K
    sim = jax.jit(DiffraxSimulator(rtol=1e-8, atol=1e-10))
    lin = simulate(close_loop(params, K, ACT), short_track, substeps=4)
    free = simulate(saturated_system(active_plant(params), ACT, K), short_track, substeps=4, simulator=sim)
    k = lin.outputs.index("yc_dd")
    assert np.max(np.abs(np.asarray(free.y[:, k] - lin.y[:, k]))) < 1e-6 * np.max(np.abs(np.asarray(lin.y[:, k])))
    vmax = 0.5 * float(jnp.max(jnp.abs(lin["v_a1"])))
    rv = simulate(close_loop(params, K, ACT, voltage_limit=vmax), short_track, substeps=4, simulator=sim)
    assert float(jnp.max(jnp.abs(jnp.stack([rv["v_a1"], rv["v_a2"]])))) <= vmax * (1 + 1e-12)
    imax = 0.5 * float(jnp.max(jnp.abs(lin["i_a1"])))
    ri = simulate(close_loop(params, K, ACT, current_limit=imax), short_track, substeps=4, simulator=sim)
    assert float(jnp.max(jnp.abs(jnp.stack([ri["i_a1"], ri["i_a2"]])))) <= imax * (1 + 1e-3)
