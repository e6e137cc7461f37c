"""Closed loops: the one path from a plant and a gain to a track-driven system.

``close_loop(p, K)`` closes the active vehicle with ideal actuators, U = -K x;
``close_loop(p, K, actuator)`` puts the electromechanical actuator of eq (15) with its
PI force loop between the demand -K x and the vehicle (46 states), with optional
voltage/current limits (then a nonlinear system for the diffrax engine).
``K`` may be an :class:`LQRSolution`: its plant is reused (the model is built once).
Every system carries the speed it was built for.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from ..model import ActivePlant, ActuatorParams, LTISystem, VehicleParams, active_plant, passive
from ..model._params import concrete_values
from ._electromechanical import SaturatedEMSystem, electromechanical_system, saturated_system
from ._lqr import LQRSolution, OutputWeights, lqr_design


def _plant_and_gain(p, K) -> tuple[ActivePlant, jnp.ndarray]:
    if isinstance(K, LQRSolution):
        plant = K.plant
        if isinstance(p, VehicleParams):
            a = concrete_values("speed", p.speed, "close_loop")
            b = concrete_values("speed", plant.speed, "close_loop")
            if a is not None and b is not None and a.shape == b.shape and not np.allclose(a, b, rtol=1e-12):
                raise ValueError(f"close_loop: the gain was designed at {float(np.ravel(b)[0]):g} m/s but the "
                                 f"vehicle runs at {float(np.ravel(a)[0]):g} m/s; design it at the speed you simulate")
        return plant, K.K
    plant = p if isinstance(p, ActivePlant) else active_plant(p)
    return plant, jnp.asarray(K)


def ideal_loop_outputs(plant: ActivePlant):
    """(C0, Dk, D) of the ideal loop's outputs [plant outputs; U] = (C0 - Dk K) x + D w for any gain K:
    C0 = [Cx; 0], Dk = [Du; I], D = [Dw; 0]."""
    _, B, _, Cx, Du, Dw = plant
    m = B.shape[1]
    return (jnp.concatenate([Cx, jnp.zeros((m, Cx.shape[1]))]), jnp.concatenate([Du, jnp.eye(m)]),
            jnp.concatenate([Dw, jnp.zeros((m, Dw.shape[1]))]))


def ideal_closed_loop(plant: ActivePlant, K) -> LTISystem:
    """Active vehicle with ideal actuators, u = -K x (K is 2 x 34)."""
    A, B, F = plant.A, plant.B, plant.F
    C0, Dk, D = ideal_loop_outputs(plant)
    return LTISystem(A=A - B @ K, E=F, C=C0 - Dk @ K, D=D, speed=plant.speed, offsets=plant.offsets)


def close_loop(p: VehicleParams | ActivePlant, K, actuator: ActuatorParams | None = None,
               voltage_limit=None, current_limit=None) -> LTISystem | SaturatedEMSystem:
    """The closed loop u = -K x with an ideal (``actuator=None``) or electromechanical actuator.

    Limits (V, A) apply to the electromechanical actuator only and make the loop nonlinear."""
    plant, K = _plant_and_gain(p, K)
    if actuator is None:
        if voltage_limit is not None or current_limit is not None:
            raise ValueError("voltage/current limits need the electromechanical actuator")
        return ideal_closed_loop(plant, K)
    if voltage_limit is None and current_limit is None:
        return electromechanical_system(plant, actuator, K)
    return saturated_system(plant, actuator, K, jnp.inf if voltage_limit is None else voltage_limit,
                            jnp.inf if current_limit is None else current_limit)
