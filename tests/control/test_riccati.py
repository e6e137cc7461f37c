"""care/lqr against scipy.linalg.solve_continuous_are and control.lqr; the implicit derivative (forward and
reverse mode) vs FD, the explicit adjoint formula, under vmap and jit."""

import control
import hypothesis.strategies as st
import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg as sl
from hypothesis import HealthCheck, given, settings

from railsusp_jax.control import (K_FRUGAL_RHO, K_O_RHO, RiccatiError, care, check_riccati, lqr, lqr_weights,
                                  riccati_diagnostics)


def scaled_oracle(solver, A, B, Q, R, N):
    """Run an oracle on the same problem with the input in units that make R ~ 1.

    The vehicle's R is ~5e-11 (N^-2); scipy's solver on the raw problem leaves a
    relative Riccati residual of ~1e-8 (ours: ~1e-16), so it is given the
    equivalent problem u = s u~ (B~ = B s, R~ = s^2 R, N~ = N s); X is invariant
    and K = s K~."""
    s = 1.0 / np.sqrt(np.mean(np.diag(R)))
    out = solver(A, B * s, Q, R * s * s, N * s)
    return out, s


def assert_same_eigs(a, b, rtol):
    a, b = np.asarray(a), list(np.asarray(b))
    for z in a:
        k = int(np.argmin([abs(z - w) for w in b]))
        assert abs(z - b[k]) <= rtol * max(abs(z), 1e-12), (z, b[k])
        b.pop(k)


def vehicle_problem(rho):
    import railsusp_jax as rs
    return [np.asarray(v) for v in lqr_weights(rs.VehicleParams(), rho)]


@pytest.mark.parametrize("rho", [K_O_RHO, K_FRUGAL_RHO])
def test_vehicle_lqr_matches_scipy_and_control(rho):
    A, B, Q, R, N = vehicle_problem(rho)
    K, S, E = lqr(A, B, Q, R, N)
    K, S, E = np.asarray(K), np.asarray(S), np.asarray(E)
    Xs, s = scaled_oracle(lambda A, B, Q, R, N: sl.solve_continuous_are(A, B, Q, R, s=N), A, B, Q, R, N)
    assert np.linalg.norm(S - Xs) / np.linalg.norm(Xs) < 1e-9
    (Kc, Sc, Ec), s = scaled_oracle(lambda A, B, Q, R, N: control.lqr(A, B, Q, R, N), A, B, Q, R, N)
    Kc = np.asarray(Kc) * s
    assert np.linalg.norm(K - Kc) / np.linalg.norm(Kc) < 1e-9
    assert np.linalg.norm(S - Sc) / np.linalg.norm(Sc) < 1e-9
    assert_same_eigs(E, Ec, 1e-9)
    assert np.max(E.real) < 0
    assert riccati_diagnostics(A, B, Q, R, N, S)["residual"] < 1e-13


@st.composite
def stabilisable_systems(draw):
    # few distinct shapes (each one compiles the solver once); values vary freely
    n = draw(st.sampled_from([3, 6]))
    m = draw(st.sampled_from([1, 2]))
    seed = draw(st.integers(0, 2**31 - 1))
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) * draw(st.floats(0.2, 3.0))
    B = rng.standard_normal((n, m))  # generic B: (A, B) controllable with probability 1
    L = rng.standard_normal((n + m, n + m))
    W = L @ L.T + 1e-3 * np.eye(n + m)  # [[Q, N], [N', R]] positive definite
    return A, B, W[:n, :n], W[n:, n:], W[:n, n:]


def newton_refined(A, B, Q, R, N, X):
    """One Newton (Kleinman) step on an oracle's solution, by scipy's own Lyapunov solver.

    On ill-conditioned draws (|X| ~ 1e8) scipy's and python-control's CARE solutions carry a
    relative residual of ~1e-8 and differ from each other by ~1e-8, so comparing ours with
    them raw at 1e-9 tests the oracles, not us; one refinement step (independent code) brings
    the oracle to the same ~1e-12 residual as ours."""
    XBN = X @ B + N
    Res = A.T @ X + X @ A - XBN @ np.linalg.solve(R, XBN.T) + Q
    Acl = A - B @ np.linalg.solve(R, XBN.T)
    return X + sl.solve_continuous_lyapunov(Acl.T, -Res)


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(stabilisable_systems())
def test_random_systems_match_oracles(sysm):
    A, B, Q, R, N = sysm
    K, S, E = lqr(A, B, Q, R, N)
    Xs = sl.solve_continuous_are(A, B, Q, R, s=N)
    Kc, Sc, Ec = control.lqr(A, B, Q, R, N)
    rel = lambda a, b: np.linalg.norm(np.asarray(a) - b) / max(np.linalg.norm(b), 1e-300)  # noqa: E731
    res = lambda X: riccati_diagnostics(A, B, Q, R, N, X)["residual"]  # noqa: E731
    # our residual is no worse than either oracle's (and small in absolute terms)
    assert res(S) <= max(1e-12, res(Xs), res(np.asarray(Sc)))
    Xr, Scr = newton_refined(A, B, Q, R, N, Xs), newton_refined(A, B, Q, R, N, np.asarray(Sc))
    assert rel(S, Xr) < 1e-9 and rel(S, Scr) < 1e-9
    Kr = np.linalg.solve(R, B.T @ Scr + N.T)
    assert rel(K, Kr) < 1e-9
    # the raw oracles agree with us wherever they are accurate themselves
    if max(res(Xs), res(np.asarray(Sc))) < 1e-12:
        assert rel(S, Xs) < 1e-9 and rel(K, np.asarray(Kc)) < 1e-9 and rel(S, np.asarray(Sc)) < 1e-9
    assert_same_eigs(E, Ec, 1e-8)


def test_riccati_derivatives_match_central_differences():
    """The one implicit rule of ``care`` in both modes (``jax.jvp`` and ``jax.grad``, the latter JAX's transpose
    of the former) for A, B, Q, R, N vs central FD, with a step study: the relative error falls like h^2
    from h = 1e-3 (~1e-6..1e-9) to round-off (~1e-11..1e-10 at h ~ 1e-4..1e-5) and grows again below;
    h = 1e-6 (the step this test used alone before) is within 1e-6."""
    rng = np.random.default_rng(1)
    n, m = 5, 2
    A = rng.standard_normal((n, n))
    B = rng.standard_normal((n, m))
    L = rng.standard_normal((n + m, n + m))
    W = L @ L.T + 0.1 * np.eye(n + m)
    args = [jnp.asarray(v) for v in (A, B, W[:n, :n], W[n:, n:], W[:n, n:])]
    Wt = jnp.asarray(rng.standard_normal((n, n)))
    f = lambda *a: jnp.sum(Wt * care(*a))  # noqa: E731
    g = jax.grad(f, argnums=(0, 1, 2, 3, 4))(*args)
    for i, name in enumerate("ABQRN"):
        D = rng.standard_normal(args[i].shape)
        if name in "QR":
            D = D + D.T
        D = jnp.asarray(D)
        an = float(jnp.sum(g[i] * D))
        tangents = [jnp.zeros_like(v) for v in args]
        tangents[i] = D
        fwd = float(jax.jvp(f, args, tangents)[1])
        assert abs(fwd - an) <= 1e-12 * abs(an), name
        errs = {}
        for h in (1e-3, 1e-4, 1e-5, 1e-6, 1e-7):
            ap, am = list(args), list(args)
            ap[i], am[i] = args[i] + h * D, args[i] - h * D
            errs[h] = abs(float(f(*ap) - f(*am)) / (2 * h) - an) / abs(an)
        assert errs[1e-4] < 0.02 * errs[1e-3] or errs[1e-3] < 1e-8, (name, errs)  # h^2: ~two decades a decade
        assert min(errs.values()) < 1e-8, (name, errs)
        assert errs[1e-6] < 1e-6, (name, errs)


def _adjoint_formula(A, B, R, N, X, Xbar):
    """The cotangents of (A, B, Q, R, N) by the explicit adjoint formula (the custom VJP ``care`` had before
    its JVP rule was made transposable): A_cl L + L A_cl' = -sym(Xbar), then
    Abar = 2XL, Bbar = -2XLK', Qbar = L, Rbar = KLK', Nbar = -2LK'. Solved here by scipy."""
    K = np.linalg.solve(R, B.T @ X + N.T)
    Acl = A - B @ K
    L = sl.solve_continuous_lyapunov(Acl, -0.5 * (Xbar + Xbar.T))
    L = 0.5 * (L + L.T)
    return 2 * X @ L, -2 * X @ L @ K.T, L, K @ L @ K.T, -2 * L @ K.T


@pytest.mark.parametrize("rho", [K_O_RHO, K_FRUGAL_RHO])
def test_reverse_mode_is_the_adjoint_formula_and_jacfwd_equals_jacrev_on_the_vehicle(rho):
    """jax.grad through the transposed tangent rule equals the explicit adjoint formula on the vehicle
    (1e-10 relative; the former custom_vjp matched it to ~1e-16), and jacfwd equals jacrev."""
    args = [jnp.asarray(v) for v in vehicle_problem(rho)]
    rng = np.random.default_rng(7)
    Xbar = rng.standard_normal(args[0].shape)
    f = lambda *a: jnp.sum(jnp.asarray(Xbar) * care(*a))  # noqa: E731
    g = jax.jit(jax.grad(f, argnums=(0, 1, 2, 3, 4)))(*args)
    A, B, Q, R, N = (np.asarray(v) for v in args)
    ref = _adjoint_formula(A, B, R, N, np.asarray(care(*args)), Xbar)
    for name, a, b in zip("ABQRN", g, ref):
        assert np.linalg.norm(np.asarray(a) - b) / np.linalg.norm(b) < 1e-10, name
    h = lambda s: care(args[0], args[1], args[2] * s[0], args[3] * s[1], args[4] * s[2])  # noqa: E731
    s0 = jnp.ones(3)
    Jf, Jr = jax.jacfwd(h)(s0), jax.jacrev(h)(s0)
    assert float(jnp.linalg.norm(Jf - Jr) / jnp.linalg.norm(Jf)) < 1e-10


def test_derivatives_under_vmap_and_jit():
    """The linear solve of the tangent rule batched: vmap over a primal (R, a constant of the solve) and over
    tangents, of grad and of jvp, under jit, equals one-by-one derivatives."""
    A, B, Q, R, N = [jnp.asarray(v) for v in vehicle_problem(K_O_RHO)]
    rng = np.random.default_rng(5)
    Wt = jnp.asarray(rng.standard_normal(A.shape))
    dR = jnp.asarray(rng.standard_normal(R.shape))
    dR = dR + dR.T
    Rs = jnp.stack([R, 2 * R, 3 * R])
    f = lambda R: jnp.sum(Wt * care(A, B, Q, R, N))  # noqa: E731
    tan = lambda R, dR: jax.jvp(lambda r: care(A, B, Q, r, N), (R,), (dR,))[1]  # noqa: E731
    gb = jax.jit(jax.vmap(jax.grad(f)))(Rs)
    tb = jax.jit(jax.vmap(tan))(Rs, jnp.stack([dR, -dR, 0.5 * dR]))
    tt = jax.jit(jax.vmap(tan, in_axes=(None, 0)))(R, jnp.stack([dR, -dR]))  # jacfwd's pattern
    for k, c in enumerate((1.0, -1.0, 0.5)):
        g1 = jax.grad(f)(Rs[k])
        assert float(jnp.linalg.norm(gb[k] - g1) / jnp.linalg.norm(g1)) < 1e-12
        t1 = tan(Rs[k], c * dR)
        assert float(jnp.linalg.norm(tb[k] - t1) / jnp.linalg.norm(t1)) < 1e-12
        assert float(jnp.sum(Wt * t1)) == pytest.approx(float(jnp.sum(g1 * c * dR)), rel=1e-11)
    t0 = tan(R, dR)
    assert float(jnp.linalg.norm(tt[0] - t0) / jnp.linalg.norm(t0)) < 1e-12
    assert float(jnp.linalg.norm(tt[1] + t0) / jnp.linalg.norm(t0)) < 1e-12


def test_lyapunov_solver_matches_scipy_and_falls_back_when_nearly_defective():
    """The eigenvector Lyapunov solve (A X + X A' = C) against scipy's Bartels-Stewart, on the
    vehicle's closed loops (cond of the eigenvectors 1e3..1e7) and on a nearly defective matrix
    (a Jordan block: its eigenvector matrix is singular, the refined residual ~0.25, so only the
    sign-function iteration it falls back to can match scipy); batched (vmap) solves equal one-by-one solves."""
    import railsusp_jax as rs
    from railsusp_jax.control._riccati import LYAPUNOV_TOL, _lyapunov, _lyapunov_one

    rng = np.random.default_rng(3)
    mats = []
    for rho in (K_O_RHO, K_FRUGAL_RHO):
        A, B, Q, R, N = vehicle_problem(rho)
        K = np.asarray(lqr(A, B, Q, R, N)[0])
        mats.append(A - B @ K)
    mats.append(-np.eye(6) + np.diag(np.full(5, 3.0), 1))  # eigenvalue -1 six-fold, one Jordan block
    for A in mats:
        C = rng.standard_normal(A.shape)
        C = C + C.T
        ref = sl.solve_continuous_lyapunov(A, C)
        X = np.asarray(jax.jit(_lyapunov_one)(jnp.asarray(A), jnp.asarray(C)))
        scale = 2 * np.linalg.norm(A, 1) * np.linalg.norm(X, 1)
        assert np.linalg.norm(A @ X + X @ A.T - C, 1) / scale < LYAPUNOV_TOL
        assert np.linalg.norm(X - ref) / np.linalg.norm(ref) < 1e-8
    A = jnp.asarray(mats[0])
    Cs = jnp.asarray(rng.standard_normal((3,) + mats[0].shape))
    Xb = jax.jit(jax.vmap(_lyapunov, in_axes=(None, 0)))(A, Cs)
    for k in range(3):
        np.testing.assert_allclose(np.asarray(Xb[k]), np.asarray(_lyapunov_one(A, Cs[k])), rtol=0, atol=1e-12 *
                                   float(jnp.max(jnp.abs(Xb[k]))))


def test_vmap_and_jit_care():
    A, B, Q, R, N = [jnp.asarray(v) for v in vehicle_problem(K_O_RHO)]
    Xb = jax.jit(jax.vmap(care, in_axes=(None, None, None, 0, None)))(A, B, Q, jnp.stack([R, 2 * R]), N)
    X1 = care(A, B, Q, 2 * R, N)
    assert np.linalg.norm(Xb[1] - X1) / np.linalg.norm(X1) < 1e-12


def test_errors_are_reported():
    A = np.array([[1.0, 0.0], [0.0, 2.0]])
    B = np.array([[1.0], [0.0]])  # second unstable mode uncontrollable -> not stabilisable
    with pytest.raises(RiccatiError, match="stable|non-finite|residual"):
        lqr(A, B, np.eye(2), np.eye(1))
    A2, B2 = -np.eye(2), np.eye(2)
    with pytest.raises(RiccatiError, match="indefinite"):
        lqr(A2, B2, np.eye(2), np.eye(2), N=3 * np.eye(2))
    with pytest.raises(RiccatiError, match="R is not positive definite"):
        lqr(A2, B2, np.eye(2), -np.eye(2))
    X = np.asarray(care(*[jnp.asarray(v) for v in (A2, B2, np.eye(2), np.eye(2), np.zeros((2, 2)))]))
    with pytest.raises(RiccatiError, match="residual"):
        check_riccati(A2, B2, np.eye(2), np.eye(2), np.zeros((2, 2)), X * 1.01)
