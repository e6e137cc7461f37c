"""Closed-loop stability measures with exact derivatives: spectral abscissa and least damping.

``stability_measures(A) = (max Re lambda, min zeta)`` with zeta = -Re lambda / |lambda| over
the eigenvalues with |lambda| > 1e-6. Derivatives of a simple eigenvalue:
d lambda_k = (V^-1 dA V)_kk (V the right eigenvectors), so both measures get a
``custom_jvp`` whose tangent is linear in dA (forward and reverse mode).

Batching. The eigen-decomposition and the complex inverse run under
``jax.custom_batching.sequential_vmap``: under ``vmap`` they loop over the batch instead of
calling the batched LAPACK kernels. Those kernels split the batch over XLA's intra-op
thread pool (``jax::ParallelBatchMap``); called from a pool thread inside a vmapped
``while_loop`` on a 2-core machine every pool thread ended up waiting on the others
(deadlock, gdb trace in ``lapack_ztrsm_ffi``; jax 0.10.2). The loop costs nothing here:
the matrices are 34 x 34 or 46 x 46.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp


@jax.custom_batching.sequential_vmap
def _measures_and_gradients(A):
    w, V = jnp.linalg.eig(A)
    Vinv = jnp.linalg.inv(V)
    x, y = jnp.real(w), jnp.imag(w)
    r = jnp.abs(w)
    k_abs = jnp.argmax(x)
    ok = r > 1e-6
    zeta = jnp.where(ok, -x / jnp.where(ok, r, 1.0), 1.0)
    k_z = jnp.argmin(zeta)

    def outer(k):  # d lambda_k / d A[i, j] = Vinv[k, i] V[j, k]
        return jnp.outer(Vinv[k, :], V[:, k])

    G_abs = jnp.real(outer(k_abs))
    xk, yk, rk = x[k_z], y[k_z], r[k_z]
    Oz = outer(k_z)
    G_z = (-(yk**2) / rk**3) * jnp.real(Oz) + (xk * yk / rk**3) * jnp.imag(Oz)
    G_z = jnp.where(ok[k_z], G_z, 0.0)
    return x[k_abs], zeta[k_z], G_abs, G_z


@jax.custom_jvp
def stability_measures(A):
    """(spectral abscissa, least damping ratio) of the real matrix A."""
    a, z, _, _ = _measures_and_gradients(A)
    return a, z


@stability_measures.defjvp
def _stability_jvp(primals, tangents):
    (A,), (dA,) = primals, tangents
    a, z, Ga, Gz = _measures_and_gradients(A)
    return (a, z), (jnp.sum(Ga * dA), jnp.sum(Gz * dA))
