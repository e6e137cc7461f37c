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
import numpy as np

from ._params import is_traced


def loss_coefficient(name: str, value, *, below_one: bool = False):
    """``value`` of a loss coefficient (eta, mu) checked against [0, 1] (``below_one``: [0, 1)).

    A concrete value outside is a ``ValueError`` naming ``name``; a traced one becomes NaN there
    (the returned status: every energy formed from it is NaN; derivatives of valid values unchanged)."""
    if value is None:
        raise ValueError(f"{name}: a loss coefficient is needed (a number in [0, 1{')' if below_one else ']'})")
    hi = "1)" if below_one else "1]"
    if isinstance(value, (bool, str, bytes)):
        raise ValueError(f"{name}: a loss coefficient must be a number in [0, {hi}, got {value!r}")
    if is_traced(value):
        ok = (value >= 0) & ((value < 1) if below_one else (value <= 1))
        return jnp.where(ok, value, jnp.nan)
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: a loss coefficient must be a number in [0, {hi}, got {value!r}") from None
    ok = np.isfinite(arr) & (arr >= 0) & ((arr < 1) if below_one else (arr <= 1))
    if not np.all(ok):
        v = float(np.ravel(arr)[np.argmin(np.ravel(ok))])
        raise ValueError(f"{name}: a loss coefficient must lie in [0, {hi}, got {v:g}")
    return value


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
