"""Eq (15) rows of the coupled 46-state system and its stability (c_eq and parameter validation:
tests/model/test_actuator_params.py)."""

import jax.numpy as jnp
import numpy as np

from railsusp_jax.control import K_O_RHO, NA, close_loop, lqr_design
from railsusp_jax.model import NQ, NX, ActuatorParams, build_model


def test_rows_equal_eq15_and_coupling(params):
    a = ActuatorParams()
    K = lqr_design(params, jnp.asarray(K_O_RHO)).K
    sysm = close_loop(params, K, a)
    A = np.asarray(sysm.A)
    rng = np.random.default_rng(0)
    X = rng.standard_normal(A.shape[0])
    dX = A @ X
    m = build_model(params)
    G = np.asarray(m.G_secondary)
    q, qd = X[:NQ], X[NQ:NX]
    Kn = np.asarray(K)
    f_act = []
    for i in range(2):
        ia, th, thd, xm, xmd, s = X[NX + NA * i: NX + NA * (i + 1)]
        z, zd = G[i] @ q, G[i] @ qd
        f = a.screw_stiffness * xm + a.screw_damping * xmd - a.screw_stiffness * z - a.screw_damping * zd
        f_act.append(f)
        e = -Kn[i] @ X[:NX] - f
        v = a.pi_proportional_gain * e + a.pi_integral_gain * s
        ref = [
            (-a.winding_resistance * ia - a.back_emf_constant * thd + v) / a.winding_inductance,
            thd,
            (a.torque_constant * ia - a.motor_damping * thd - a.motor_series_stiffness * a.screw_pitch**2 * th
             + a.motor_series_stiffness * a.screw_pitch * xm) / a.motor_inertia,
            xmd,
            (a.motor_series_stiffness * a.screw_pitch * th - (a.motor_series_stiffness + a.screw_stiffness) * xm
             - a.screw_damping * xmd + a.screw_stiffness * z + a.screw_damping * zd) / a.screw_mass,
            e,
        ]
        got = dX[NX + NA * i: NX + NA * (i + 1)]
        np.testing.assert_allclose(got, ref, rtol=1e-10, atol=1e-10 * np.max(np.abs(ref)))
    # vehicle: M qdd = -K q - C qd + S_u f_act (no track input here)
    qdd = np.linalg.solve(np.asarray(m.M), -np.asarray(m.K) @ q - np.asarray(m.C_active) @ qd
                          + np.asarray(m.S_u) @ np.array(f_act))
    np.testing.assert_allclose(dX[NQ:NX], qdd, rtol=1e-9, atol=1e-9 * np.max(np.abs(qdd)))
    np.testing.assert_allclose(dX[:NQ], qd)


def test_closed_loop_stable_with_actuator_modes(params):
    K = lqr_design(params, jnp.asarray(K_O_RHO)).K
    ev = np.linalg.eigvals(np.asarray(close_loop(params, K, ActuatorParams()).A))
    assert ev.size == 46 and np.max(ev.real) < 0
    f = np.abs(ev.imag) / (2 * np.pi)
    assert np.any((f > 200) & (f < 300))  # the lightly damped 200-300 Hz actuator modes


def test_high_pi_gain_destabilises_the_loop(params):
    """K_P = 600 V/N: the linear 46-state loop is unstable (what the case runner refuses: tests/studies)."""
    K = lqr_design(params, jnp.asarray(K_O_RHO)).K
    bad = ActuatorParams().replace(pi_proportional_gain=600.0)
    assert np.max(np.linalg.eigvals(np.asarray(close_loop(params, K, bad).A)).real) >= 0
