"""Duty of the electromechanical actuator (Section IV): motor speed, torques, currents, forces.

Sampling. The coupled loop has lightly damped actuator modes at ~215 Hz and ~290 Hz.
The FOH states are exact at any step, but the electrical energy is the time integral
of v_a i_a by the trapezoidal rule on the samples: ``DEFAULT_SUBSTEPS = 4`` (1.25 ms
at 50 m/s on the 0.25 m grid) puts W_elec within 0.005 % of a 4x finer run on
section1 (1 substep: 2 % off); see tests/metrics/test_actuator.py.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..model import ActuatorParams
from ..simulate import Simulation
from ._energy import _eq17_value_and_grad, actuator_signals, electrical_signals
from ._ride import absmax, rms

DEFAULT_SUBSTEPS = 4
RAD_S_TO_RPM = 60.0 / (2.0 * np.pi)


class ActuatorDuty(eqx.Module):
    """Peak and RMS duty over the run (SI: rad/s, N m, A, V, N, m, m/s); ``tracking_error``
    is RMS(f_act - f_demand) / RMS(f_demand)."""

    peak_motor_speed: jnp.ndarray
    rms_motor_speed: jnp.ndarray
    peak_torque: jnp.ndarray
    rms_torque: jnp.ndarray
    peak_current: jnp.ndarray
    rms_current: jnp.ndarray
    peak_voltage: jnp.ndarray
    rms_voltage: jnp.ndarray
    peak_force: jnp.ndarray
    rms_force: jnp.ndarray
    peak_force_demand: jnp.ndarray
    stroke_max: jnp.ndarray
    peak_zdot: jnp.ndarray
    tracking_error: jnp.ndarray


def actuator_duty(sim: Simulation, actuator: ActuatorParams) -> ActuatorDuty:
    """Duty of an electromechanical run (torque = k_t i_a)."""
    m = sim.mask
    U, zd = actuator_signals(sim)
    v, i = electrical_signals(sim)
    fd = jnp.stack([sim["f_demand1"], sim["f_demand2"]], axis=1)
    w = jnp.stack([sim["motor_speed1"], sim["motor_speed2"]], axis=1)
    torque = actuator.torque_constant * i
    return ActuatorDuty(
        peak_motor_speed=absmax(w, m), rms_motor_speed=rms(w, m),
        peak_torque=absmax(torque, m), rms_torque=rms(torque, m),
        peak_current=absmax(i, m), rms_current=rms(i, m),
        peak_voltage=absmax(v, m), rms_voltage=rms(v, m),
        peak_force=absmax(U, m), rms_force=rms(U, m), peak_force_demand=absmax(fd, m),
        stroke_max=absmax(jnp.stack([sim["z1"], sim["z2"]], axis=1), m), peak_zdot=absmax(zd, m),
        tracking_error=rms(U - fd, m) / rms(fd, m))


def c_eq_at_zero_energy(sim: Simulation, mu=0.0, c0=5e4, smooth_width=None, iters=50, tol=1e-10) -> float:
    """Newton (in log c_eq, derivative by jax.grad) for the c_eq at which eq (17) gives W = 0.

    Raises RuntimeError if it does not converge."""
    lc = jnp.log(c0)
    for _ in range(iters):
        w, g = _eq17_value_and_grad(lc, sim, mu, smooth_width)
        if not np.isfinite(float(w)) or float(g) == 0:
            break
        step = w / g
        lc = lc - jnp.clip(step, -2.0, 2.0)
        if abs(float(step)) < tol:
            return float(jnp.exp(lc))
    raise RuntimeError(f"Newton for the c_eq at W = 0 did not converge (last c_eq {float(jnp.exp(lc)):.4g})")
