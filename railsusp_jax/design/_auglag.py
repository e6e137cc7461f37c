"""Augmented-Lagrangian solver that runs entirely in JAX (optax L-BFGS inner loop).

For min f(x) s.t. c(x) <= 0 and lo <= x <= hi (bounds become constraints) the
Powell-Hestenes-Rockafellar function

    L(x; lam, r) = f(x) + (1 / 2r) sum_i [ max(0, lam_i + r c_i(x))^2 - lam_i^2 ]

is minimised by ``optax.lbfgs`` (zoom line search) in a ``lax.while_loop``; then
lam <- max(0, lam + r c(x)), and the penalty r grows by ``penalty_growth`` when the
violation did not fall by 4x. :func:`outer_iteration` gives one outer iteration as a pure
function of its carry (jit it; :class:`~railsusp_jax.design.AugmentedLagrangian` drives it from
the host so that every outer iteration is checkpointed).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import optax



def LINESEARCH():
    """Backtracking (Armijo) line search: a single while_loop without branches, so a vmapped
    solve does not evaluate both sides of the zoom search's conditionals for every member."""
    return optax.scale_by_backtracking_linesearch(max_backtracking_steps=30, store_grad=True)


def _parts(fun, lo, hi, inner, penalty_growth, grad_tol, first_tol):
    """(cons, outer_step) of the method: shared by the scanned solve and the checkpointed loop."""
    lo, hi = jnp.asarray(lo), jnp.asarray(hi)

    def cons(x):
        f, c = fun(x)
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
    """The first carry. The constraint count comes from ``jax.eval_shape`` (an eager evaluation of the
    problem would compile each of its operations on its own), and every leaf has the dtype and weak type
    that ``outer_step`` returns, so the jitted step compiles once."""
    x0 = jnp.asarray(x0, dtype=jnp.float64)
    m = jax.eval_shape(cons, x0)[1].shape[0]
    return (x0, jnp.zeros(m, dtype=jnp.float64), jnp.asarray(penalty, dtype=jnp.float64),
            jnp.asarray(jnp.inf, dtype=jnp.float64))



def outer_iteration(fun, lo, hi, inner: int = 100, penalty: float = 1000.0, penalty_growth: float = 4.0,
                    grad_tol: float = 1e-7, first_tol: float = 1e-3):
    """``(init(x0) -> carry, step(carry, j) -> (carry, info))`` of the method for ``fun(x) -> (f, c)``.

    The carry is (x, multipliers, penalty, last violation). The inner loop stops on |grad L| below a
    tolerance that falls from ``first_tol`` by 10x per outer iteration to ``grad_tol`` (inexact early
    solves, exact late ones), or when the step stalls (< 1e-12). The default ``grad_tol`` sits above
    the gradient round-off floor of the ride problems (~1e-9 to 4e-9 for objectives of ~30 mm/s^2)."""
    cons, step = _parts(fun, lo, hi, inner, penalty_growth, grad_tol, first_tol)
    return (lambda x0: _init(cons, x0, penalty)), step
