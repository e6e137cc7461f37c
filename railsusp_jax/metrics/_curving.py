"""Quasi-static curving: the settled secondary stroke of a closed loop under a steady lateral load.

In a curve taken with cant deficiency the car body and the bogie frames feel a steady lateral
acceleration a_lat (m/s^2; ``model.lateral_load``, docs/conventions.md). For a stable linear loop
xdot = A x + b a_lat (b: the plant's ``F_load`` in the vehicle's 34 states, zeros in any actuator
states) the state settles at the equilibrium x_ss = -A^-1 b a_lat, and the secondary strokes at
z_ss = C_z x_ss. With state feedback U = -K x the active force is part of that equilibrium: a gain
that cancels the secondary spring lets the body float outwards (a large settled stroke).

Over both curve directions the peak stroke in a curve with track irregularity is exactly
max_i (|z_ss,i| + max_t |z_i(t)|) (the irregularity response z_i(t) does not depend on the load).
"""

from __future__ import annotations

import jax.numpy as jnp


def quasi_static_stroke(system, F_load, lateral_acceleration) -> jnp.ndarray:
    """Settled secondary strokes (z1, z2) in m of ``system`` under a steady lateral acceleration.

    Arguments:
        system: a linear closed loop (``LTISystem`` with outputs ``z1``, ``z2``; its first 34 states
            the vehicle's, as :func:`railsusp_jax.control.close_loop` builds them).
        F_load: the plant's load column (34,), 1/s^2 per m/s^2 (``ActivePlant.F_load``).
        lateral_acceleration: the steady lateral acceleration a_lat (m/s^2).

    Returns:
        (2,) array: z_ss = -C_z A^-1 b a_lat (m); differentiable in every argument."""
    A = system.A
    b = jnp.zeros(A.shape[0], dtype=A.dtype).at[:F_load.shape[0]].set(F_load) * lateral_acceleration
    x_ss = -jnp.linalg.solve(A, b)
    rows = jnp.stack([system.C[system.index("z1")], system.C[system.index("z2")]])
    return rows @ x_ss


def curving_stroke(dynamic_peak, settled) -> jnp.ndarray:
    """Peak secondary stroke (m) over both curve directions: max_i (|z_ss,i| + peak_i), peaks per actuator."""
    return jnp.max(jnp.abs(jnp.asarray(settled)) + jnp.asarray(dynamic_peak), axis=-1)
