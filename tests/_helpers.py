"""Helpers shared by the tests (import as ``from tests._helpers import ...``)."""

import jax.numpy as jnp
import numpy as np


def central_difference(f, x, k, rel_step=1e-4):
    """d f / d x_k by a central difference with a relative step (f: array -> scalar)."""
    x = np.asarray(x, dtype=float)
    h = rel_step * abs(x[k])
    xp, xm = x.copy(), x.copy()
    xp[k] += h
    xm[k] -= h
    return float((f(jnp.asarray(xp)) - f(jnp.asarray(xm))) / (2 * h))
