"""``optimize(problem, method=...)``: one entry point for the co-design solvers.

- "SLSQP" / "trust-constr": scipy driven by the jitted forward-mode Jacobian
  (:func:`railsusp_jax.design.solve`);
- "auglag": the augmented Lagrangian in pure JAX (optax L-BFGS inner loop), one compiled
  outer step at a time so every outer iteration can be checkpointed.

All return an :class:`OptimizeResult` with fitted multipliers and the KKT residual.
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .._fileio import save_json
from ._auglag import solve_al_stepwise
from ._problem import CoDesignProblem
from ._scipy_driver import OptimizationError, OptimizeResult, finish, load_checkpoint, signature, solve

METHODS = ("SLSQP", "trust-constr", "auglag")


def _auglag(problem: CoDesignProblem, eta, mu, budget, x0, checkpoint, resume, progress, outer=12) -> OptimizeResult:
    space = problem.space
    lo, hi = space.log_bounds()
    sig = signature(problem, eta, mu, budget, "auglag")
    fun = lambda x: problem.evaluate(x, eta, mu, budget)  # noqa: E731
    state, start, history = None, 0, []
    if resume:
        if checkpoint is None or not Path(checkpoint).exists():
            raise ValueError(f"--resume: no checkpoint at {checkpoint}")
        ck = load_checkpoint(checkpoint, sig)
        state, start, history = ck["state"], len(ck["history"]), ck["history"]
    t0 = time.time()

    def on_step(j, carry, info):
        x = np.asarray(carry[0])
        e = {"iteration": j + 1, "objective": float(info["objective"]), "max_violation": float(info["max_violation"]),
             "x": [float(v) for v in x], "design": space.describe(x, problem.actuator_model),
             "inner_iterations": int(info["inner"]), "penalty": float(info["penalty"]), "seconds": time.time() - t0}
        history.append(e)
        if checkpoint is not None:
            save_json(checkpoint, {"signature": sig, "x": e["x"], "history": history, "finished": j + 1 == outer,
                                   "state": [np.asarray(s).tolist() for s in carry]})
        if progress is not None:
            progress(e)

    r = solve_al_stepwise(fun, jnp.asarray(space.x0() if x0 is None else x0), lo, hi, outer=outer, state=state,
                          start=start, on_step=on_step)
    x = np.asarray(r["x"])
    v, J = problem.compiled_jacobian(x, eta, mu, budget)
    out = finish(problem, x, np.asarray(v), np.asarray(J), eta, mu, budget)
    out = out.replace(method="auglag", success=out.max_violation < 1e-6, message="fixed outer iterations",
                      iterations=len(history), solver_multipliers=np.asarray(r["multipliers"]), history=history)
    if not out.success:
        raise OptimizationError(f"augmented Lagrangian ended infeasible (max violation {out.max_violation:.3g}) "
                                f"at design {out.design}")
    return out


def optimize(problem: CoDesignProblem, method: str = "SLSQP", *, eta=None, mu=None, budget=None, x0=None,
             maxiter: int = 200, tol: float = 1e-10, checkpoint=None, resume: bool = False, progress=None,
             strict: bool = True) -> OptimizeResult:
    """Best design of ``problem`` (defaults for eta, mu, budget from the problem).

    ``checkpoint``: a JSON path written after every iteration; ``resume`` continues from it
    (another problem's checkpoint is refused). ``progress(entry)`` is called per iteration.
    Raises :class:`OptimizationError` if the end point is infeasible (or, ``strict``, if the
    solver did not converge and the KKT residual is above 1e-4)."""
    if method not in METHODS:
        raise ValueError(f"method {method!r}: expected one of {METHODS}")
    eta, mu, budget = problem._defaults(eta, mu, budget)
    if method == "auglag":
        return _auglag(problem, eta, mu, budget, x0, checkpoint, resume, progress)
    return solve(problem, eta, mu, budget, x0=x0, method=method, maxiter=maxiter, tol=tol, checkpoint=checkpoint,
                 resume=resume, progress=progress, strict=strict)


def pareto_front(problem: CoDesignProblem, budgets_J, eta=None, mu=None, x0=None, method="SLSQP",
                 progress=None) -> list:
    """Best ride for each energy budget W <= b (warm-started along the sweep); an infeasible
    budget is reported as ``{"budget_J", "infeasible": True, "message"}``, not dropped."""
    out = []
    x = x0
    for b in budgets_J:
        try:
            r = optimize(problem, method, eta=eta, mu=mu, budget=float(b), x0=x)
        except OptimizationError as e:  # e.g. a budget below the most any design can harvest
            out.append({"budget_J": float(b), "infeasible": True, "message": str(e)})
            continue
        x = r.x
        out.append(r)
        if progress is not None:
            progress(f"budget {b:+.1f} J: objective {r.objective:.4f}")
    return out
