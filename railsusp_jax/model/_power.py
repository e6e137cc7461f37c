"""Power balance of the actuators: the instantaneous power laws that every energy uses.

Eq (14), per actuator with mechanical power p = U zdot delivered to the vehicle:
P = p + eta |p|, scaled by (1 - mu) where P < 0, i.e.

    P = (1 + eta) p^+ - (1 - mu)(1 - eta) p^-       (p^+ = max(p, 0), p^- = max(-p, 0)).

Electromechanical actuator: P = v_a i_a, regeneration scaled by (1 - mu).

``smooth_width`` (W) replaces max(x, 0) by w softplus(x / w) (bias at most w ln 2 per
sample): the storage ODE of the switching law and the optimiser use it.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


def soft_pos(x, smooth_width=None):
    """max(x, 0), or its softplus smoothing of width ``smooth_width``."""
    if smooth_width is None:
        return jnp.maximum(x, 0.0)
    return smooth_width * jax.nn.softplus(x / smooth_width)


def eq14_power_parts(p_mech, eta, mu, smooth_width=None):
    """Eq (14): ((1 + eta) p^+, -(1 - mu)(1 - eta) p^-) per actuator."""
    return (1 + eta) * soft_pos(p_mech, smooth_width), -(1 - mu) * (1 - eta) * soft_pos(-p_mech, smooth_width)


def electrical_power_parts(P_elec, mu, smooth_width=None):
    """(P^+, -(1 - mu) P^-) of the electrical power v_a i_a."""
    return soft_pos(P_elec, smooth_width), -(1 - mu) * soft_pos(-P_elec, smooth_width)
