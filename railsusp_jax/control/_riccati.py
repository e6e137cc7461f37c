"""Continuous-time algebraic Riccati equation and LQR in pure JAX (float64).

``care(A, B, Q, R, N)`` returns the stabilising solution X of

    A'X + XA - (XB + N) R^{-1} (B'X + N') + Q = 0,

and ``lqr(A, B, Q, R, N)`` returns ``(K, S, E)`` in python-control's convention:
u = -K x minimises the integral of x'Qx + u'Ru + 2x'Nu, K = R^{-1}(B'S + N'),
E the closed-loop eigenvalues. (The paper's eq (13) prints ``u = Kx`` with MATLAB's K,
which is MATLAB's ``u = -Kx`` gain: with ``u = +Kx`` the loop is unstable.) Under jit/grad/jacfwd/vmap use
``care`` (then K = R^{-1}(B'X + N')) or :func:`railsusp_jax.control.lqr_design`.

Forward solve (no host callback; runs and shards on any device): the matrix sign
function of the Hamiltonian with determinant scaling (one LU per iteration gives both
the inverse and the determinant; 10 iterations on the vehicle, relative residual
~2e-13), then Newton refinement steps on the Riccati residual (each one Lyapunov solve
with the closed-loop matrix) until the relative residual is below 2e-15 (at most 3):
on the vehicle one step brings it to ~6e-16; ill-conditioned problems take more.

Derivative (``jax.custom_jvp``, implicit differentiation): with A_cl = A - BK the
tangent dX solves the Lyapunov equation A_cl' dX + dX A_cl = -sym(M),
M = dA'X + X dA - X dB K - K'dB'X - dN K - K'dN' + K'dR K + dQ. The solve is a
``jax.lax.custom_linear_solve`` that also carries the solve of the transposed operator, so
JAX transposes the rule for reverse mode: ``jax.jvp``/``jacfwd`` and ``jax.grad``/``vjp``/
``jacrev`` all go through the one ``care``. The transposition computes the adjoint formula:
for a cotangent Xbar it solves A_cl L + L A_cl' = -sym(Xbar) and returns
Abar = 2 X L, Bbar = -2 X L K', Nbar = -2 L K', Rbar = K L K', Qbar = L.

Checks (``check=True`` in :func:`lqr`, host side): [[Q, N], [N', R]] must be
positive semi-definite with R > 0, the residual below ``tol`` and the closed loop
stable (which fails for a non-stabilisable pair); otherwise
:class:`RiccatiError` says which.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._errors import NumericalError


class RiccatiError(NumericalError, RuntimeError):
    """The Riccati solve failed or its input violates the LQR assumptions."""


def _sym(X):
    return 0.5 * (X + X.T)


#: largest relative residual of the eigenvector Lyapunov solve that is accepted (else the sign-function iteration)
LYAPUNOV_TOL = 1e-10


def _lyapunov_eig(A, C):
    """X with A X + X A' = C, by the eigen-decomposition A = U diag(w) U^-1, and its relative residual.

    With Y = U^-1 X U^-T the equation is diagonal, (w_i + w_j) Y_ij = (U^-1 C U^-T)_ij: one
    ``eig``, one inverse and a few matrix products, ~5x cheaper than ``solve_sylvester`` (whose
    triangular back-substitution runs as a loop of small solves). One step of iterative
    refinement on the residual brings it to ~3e-12 relative on the vehicle's closed loops
    (cond(U) up to ~1e7); only a (nearly) defective A leaves it large."""
    w, U = jnp.linalg.eig(A)
    Ui = jnp.linalg.inv(U)
    D = w[:, None] + w[None, :]

    def apply(Cr):
        return jnp.real(U @ ((Ui @ Cr @ Ui.T) / D) @ U.T)

    def residual(X):
        return C - A @ X - X @ A.T

    X = apply(C)
    X = X + apply(residual(X))
    scale = jnp.maximum(2.0 * jnp.linalg.norm(A, 1) * jnp.linalg.norm(X, 1), jnp.linalg.norm(C, 1))
    rel = jnp.linalg.norm(residual(X), 1) / jnp.maximum(scale, 1e-300)
    return X, rel


def _lyapunov_one(A, C):
    """X with A X + X A' = C (:func:`_lyapunov_eig`); a solve whose refined residual exceeds
    ``LYAPUNOV_TOL`` (a nearly defective A) is redone by the sign-function iteration (:func:`_lyapunov_sign`)."""
    X, rel = _lyapunov_eig(A, C)
    return jax.lax.cond(rel <= LYAPUNOV_TOL, lambda: X, lambda: _lyapunov_sign(A, C))


def _newton_correction_one(A, C):
    """The Lyapunov solve of a Newton refinement step, or 0 where it is not accurate (the step is then
    skipped and the sign-function solution kept: no fallback to compile)."""
    X, rel = _lyapunov_eig(A, C)
    return jnp.where(rel <= LYAPUNOV_TOL, X, 0.0)


def _lyapunov_sign(A, C):
    """X with A X + X A' = C for a stable A (any, defective too) from the matrix sign function of
    M = [[A, -C], [0, -A']]: with T = [[I, X], [0, I]], M = T diag(A, -A') T^-1, so
    sign(M) = [[-I, 2X], [0, I]]. Only LU factorisations (:func:`_sign_function`): cheap to compile."""
    n = A.shape[0]
    M = jnp.block([[A, -C], [jnp.zeros_like(A), -A.T]])
    return 0.5 * _sign_function(M)[:n, n:]


#: Lyapunov solves loop over a vmapped batch instead of calling the batched LAPACK kernels
#: (which deadlocked inside vmapped while_loops on a 2-core CPU; see railsusp_jax/spectrum.py)
_lyapunov = jax.custom_batching.sequential_vmap(_lyapunov_one)
_newton_correction = jax.custom_batching.sequential_vmap(_newton_correction_one)


def _sign_function(H, max_iter: int = 100, tol: float = 1e-13):
    n2 = H.shape[0]

    def cond(state):
        k, Z, err = state
        return (k < max_iter) & (err > tol)

    I = jnp.eye(n2, dtype=H.dtype)

    def body(state):
        k, Z, _ = state
        lu, piv = jax.scipy.linalg.lu_factor(Z)
        Zi = jax.scipy.linalg.lu_solve((lu, piv), I)
        logdet = jnp.sum(jnp.log(jnp.abs(jnp.diag(lu))))
        c = jnp.exp(logdet / n2)
        # determinant scaling only while far from convergence
        Zn = 0.5 * (Z / c + c * Zi)
        err = jnp.linalg.norm(Zn - Z, 1) / jnp.linalg.norm(Zn, 1)
        return k + 1, Zn, err

    _, Z, _ = jax.lax.while_loop(cond, body, (0, H, jnp.inf))
    # one unscaled Newton step to polish
    return 0.5 * (Z + jnp.linalg.inv(Z))


def _residual(A, B, Q, R, N, X):
    XBN = X @ B + N
    return A.T @ X + X @ A - XBN @ jnp.linalg.solve(R, XBN.T) + Q


def _solve_forward(A, B, Q, R, N, refine: int = 3, tol: float = 2e-15):
    n = A.shape[0]
    Rinv_Nt = jnp.linalg.solve(R, N.T)
    A0 = A - B @ Rinv_Nt
    Q0 = _sym(Q - N @ Rinv_Nt)
    G = _sym(B @ jnp.linalg.solve(R, B.T))
    H = jnp.block([[A0, -G], [-Q0, -A0.T]])
    W = _sign_function(H)
    I = jnp.eye(n)
    lhs = jnp.concatenate([W[:n, n:], W[n:, n:] + I])
    rhs = -jnp.concatenate([W[:n, :n] + I, W[n:, :n]])
    Qf, Rf = jnp.linalg.qr(lhs)  # least squares [W12; W22 + I] X = -[W11 + I; W21]
    X = _sym(jax.scipy.linalg.solve_triangular(Rf, Qf.T @ rhs))

    def newton(_, X):
        K = jnp.linalg.solve(R, B.T @ X + N.T)
        Acl = A - B @ K
        Res = _sym(_residual(A, B, Q, R, N, X))
        return _sym(X + _newton_correction(Acl.T, -Res))

    def rel_residual(X):
        K = jnp.linalg.solve(R, B.T @ X + N.T)
        res = jnp.sum(jnp.abs(_residual(A, B, Q, R, N, X)))
        scale = jnp.maximum(jnp.maximum(jnp.sum(jnp.abs(A.T @ X)), jnp.sum(jnp.abs(Q))), jnp.sum(jnp.abs(K.T @ R @ K)))
        return res / jnp.maximum(scale, 1e-300)

    def cond(state):
        k, _, r = state
        return (k < refine) & (r > tol)

    def body(state):
        k, X, _ = state
        X = newton(k, X)
        return k + 1, X, rel_residual(X)

    return jax.lax.while_loop(cond, body, (0, X, rel_residual(X)))[1]


#: traced once per shape and shared: the custom rule's primal and its JVP rule both call it (inlined by XLA)
_solve_forward = jax.jit(_solve_forward)


def _tangent_lyapunov(Acl, C):
    """dX with Acl' dX + dX Acl = C, as a linear solve JAX can transpose.

    ``jax.lax.custom_linear_solve`` records the operator X -> Acl' X + X Acl, its inverse
    (``_lyapunov(Acl.T, .)``) and the inverse of its transpose: the transpose under the
    Frobenius product is Y -> Acl Y + Y Acl', inverted by ``_lyapunov(Acl, .)``. Linear in C
    only (Acl is a constant of the solve), so reverse mode transposes it into that adjoint solve."""

    def matvec(X):
        return Acl.T @ X + X @ Acl

    return jax.lax.custom_linear_solve(matvec, C, solve=lambda _, b: _lyapunov(Acl.T, b),
                                       transpose_solve=lambda _, b: _lyapunov(Acl, b))


@jax.custom_jvp
def _care(A, B, Q, R, N):
    """Stabilising solution X of the CARE with cross term N (pure JAX; jvp/jacfwd and grad/vjp/jacrev)."""
    return _solve_forward(A, B, Q, R, N)


@_care.defjvp
def _care_jvp_rule(primals, tangents):
    """Tangent of the CARE: A_cl' dX + dX A_cl = -sym(M) with
    M = dA'X + X dA - X dB K - K'dB'X - dN K - K'dN' + K'dR K + dQ (linear in the tangents)."""
    A, B, Q, R, N = primals
    dA, dB, dQ, dR, dN = tangents
    X = _solve_forward(A, B, Q, R, N)
    K = jnp.linalg.solve(R, B.T @ X + N.T)
    Acl = A - B @ K
    M = (dA.T @ X + X @ dA - X @ dB @ K - K.T @ dB.T @ X - dN @ K - K.T @ dN.T + K.T @ dR @ K + dQ)
    dX = _tangent_lyapunov(Acl, -_sym(M))
    return X, _sym(dX)


#: compiled once per shape also when called outside jit (the solver's loops are otherwise re-staged on
#: every eager call); inside jit/grad/jacfwd/vmap it is inlined like any function
care = jax.jit(_care)
care.__doc__ = _care.__doc__


def _default_N(B, N):
    return jnp.zeros((B.shape[0], B.shape[1])) if N is None else N


def riccati_diagnostics(A, B, Q, R, N, X) -> dict:
    """Relative residual, closed-loop eigenvalues, definiteness of the weights."""
    A, B, Q, R, N, X = (np.asarray(v, dtype=float) for v in (A, B, Q, R, N, X))
    W = np.block([[Q, N], [N.T, R]])
    wmin = np.min(np.linalg.eigvalsh(0.5 * (W + W.T)))
    rmin = float(np.min(np.linalg.eigvalsh(0.5 * (R + R.T))))
    if not np.all(np.isfinite(X)):
        return {"residual": float("inf"), "closed_loop_eigenvalues": np.full(A.shape[0], np.nan + 0j),
                "weight_min_eigenvalue": float(wmin), "weight_scale": float(np.max(np.abs(W))),
                "R_min_eigenvalue": rmin, "finite": False}
    K = np.linalg.solve(R, B.T @ X + N.T)
    XBN = X @ B + N
    res = A.T @ X + X @ A - XBN @ np.linalg.solve(R, XBN.T) + Q  # in numpy: no dispatch of small jax ops
    scale = max(np.linalg.norm(A.T @ X, 1), np.linalg.norm(Q, 1), np.linalg.norm(K.T @ R @ K, 1), 1e-300)
    return {
        "residual": float(np.linalg.norm(res, 1) / scale),
        "closed_loop_eigenvalues": np.linalg.eigvals(A - B @ K),
        "weight_min_eigenvalue": float(wmin),
        "weight_scale": float(np.max(np.abs(W))),
        "R_min_eigenvalue": rmin,
        "finite": bool(np.all(np.isfinite(X))),
    }


def check_riccati(A, B, Q, R, N, X, tol: float = 1e-8) -> dict:
    """Raise :class:`RiccatiError` naming the violated condition; else the diagnostics."""
    d = riccati_diagnostics(A, B, Q, R, N, X)
    if d["R_min_eigenvalue"] <= 0:
        raise RiccatiError(f"R is not positive definite (min eigenvalue {d['R_min_eigenvalue']:.3e})")
    if d["weight_min_eigenvalue"] < -1e-10 * d["weight_scale"]:
        raise RiccatiError("the weight matrix [[Q, N], [N', R]] is indefinite "
                           f"(min eigenvalue {d['weight_min_eigenvalue']:.3e})")
    if not d["finite"]:
        raise RiccatiError("Riccati solve returned non-finite values (pair (A, B) not stabilisable?)")
    eig = d["closed_loop_eigenvalues"]
    if np.max(eig.real) >= 0:
        raise RiccatiError(f"closed loop is not stable (max Re = {np.max(eig.real):.3e}); "
                           "(A, B) is not stabilisable or the Hamiltonian has imaginary-axis eigenvalues")
    if not d["residual"] <= tol:
        raise RiccatiError(f"Riccati residual {d['residual']:.3e} above tolerance {tol:.1e}")
    return d


def lqr(A, B, Q, R, N=None, check: bool = True, tol: float = 1e-8):
    """python-control-style ``(K, S, E)`` for u = -K x; checked unless ``check=False``."""
    A, B, Q, R = (jnp.asarray(v, dtype=jnp.float64) for v in (A, B, Q, R))
    N = _default_N(B, None if N is None else jnp.asarray(N, dtype=jnp.float64))
    X = care(A, B, Q, R, N)
    K = jnp.linalg.solve(R, B.T @ X + N.T)
    if check:
        d = check_riccati(A, B, Q, R, N, X, tol)
        E = d["closed_loop_eigenvalues"]
    else:
        E = jnp.linalg.eigvals(A - B @ K)
    return K, X, E
