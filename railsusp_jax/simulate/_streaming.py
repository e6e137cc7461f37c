"""Batched FOH runs that stream their metrics: many designs, no stored trajectories.

For a sweep only the ride RMS, the maximum strokes and the works A+- of each design
are needed, so the recurrence x_{k+1} = Phi x_k + Gamma_0 w_k + Gamma_1 (w_{k+1} - w_k)
of B designs runs as one ``lax.scan`` whose step is a batched mat-vec (B x n x n) and
whose carry accumulates the sums of squares, the maxima and the trapezoidal works. A
design costs 2 n^2 + 2 n_out n flops per step (n = 34, 19 outputs: 3.6 kflop) and
O(n) memory instead of O(N n).

Outputs accumulated (SI): sum of squares of the ride rows (yc, psic, thetac, yc1, yc2),
max |z_i|, max |primary deflection|, and the trapezoidal integrals of (U zdot)^+ and
(U zdot)^- summed over the two actuators.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ._engines import foh_discretize

RIDE_ROWS = ("yc_dd", "psic_dd", "thetac_dd", "yc1_dd", "yc2_dd")


def _rows(system, names):
    idx = jnp.array([system.outputs.index(n) for n in names])
    return system.C[idx], system.D[idx]


def stream_metrics(systems, w, dt, n_valid=None):
    """Accumulated metrics of a batch of linear systems (leading axis B) driven by inputs w.

    ``systems``: an LTISystem whose arrays carry a leading batch axis (``jax.vmap`` of a builder);
    ``w``: (B, N+1, 4) per design, or (N+1, 4) shared; ``dt`` (B,) or scalar. Returns a dict of (B,) arrays: ``ss`` (B, 5) sums of squares of the
    ride rows, ``n`` samples, ``secondary_max``, ``primary_max``, ``A_plus``, ``A_minus``."""
    dt = jnp.broadcast_to(jnp.asarray(dt), (systems.A.shape[0],))
    Phi, G0, G1 = jax.vmap(foh_discretize)(systems.A, systems.E, dt)
    names = RIDE_ROWS + ("z1", "z2", "primary1", "primary2", "primary3", "primary4", "U1", "U2", "zdot1", "zdot2")
    C, D = jax.vmap(lambda s: _rows(s, names))(systems)  # (B, 15, n), (B, 15, 4)
    B = Phi.shape[0]
    w = jnp.broadcast_to(w, (B,) + w.shape[-2:])
    N = w.shape[1]
    n_valid = N if n_valid is None else n_valid
    # everything that does not depend on the state, for all steps at once (batched matmuls):
    # the drive Gamma_0 w_k + Gamma_1 (w_{k+1} - w_k) (N-1, B, n) and the feed-through D w_k (N, B, 15)
    drive = jnp.einsum("bij,bkj->kbi", G0 - G1, w[:, :-1]) + jnp.einsum("bij,bkj->kbi", G1, w[:, 1:])
    feed = jnp.einsum("boj,bkj->kbo", D, w)
    k = jnp.arange(N)
    valid = (k < n_valid).astype(w.dtype)
    edge = jnp.where((k == 0) | (k == n_valid - 1), 0.5, 1.0) * valid

    def accumulate(acc, y, v, e):
        ss, zmax, pmax, ap, am = acc
        P = y[:, 11:13] * y[:, 13:15]
        return (ss + v * y[:, :5] ** 2, jnp.maximum(zmax, v * jnp.max(jnp.abs(y[:, 5:7]), axis=1)),
                jnp.maximum(pmax, v * jnp.max(jnp.abs(y[:, 7:11]), axis=1)),
                ap + e * jnp.sum(jnp.maximum(P, 0.0), axis=1), am + e * jnp.sum(jnp.maximum(-P, 0.0), axis=1))

    n = Phi.shape[1]
    zeros = jnp.zeros(B)
    acc0 = accumulate((jnp.zeros((B, len(RIDE_ROWS))), zeros, zeros, zeros, zeros), feed[0], valid[0], edge[0])

    def step(carry, inp):
        x, acc = carry
        g, f, v, e = inp
        x = jnp.einsum("bij,bj->bi", Phi, x) + g
        y = jnp.einsum("boj,bj->bo", C, x) + f
        return (x, accumulate(acc, y, v, e)), None

    (_, acc), _ = jax.lax.scan(step, (jnp.zeros((B, n)), acc0), (drive, feed[1:], valid[1:], edge[1:]))
    ss, zmax, pmax, ap, am = acc
    return {"ss": ss, "n": jnp.asarray(n_valid), "secondary_max": zmax, "primary_max": pmax,
            "A_plus": ap * dt, "A_minus": am * dt}


def ride_from_sums(ss, n):
    """RMS ride indices (SI) from the streamed sums of squares."""
    r = jnp.sqrt(ss / n)
    yc, psic, thetac, yc1, yc2 = (r[..., i] for i in range(5))
    return {"yc": yc, "yc1": yc1, "yc2": yc2, "yca": (yc + yc1 + yc2) / 3.0, "psic": psic, "thetac": thetac}
