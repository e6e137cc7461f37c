"""Metrics of a batch of linear systems without their trajectories (the sweep summaries).

Kept for callers of the streaming API of earlier versions: the blocked FOH recurrence
(:func:`railsusp_jax.simulate.foh_outputs`) made the step-by-step streaming scan
unnecessary; a batch now runs as ``vmap`` of the FOH engine (batched matrix products)
and is reduced to the same sums. Sweeps call ``simulate`` + ``metrics`` directly.

Outputs (SI): sums of squares of the ride rows (yc, psic, thetac, yc1, yc2), max |z_i|,
max |primary deflection|, and the trapezoidal works of (U zdot)^+ and (U zdot)^- summed
over the two actuators.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._engines import FOHSimulator

RIDE_ROWS = ("yc_dd", "psic_dd", "thetac_dd", "yc1_dd", "yc2_dd")


def stream_metrics(systems, w, dt, n_valid=None):
    """Accumulated metrics of a batch of linear systems (leading axis B) driven by inputs w.

    ``systems``: an LTISystem whose arrays carry a leading batch axis (``jax.vmap`` of a builder);
    ``w``: (B, N+1, 4) per design, or (N+1, 4) shared; ``dt`` (B,) or scalar. Returns a dict of (B,)
    arrays: ``ss`` (B, 5) sums of squares of the ride rows, ``n`` samples, ``secondary_max``,
    ``primary_max``, ``A_plus``, ``A_minus``."""
    B = systems.A.shape[0]
    dt = jnp.broadcast_to(jnp.asarray(dt), (B,))
    w = jnp.broadcast_to(w, (B,) + w.shape[-2:])
    N = w.shape[1]
    n_valid = N if n_valid is None else n_valid
    k = jnp.arange(N)
    valid = (k < n_valid).astype(w.dtype)
    edge = jnp.where((k == 0) | (k == n_valid - 1), 0.5, 1.0) * valid

    def one(system, w, dt):
        y = FOHSimulator()(system, w, dt).y
        col = lambda name: y[:, system.outputs.index(name)]  # noqa: E731
        ss = jnp.stack([jnp.sum(valid * col(r) ** 2) for r in RIDE_ROWS])
        zmax = jnp.max(valid[:, None] * jnp.abs(jnp.stack([col("z1"), col("z2")], 1)))
        pmax = jnp.max(valid[:, None] * jnp.abs(jnp.stack([col(f"primary{i}") for i in range(1, 5)], 1)))
        P = jnp.stack([col("U1") * col("zdot1"), col("U2") * col("zdot2")], 1)
        ap = jnp.sum(edge[:, None] * jnp.maximum(P, 0.0)) * dt
        am = jnp.sum(edge[:, None] * jnp.maximum(-P, 0.0)) * dt
        return ss, zmax, pmax, ap, am

    ss, zmax, pmax, ap, am = jax.vmap(one)(systems, w, dt)
    return {"ss": ss, "n": jnp.asarray(n_valid), "secondary_max": zmax, "primary_max": pmax,
            "A_plus": ap, "A_minus": am}


def ride_from_sums(ss, n):
    """RMS ride indices (SI) from the streamed sums of squares."""
    r = jnp.sqrt(ss / n)
    yc, psic, thetac, yc1, yc2 = (r[..., i] for i in range(5))
    return {"yc": yc, "yc1": yc1, "yc2": yc2, "yca": (yc + yc1 + yc2) / 3.0, "psic": psic, "thetac": thetac}
