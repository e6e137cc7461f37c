"""Electromechanical actuator parameters of Table VI as an immutable pytree (SI units).

DC motor + ball screw (eq 15) with a PI force loop. The paper gives the PI gains
6.0 and 0.5 without units; they are read as V/N and V/(N s).

``c_eq = (k_t / n)^2 / r_arm`` (eq 17) is derived, not stored. Setting it
(:meth:`ActuatorParams.with_c_eq`, ``sweep c_eq=...``, the design variable ``c_eq``)
always moves the **screw pitch**, n = k_t / sqrt(c_eq r_arm), keeping the motor
(k_t, k_e, r_arm) as it is: with the paper's PI gains the loop stays stable when c_eq
is raised through n, not when it is raised through r_arm or k_t.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import equinox as eqx
import jax.numpy as jnp

from ._params import check_fields, guard_fields

# name: (symbol, unit, kind) with kind "positive" (> 0) or "nonneg" (>= 0)
ACTUATOR_INFO: dict[str, tuple[str, str, str]] = {
    "screw_mass": ("m_sc", "kg", "positive"),
    "screw_stiffness": ("k_sc", "N/m", "positive"),
    "screw_damping": ("c_sc", "N s/m", "nonneg"),
    "motor_series_stiffness": ("k_m", "N/m", "positive"),
    "motor_damping": ("c_m", "N m s/rad", "nonneg"),
    "motor_inertia": ("J_m", "kg m^2", "positive"),
    "screw_pitch": ("n", "m/rad", "positive"),
    "torque_constant": ("k_t", "N m/A", "positive"),
    "back_emf_constant": ("k_e", "V s/rad", "positive"),
    "winding_inductance": ("l_arm", "H", "positive"),
    "winding_resistance": ("r_arm", "ohm", "positive"),
    "pi_proportional_gain": ("K_P", "V/N", "positive"),
    "pi_integral_gain": ("K_I", "V/(N s)", "nonneg"),
}


class ActuatorParams(eqx.Module):
    """Table VI (SI). ``screw_pitch`` n defaults to Table VI's 7.96e-4 m/rad (the text says 7.71e-4)."""

    screw_mass: float = 2.0  #: m_sc
    screw_stiffness: float = 1.8e5  #: k_sc
    screw_damping: float = 1.2e3  #: c_sc
    motor_series_stiffness: float = 1.0e7  #: k_m
    motor_damping: float = 8.0e-5  #: c_m
    motor_inertia: float = 3.67e-4  #: J_m
    screw_pitch: float = 7.96e-4  #: n
    torque_constant: float = 0.297  #: k_t (Table VI "k_r")
    back_emf_constant: float = 0.297  #: k_e
    winding_inductance: float = 3.7e-3  #: l_arm
    winding_resistance: float = 1.8  #: r_arm
    pi_proportional_gain: float = 6.0  #: PI proportional gain (V/N)
    pi_integral_gain: float = 0.5  #: PI integral gain (V/(N s))

    def __post_init__(self):  # traced values: NaN outside the range (see VehicleParams)
        guard_fields(self, ACTUATOR_INFO)

    def __check_init__(self):
        validate_actuator(self, "ActuatorParams")

    @property
    def c_eq(self):
        """c_eq = (k_t / n)^2 / r_arm (eq 17), N s/m."""
        return (self.torque_constant / self.screw_pitch) ** 2 / self.winding_resistance

    def with_c_eq(self, c_eq) -> "ActuatorParams":
        """The same motor with the screw pitch n = k_t / sqrt(c_eq r_arm) that gives this c_eq."""
        return dataclasses.replace(self, screw_pitch=self.torque_constant / jnp.sqrt(c_eq * self.winding_resistance))

    def replace(self, **changes: Any) -> "ActuatorParams":
        """A copy with some fields changed (validated); ``c_eq=`` moves the screw pitch."""
        c_eq = changes.pop("c_eq", None)
        unknown = set(changes) - set(ACTUATOR_INFO)
        if unknown:
            raise KeyError(f"unknown actuator parameter(s) {sorted(unknown)}; known: {sorted(ACTUATOR_INFO)}")
        new = dataclasses.replace(self, **changes)
        return new if c_eq is None else new.with_c_eq(c_eq)

    def to_dict(self) -> dict[str, float]:
        return {k: float(getattr(self, k)) for k in ACTUATOR_INFO}


def validate_actuator(a: ActuatorParams, source: str) -> ActuatorParams:
    """Reject non-physical concrete values, element-wise for batches (traced values: NaN outside the range,
    :func:`~railsusp_jax.model._params.guard_traced`)."""
    check_fields(a, ACTUATOR_INFO, source)
    return a


def actuator_from_dict(values: dict, source: str = "config") -> ActuatorParams:
    unknown = sorted(set(values) - set(ACTUATOR_INFO))
    if unknown:
        raise ValueError(f"{source}: unknown actuator parameter(s) {unknown}; expected some of: "
                         f"{', '.join(sorted(ACTUATOR_INFO))}")
    bad = [k for k, v in values.items() if isinstance(v, bool) or not isinstance(v, (int, float))]
    if bad:
        raise ValueError(f"{source}: actuator parameter(s) {bad} must be numbers")
    try:
        return ActuatorParams(**{k: float(v) for k, v in values.items()})
    except ValueError as exc:
        raise ValueError(f"{source}: {exc}") from None
