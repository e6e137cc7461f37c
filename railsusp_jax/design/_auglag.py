"""Augmented-Lagrangian solver that runs entirely in JAX (optax L-BFGS inner loop).

For min f(x) s.t. c(x) <= 0 and lo <= x <= hi (bounds become constraints) the
Powell-Hestenes-Rockafellar function

    L(x; lam, r) = f(x) + (1 / 2r) sum_i [ max(0, lam_i + r c_i(x))^2 - lam_i^2 ]

is minimised by ``optax.lbfgs`` (zoom line search) in a ``lax.while_loop``; then
lam <- max(0, lam + r c(x)), and the penalty r grows by ``penalty_growth`` when the
violation did not fall by 4x. The whole solve is one pure, jit-compiled function of
(x0, args): ``jax.vmap`` over args gives e.g. the best design for every (eta, mu) of a
grid in one call (:func:`design_map`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax

from ._problem import CoDesignProblem


def LINESEARCH():
    """Backtracking (Armijo) line search: a single while_loop without branches, so a vmapped
    solve does not evaluate both sides of the zoom search's conditionals for every member."""
    return optax.scale_by_backtracking_linesearch(max_backtracking_steps=30, store_grad=True)


def _parts(fun, lo, hi, args, inner, penalty_growth, grad_tol, first_tol):
    """(cons, outer_step) of the method: shared by the scanned solve and the checkpointed loop."""
    lo, hi = jnp.asarray(lo), jnp.asarray(hi)

    def cons(x):
        f, c = fun(x, *args)
        return f, jnp.concatenate([c, lo - x, x - hi])

    def lagrangian(x, lam, r):
        f, c = cons(x)
        return f + (jnp.sum(jnp.maximum(0.0, lam + r * c) ** 2) - jnp.sum(lam**2)) / (2.0 * r)

    opt = optax.lbfgs(memory_size=10, linesearch=LINESEARCH())

    def minimise(x, lam, r, tol):
        L = lambda z: lagrangian(z, lam, r)  # noqa: E731
        vg = optax.value_and_grad_from_state(L)

        def step(carry):
            x, state, k, _, _ = carry
            v, g = vg(x, state=state)
            upd, state = opt.update(g, state, x, value=v, grad=g, value_fn=L)
            return optax.apply_updates(x, upd), state, k + 1, jnp.linalg.norm(g), jnp.linalg.norm(upd)

        def cond(carry):
            _, _, k, gn, sn = carry
            return (k < inner) & (gn > tol) & (sn > 1e-12)

        x, _, k, gn, _ = jax.lax.while_loop(cond, step, (x, opt.init(x), 0, jnp.inf, jnp.inf))
        return x, k, gn

    def outer_step(carry, j):
        x, lam, r, viol_prev = carry
        x, k, gn = minimise(x, lam, r, jnp.maximum(grad_tol, first_tol * 0.1**j))
        f, c = cons(x)
        viol = jnp.max(jnp.maximum(c, -lam / r))  # complementarity-aware violation
        lam = jnp.maximum(0.0, lam + r * c)
        r = jnp.where(viol > 0.25 * viol_prev, r * penalty_growth, r)
        return (x, lam, r, viol), {"objective": f, "max_violation": jnp.max(jnp.maximum(c, 0.0)), "inner": k,
                                   "grad_norm": gn, "penalty": r}

    return cons, outer_step


def _init(cons, x0, penalty):
    m = cons(x0)[1].shape[0]
    return (jnp.asarray(x0, dtype=jnp.float64), jnp.zeros(m), jnp.asarray(penalty, dtype=jnp.float64),
            jnp.asarray(jnp.inf))


def _result(fun, args, x, lam, r, hist):
    f, c = fun(x, *args)
    nc, n = c.shape[0], x.shape[0]
    return {"x": x, "objective": f, "c": c, "multipliers": lam[:nc], "bound_multipliers": lam[nc:].reshape(2, n),
            "penalty": r, "history": hist}


def solve_al(fun, x0, lo, hi, args=(), outer: int = 12, inner: int = 100, penalty: float = 1000.0,
             penalty_growth: float = 4.0, grad_tol: float = 1e-7, first_tol: float = 1e-3):
    """``fun(x, *args) -> (f, c)``; returns a dict of x, f, c, multipliers and per-outer history.

    Pure JAX: jit it, vmap it over ``args``. The inner loop stops on |grad L| below a
    tolerance that falls from ``first_tol`` by 10x per outer iteration to ``grad_tol``
    (inexact early solves, exact late ones), or when the step stalls (< 1e-12). The
    default ``grad_tol`` sits above the gradient round-off floor of the ride problems
    (~1e-9 to 4e-9 for objectives of ~30 mm/s^2): a tighter one only burns iterations."""
    cons, outer_step = _parts(fun, lo, hi, args, inner, penalty_growth, grad_tol, first_tol)
    (x, lam, r, _), hist = jax.lax.scan(outer_step, _init(cons, x0, penalty), jnp.arange(outer, dtype=jnp.float64))
    return _result(fun, args, x, lam, r, hist)


def solve_al_stepwise(fun, x0, lo, hi, args=(), outer: int = 12, inner: int = 100, penalty: float = 1000.0,
                      penalty_growth: float = 4.0, grad_tol: float = 1e-7, first_tol: float = 1e-3,
                      state=None, start: int = 0, on_step=None):
    """The same iteration driven from Python, one compiled outer step at a time, so that
    ``on_step(j, state, info)`` can checkpoint after every outer iteration; ``state``/``start``
    resume from a checkpoint. Returns the same dict as :func:`solve_al`."""
    cons, outer_step = _parts(fun, lo, hi, args, inner, penalty_growth, grad_tol, first_tol)
    step = jax.jit(outer_step)
    carry = _init(cons, jnp.asarray(x0), penalty) if state is None else tuple(jnp.asarray(s) for s in state)
    hist = []
    for j in range(start, outer):
        carry, info = step(carry, jnp.asarray(float(j)))
        info = {k: np.asarray(v) for k, v in info.items()}
        if not np.all(np.isfinite(np.asarray(carry[0]))) or not np.isfinite(info["objective"]):
            raise FloatingPointError(f"augmented Lagrangian: non-finite iterate at outer iteration {j}")
        hist.append(info)
        if on_step is not None:
            on_step(j, carry, info)
    x, lam, r, _ = carry
    h = {k: np.array([d[k] for d in hist]) for k in (hist[0] if hist else {})}
    return _result(fun, args, x, lam, r, h)


def problem_solver(problem: CoDesignProblem, outer: int = 12, inner: int = 100, penalty: float = 1000.0):
    """jit-compiled ``(x0, eta, mu, budget) -> result`` for a CoDesignProblem (reverse-mode gradients)."""
    lo, hi = problem.space.log_bounds()

    def run(x0, eta, mu, budget):
        return solve_al(lambda x, e, m_, b: problem.evaluate(x, e, m_, b), x0, lo, hi, (eta, mu, budget),
                        outer=outer, inner=inner, penalty=penalty)

    return jax.jit(run)


def design_map(problem: CoDesignProblem, etas, mus, budget=0.0, x0=None, outer: int = 12, inner: int = 100,
               batch: str = "vmap") -> dict:
    """Best design for every (eta, mu) of the grid by one compiled augmented-Lagrangian solve.

    ``batch="vmap"``: one vmapped solve (every grid point in lock-step: the way to fill an
    accelerator); ``"map"``: ``lax.map``, the points one after another in the same compiled
    program - faster on a 2-core CPU, where the vmapped while-loops run at the pace of the
    slowest point (measured: 2 points on 100 m of track, 92 s vmapped incl. ~40 s compile).
    ``"auto"``: vmap on GPU/TPU, map on CPU. Returns arrays of shape (len(etas), len(mus)):
    objective, x, design (raw values per free variable), max violation, c, multipliers."""
    etas, mus = np.asarray(etas, dtype=float), np.asarray(mus, dtype=float)
    E, M = np.meshgrid(etas, mus, indexing="ij")
    x0 = jnp.asarray(problem.space.x0() if x0 is None else x0)
    run = problem_solver(problem, outer, inner)
    if batch == "auto":
        batch = "map" if jax.default_backend() == "cpu" else "vmap"
    if batch == "vmap":
        batched = jax.jit(jax.vmap(lambda e, m: run(x0, e, m, budget)))
        res = batched(jnp.asarray(E.ravel()), jnp.asarray(M.ravel()))
    elif batch == "map":
        res = jax.jit(lambda em: jax.lax.map(lambda a: run(x0, a[0], a[1], budget), em))(
            jnp.stack([jnp.asarray(E.ravel()), jnp.asarray(M.ravel())], axis=1))
    else:
        raise ValueError(f"batch={batch!r}: expected 'vmap', 'map' or 'auto'")
    shape = E.shape
    X = np.asarray(res["x"])
    c = np.asarray(res["c"])
    return {
        "eta": etas, "mu": mus, "objective": np.asarray(res["objective"]).reshape(shape),
        "x": X.reshape(shape + (X.shape[-1],)),
        "design": {nm: np.exp(X[:, i]).reshape(shape) for i, nm in enumerate(problem.space.names)},
        "max_violation": np.maximum(c, 0.0).max(axis=1).reshape(shape),
        "c": c.reshape(shape + (c.shape[-1],)), "multipliers": np.asarray(res["multipliers"]).reshape(shape + (-1,)),
    }
