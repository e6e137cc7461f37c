"""Solvers as strategies: scipy's SLSQP and trust-constr fed by the compiled JAX Jacobian, and the
augmented Lagrangian in pure JAX (optax L-BFGS inner loop). Each is an :class:`AbstractSolver`
whose ``run`` is what :func:`~railsusp_jax.design.optimize` calls; all share one host
:class:`~railsusp_jax.design._evaluator.Evaluator` and one :class:`Recorder` (history,
checkpoint after every iteration, callbacks), and return a
:class:`~railsusp_jax.design.DesignSolution` whose KKT residual and active set are computed the
same way for every solver.

One stopping rule for every solver (:class:`StallRule`, fields ``stall_iterations``, ``stall_rtol``,
``stall_vtol``): a run whose iterates have improved neither the objective nor the max violation by its
tolerances for ``stall_iterations`` iterations stops (scipy's callbacks raise StopIteration) at its best
feasible iterate; feasible there (after :func:`restore_feasibility`) it has converged
(``RESULTS.successful``, with its KKT residual), still infeasible it is "infeasible", never a success.

A resumed scipy run restarts the solver at the last iterate (its quasi-Newton state is not
serialisable) and keeps the history; it converges to the same optimum (tests/design/test_optimize.py).
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

from ._auglag import outer_iteration
from ._evaluator import Evaluator, Recorder
from ._solution import (ACTIVE_TOL, FEASIBILITY_TOL, RESULTS, DesignSolution, OptimizationError, fitted_multipliers,
                        free, solution)


class AbstractSolver(eqx.Module):
    """A strategy for :func:`~railsusp_jax.design.optimize`."""

    name: ClassVar[str] = ""

    @abc.abstractmethod
    def run(self, problem, x0=None, callbacks=(), checkpoint=None, resume=False):
        """Solve ``problem`` from x0 (log design; default the space's start)."""


def _finish(problem, ev: Evaluator, rec: Recorder, x, *, solver, converged, message, iterations, strict,
            solver_multipliers=None, record_final=True) -> DesignSolution:
    """The solution at x with the one rule of every solver: infeasible (max violation above
    FEASIBILITY_TOL) raises - "infeasible: ... cannot be met within the bounds" where a feasibility phase
    from x finds no feasible point (:func:`least_violation`), else "did not converge" naming the feasible
    point it found -; a feasible end that did not converge is ``stalled`` - or, with a KKT residual below
    1e-4, ``successful`` - and ``strict`` refuses a stalled end with a larger one."""
    v, J = ev.checked(x)
    if record_final:
        rec.record(x, v[0], v[1:].max(), evaluations=ev.evaluations, jacobians=ev.jacobians, rejected=False)
    kkt = fitted_multipliers(np.asarray(x), J, v[1:], *problem.space.log_bounds())[1]
    viol = float(max(0.0, v[1:].max()))
    result = RESULTS.successful if converged or kkt < 1e-4 else RESULTS.stalled
    if viol > FEASIBILITY_TOL:
        result = RESULTS.infeasible
    out = solution(problem, x, v, J, solver=solver, result=result, message=message, history=rec.history,
                   counts=ev.counts(iterations, rec.seconds), solver_multipliers=solver_multipliers)
    failed = (f"{solver} did not converge: {message} (objective {out.objective:.6g}, max violation {viol:.3g}, KKT "
              f"residual {kkt:.3g}); last design {out.design}")
    if result is RESULTS.infeasible:
        raise OptimizationError(_infeasible_end(problem, ev, np.asarray(x, dtype=float), failed))
    if strict and result is RESULTS.stalled:
        raise OptimizationError(failed)
    rec.finish()  # only an accepted end marks the checkpoint finished
    return out


class StallRule:
    """The stopping rule's state over one run: a filter of (objective, max violation) pairs. An iterate improves where no earlier one is at least as good in both,
    that is where, against every filter entry (f_j, v_j), f < f_j - rtol |f_j| or v < v_j - vtol; the run
    has stalled after ``iterations`` iterates in a row without improvement (None: never), once one iterate is
    feasible (max violation within ``vtol``; until then the solver goes on to its own end). A rejected trial
    iterate (unstable loop) does not improve; an iterate equal to the one before (no step taken) is not
    counted."""

    def __init__(self, iterations: int | None, rtol: float, vtol: float):
        if iterations is not None and (isinstance(iterations, bool) or int(iterations) != iterations
                                       or iterations < 1):
            raise ValueError(f"stall_iterations: an integer >= 1 or None (off), got {iterations!r}")
        for name, t in (("stall_rtol", rtol), ("stall_vtol", vtol)):
            if not (np.isfinite(t) and t >= 0):
                raise ValueError(f"{name}: a finite tolerance >= 0, got {t!r}")
        self.iterations, self.rtol, self.vtol = iterations, float(rtol), float(vtol)
        self.filter: list[tuple[float, float]] = []
        self.points: list[tuple[float, float, np.ndarray]] = []
        self.since = 0

    def update(self, x, objective, max_violation, rejected=False) -> bool:
        """Add an iterate; whether the run has now stalled."""
        x = np.asarray(x, dtype=float)
        if self.points and np.array_equal(x, self.points[-1][2]):
            return False  # no step taken (trust-constr shrinking its trust region, updating its barrier): not counted
        f, v = float(objective), float(max(0.0, max_violation))
        better = not rejected and np.isfinite(f) and all(f < fj - self.rtol * abs(fj) or v < vj - self.vtol
                                                         for fj, vj in self.filter)
        if not rejected:
            self.points.append((f, v, x.copy()))
        if better:
            self.filter = [(fj, vj) for fj, vj in self.filter if not (f <= fj and v <= vj)] + [(f, v)]
            self.since = 0
        else:
            self.since += 1
        # a run with no feasible iterate yet never stalls: SLSQP's path through the infeasible region is not
        # monotone (the electromechanical round trip stalled at max violation 0.011 after 3 such iterates)
        feasible = any(p[1] <= self.vtol for p in self.points)
        return self.iterations is not None and self.since >= self.iterations and feasible

    def best(self):
        """x of the best iterate: the least objective among those with a max violation within ``vtol`` (a
        looser bound would prefer iterates that ride better by spending a little), else the least violation."""
        ok = [p for p in self.points if p[1] <= self.vtol]
        if not ok:
            return min(self.points, key=lambda p: p[1])[2] if self.points else None
        return min(ok, key=lambda p: p[0])[2]

    def message(self) -> str:
        return (f"stalled: neither the objective (by {self.rtol:g} relative) nor the max violation (by "
                f"{self.vtol:g}) improved for {self.iterations} iterations; best feasible iterate")


def _stalled_end(ev: Evaluator, stall: StallRule, x_last, lo, hi):
    """The end of a stalled run: its best iterate, projected onto the active constraints where it is a hair
    outside the feasible set (:func:`restore_feasibility`)."""
    x = stall.best()
    x = np.asarray(x_last if x is None else x, dtype=float)
    if max(0.0, float(ev.value(x)[1:].max())) > 0.0:
        xr = restore_feasibility(ev, x, lo, hi)
        if xr is not None:
            return xr, "; then projected onto the active constraints"
    return x, ""


class _ScipySolver(AbstractSolver):
    maxiter: int = 200
    tol: float = 1e-10
    #: the stopping rule (:class:`StallRule`): iterations without improvement (None: off), the objective's
    #: relative and the max violation's absolute (normalised) tolerance
    stall_iterations: int | None = 3
    stall_rtol: float = 1e-9
    stall_vtol: float = 1e-9
    #: also stop at the first feasible iterate (max violation <= 1e-9) whose KKT residual is at or below this
    kkt_stop: float | None = None
    #: refuse a feasible end the solver did not report converged unless its KKT residual is below 1e-4
    strict: bool = True

    @abc.abstractmethod
    def _minimize(self, fun, jac, cons, cons_jac, x0, lo, hi, callback):
        """(scipy result, solver multipliers (scaled like the objective))."""

    def _polish(self, ev, res, fun, jac, cons, cons_jac, lo, hi, callback):
        return res

    def run(self, problem, x0=None, callbacks=(), checkpoint=None, resume=False):
        space = problem.space
        ev = Evaluator(problem)
        rec = Recorder(problem, self.name, callbacks, checkpoint, resume)
        if rec.resumed is not None:
            x0 = rec.resumed["x"]
        x0 = space.x0() if x0 is None else np.asarray(x0, dtype=float)
        lo, hi = space.log_bounds()
        scale = max(abs(float(ev.checked(x0)[0][0])), 1e-12)  # SLSQP's first step is the raw gradient
        s = lambda v: v / np.concatenate([[scale], np.ones(v.shape[0] - 1)]).reshape((-1,) + (1,) * (v.ndim - 1))  # noqa: E731

        def record(x):
            e = ev.point(x)
            return rec.record(x, e.value[0], e.value[1:].max(), evaluations=ev.evaluations, jacobians=ev.jacobians,
                              rejected=e.rejected)

        stall = StallRule(self.stall_iterations, self.stall_rtol, self.stall_vtol)
        for h in rec.history:  # a resumed run goes on with its iterates
            stall.update(h["x"], h["objective"], h["max_violation"], h.get("rejected", False))
        if not rec.history:
            e = record(x0)
            stall.update(x0, e["objective"], e["max_violation"], e["rejected"])
        stopped, stalled = [], []

        def callback(intermediate_result):
            x = np.asarray(intermediate_result.x)
            e = record(x)
            if stall.update(x, e["objective"], e["max_violation"], e["rejected"]):
                stalled.append(x)
                raise StopIteration
            if self.kkt_stop is not None:
                v, J = ev.value_and_jacobian(x)
                if not ev.point(x).rejected and max(0.0, v[1:].max()) <= 1e-9:
                    if fitted_multipliers(x, J, v[1:], lo, hi)[1] <= self.kkt_stop:
                        stopped.append(x)
                        raise StopIteration

        fun, jac = (lambda x: s(ev.value(x))[0]), (lambda x: s(ev.value_and_jacobian(x)[1])[0])
        cons, cons_jac = (lambda x: s(ev.value(x))[1:]), (lambda x: s(ev.value_and_jacobian(x)[1])[1:])
        res, lam = self._minimize(fun, jac, cons, cons_jac, x0, lo, hi, callback)
        if not (stopped or stalled):
            res = self._polish(ev, res, fun, jac, cons, cons_jac, lo, hi, callback)
        x = np.asarray(stopped[-1] if stopped else res.x)
        message = f"KKT residual <= {self.kkt_stop:g} at a feasible iterate" if stopped else str(res.message)
        if stalled:
            x, projected = _stalled_end(ev, stall, stalled[-1], lo, hi)
            message = stall.message() + projected
        iterations = len(rec.history) - 1 if stalled or stopped else int(res.nit)
        return _finish(problem, ev, rec, x, solver=self.name,
                       converged=bool(stopped or stalled) or bool(res.success),
                       message=message, iterations=iterations, strict=self.strict,
                       solver_multipliers=None if lam is None else scale * np.asarray(lam, dtype=float))


class SLSQP(_ScipySolver):
    """scipy's SLSQP with exact Jacobians; a stall next to the optimum ("Positive directional derivative",
    mode 8) is restarted (at most twice) and, still a hair outside the feasible set, projected onto the
    active constraints (:func:`restore_feasibility`).

    Arguments:
        maxiter: iterations per SLSQP run.
        tol: SLSQP's ``ftol``.
        kkt_stop: stop at the first feasible iterate with a KKT residual at or below it (None: off).
        strict: raise on a feasible end the solver did not report converged whose KKT residual is above 1e-4.
        stall_iterations: stop after this many iterations without improvement (:class:`StallRule`; default 3,
            None: off); a feasible best iterate is then converged.
        stall_rtol: relative improvement of the objective that counts (default 1e-9).
        stall_vtol: improvement of the max normalised violation that counts (default 1e-9).
    """

    name: ClassVar[str] = "SLSQP"

    def _minimize(self, fun, jac, cons, cons_jac, x0, lo, hi, callback):
        c = [{"type": "ineq", "fun": lambda x: -cons(x), "jac": lambda x: -cons_jac(x)}]
        res = scipy.optimize.minimize(fun, x0, jac=jac, method="SLSQP", bounds=list(zip(lo, hi)), constraints=c,
                                      callback=callback, options={"ftol": self.tol, "maxiter": self.maxiter})
        return res, getattr(res, "multipliers", None)

    def _polish(self, ev, res, fun, jac, cons, cons_jac, lo, hi, callback):
        for _ in range(2):
            v0 = np.max(cons(np.asarray(res.x)), initial=0.0)
            if res.status != 8 or v0 <= 1e-6:
                break
            again, lam = self._minimize(fun, jac, cons, cons_jac, np.asarray(res.x), lo, hi, callback)
            if np.max(cons(np.asarray(again.x)), initial=0.0) > v0:
                break
            again.nit, again.multipliers = int(res.nit) + int(again.nit), lam
            res = again
        if res.status == 8:
            xr = restore_feasibility(ev, np.asarray(res.x), lo, hi)
            if xr is not None:
                res.x, res.message = xr, f"{res.message}; then projected onto the active constraints"
        return res


class TrustConstr(_ScipySolver):
    """scipy's trust-constr (BFGS Hessians) with exact Jacobians. Arguments as for :class:`SLSQP`, but
    ``stall_iterations`` defaults to 20: an interior-point method minimises f - mu sum log(s) for a falling
    barrier mu, so its objective is not monotone (on 400 m of section1 its iterates 12 to ~25 all ride worse
    than iterate 11 before it goes on to the optimum)."""

    name: ClassVar[str] = "trust-constr"
    stall_iterations: int | None = 20

    def _minimize(self, fun, jac, cons, cons_jac, x0, lo, hi, callback):
        nlc = scipy.optimize.NonlinearConstraint(cons, -np.inf, 0.0, jac=cons_jac, hess=scipy.optimize.BFGS())
        res = scipy.optimize.minimize(fun, x0, jac=jac, hess=scipy.optimize.BFGS(), method="trust-constr",
                                      bounds=scipy.optimize.Bounds(lo, hi), constraints=[nlc], callback=callback,
                                      options={"gtol": self.tol, "xtol": self.tol, "maxiter": self.maxiter})
        return res, np.abs(np.asarray(res.v[0], dtype=float))


def least_violation(ev: Evaluator, x, lo, hi, maxiter: int = 15):
    """The feasibility phase: (x*, t*) with t* = max_i c_i(x*) as small as SLSQP finds it within the bounds
    from x (min t subject to c_i(x) <= t; at most ``maxiter`` iterations; never worse than x itself). Where x
    is already a first-order minimiser of the largest violation (:func:`violation_stationary`) it is returned
    at once."""
    v0, J0 = ev.value_and_jacobian(x)
    if violation_stationary(x, J0[1:], v0[1:], lo, hi):
        return x, float(v0[1:].max())
    n, m = x.size, v0.size - 1
    grad_t = np.eye(n + 1)[-1]
    cons = {"type": "ineq", "fun": lambda z: z[-1] - ev.value(z[:-1])[1:],
            "jac": lambda z: np.hstack([-ev.value_and_jacobian(z[:-1])[1][1:], np.ones((m, 1))])}
    res = scipy.optimize.minimize(lambda z: z[-1], np.append(x, v0[1:].max()), jac=lambda z: grad_t,
                                  method="SLSQP", bounds=[*zip(lo, hi), (None, None)], constraints=[cons],
                                  options={"maxiter": maxiter, "ftol": 1e-12})
    xs = np.clip(np.asarray(res.x[:-1], dtype=float), lo, hi)
    ts = float(ev.value(xs)[1:].max()) if not ev.point(xs).rejected else np.inf
    return (xs, ts) if ts < v0[1:].max() else (x, float(v0[1:].max()))


def violation_stationary(x, G, c, lo, hi, tol: float = 1e-6) -> bool:
    """Whether no move within the bounds lowers the largest violation max_i c_i at x to first order (a
    Fritz-John point of min max c): a convex combination of the gradients of the constraints at the
    maximum (within 1e-6 of it) whose projection on the bounds vanishes, relative to those gradients."""
    top = c >= c.max() - 1e-6 * max(1.0, abs(c.max()))
    Gt = G[top]
    scale = max(float(np.max(np.linalg.norm(Gt, axis=1))), 1e-300)
    f = free(x, lo, hi)
    w = 1e3 * scale  # the row sum(lambda) = 1, weighted so that it holds to ~1e-3
    A = np.vstack([Gt[:, f].T, np.full((1, Gt.shape[0]), w)])
    lam = scipy.optimize.nnls(A, np.append(np.zeros(int(f.sum())), w))[0]
    if lam.sum() <= 0:
        return False
    r = Gt.T @ (lam / lam.sum())
    r = np.where(x <= lo + 1e-9, np.minimum(r, 0.0), r)  # at a lower bound only a rise of x is a move
    r = np.where(x >= hi - 1e-9, np.maximum(r, 0.0), r)
    return bool(np.linalg.norm(r) <= tol * scale)


def _infeasible_end(problem, ev: Evaluator, x, failed: str) -> str:
    """The message of a solve that ended infeasible: "infeasible: ... cannot be met within the bounds" where
    the feasibility phase finds no feasible point either, else ``failed`` and the feasible point it found."""
    lo, hi = problem.space.log_bounds()
    xs, t = least_violation(ev, x, lo, hi)
    design = problem.describe(xs)
    if t <= FEASIBILITY_TOL:
        return f"{failed}; a feasible point exists (max violation {t:.3g} at {design}): start from it (x0)"
    c = ev.value(xs)[1:]
    worst = [nm for nm, ci in zip(problem.constraint_names(), c) if ci > FEASIBILITY_TOL]
    energy = [nm for nm in worst if nm.startswith("W[")]  # W <= budget per track (W_ratio...: a level-free bound)
    what = (f"the energy budget (W <= {float(problem.budget):g} J: {', '.join(energy)})" if energy
            else f"the constraint(s) {', '.join(worst)}")
    return (f"infeasible: {what} cannot be met within the bounds of {', '.join(problem.space.names)} (no move within "
            f"the bounds lowers the largest normalised violation, {t:.3g}, at {design})")


def restore_feasibility(ev: Evaluator, x, lo, hi, steps: int = 4, tol: float = 1e-9, max_violation: float = 1e-3):
    """A point next to ``x`` that meets every constraint to ``tol`` (None if none found): minimum-norm
    Gauss-Newton steps on the constraints that are active or violated (c > -ACTIVE_TOL), free variables
    only, clipped to the bounds. For SLSQP ends that stall a hair outside the feasible set; a start more
    than ``max_violation`` outside is left alone."""
    v, J = ev.value_and_jacobian(x)
    if ev.point(x).rejected or not 0.0 < v[1:].max() <= max_violation:
        return None
    for _ in range(steps):
        c = v[1:]
        act = c > -ACTIVE_TOL
        f = free(x, lo, hi)
        if not act.any() or not f.any():
            return None
        dx = np.linalg.lstsq(J[1:][act][:, f], -c[act], rcond=None)[0]
        x = x.copy()
        x[f] = np.clip(x[f] + dx, lo[f], hi[f])
        v, J = ev.value_and_jacobian(x)
        if ev.point(x).rejected:
            return None
        if v[1:].max() <= tol:
            return x
    return None


class AugmentedLagrangian(AbstractSolver):
    """The Powell-Hestenes-Rockafellar augmented Lagrangian in pure JAX (optax L-BFGS inner loop), one
    compiled outer iteration at a time so every one is checkpointed (see ``_auglag``). An end up to 1e-3
    outside the feasible set is finished by :func:`restore_feasibility`.

    Arguments:
        outer: outer iterations (fixed).
        inner: at most this many L-BFGS steps per outer iteration.
        penalty: the initial penalty r.
        stall_iterations, stall_rtol, stall_vtol: the stopping rule over the outer iterates, as for
            :class:`SLSQP` (default 3, 1e-9, 1e-9).
    """

    outer: int = 12
    inner: int = 100
    penalty: float = 1000.0
    stall_iterations: int | None = 3
    stall_rtol: float = 1e-9
    stall_vtol: float = 1e-9
    name: ClassVar[str] = "auglag"

    def run(self, problem, x0=None, callbacks=(), checkpoint=None, resume=False):
        lo, hi = problem.space.log_bounds()
        # its outer iterates meet the bounds only approximately: a resumed x may lie a little outside
        rec = Recorder(problem, self.name, callbacks, checkpoint, resume, bound_slack=0.1)
        init, step = outer_iteration(problem.evaluate, lo, hi, self.inner, self.penalty)
        x0 = jnp.asarray(problem.space.x0() if x0 is None else x0, dtype=jnp.float64)
        if rec.resumed is None:
            carry = init(x0)
        else:  # checked against the shapes of a fresh state (traced, not computed)
            carry = tuple(jnp.asarray(s) for s in rec.resumed_state(jax.eval_shape(init, x0)))
        step = jax.jit(step)
        stall = StallRule(self.stall_iterations, self.stall_rtol, self.stall_vtol)
        for h in rec.history:
            stall.update(h["x"], h["objective"], h["max_violation"])
        stalled = False
        for j in range(len(rec.history), self.outer):
            if stalled:
                break
            carry, info = step(carry, jnp.asarray(float(j)))
            info = {k: np.asarray(v) for k, v in info.items()}
            if not np.all(np.isfinite(np.asarray(carry[0]))) or not np.isfinite(info["objective"]):
                raise OptimizationError(f"augmented Lagrangian: non-finite iterate at outer iteration {j}")
            rec.record(carry[0], info["objective"], info["max_violation"],
                       state=[np.asarray(s).tolist() for s in carry], inner_iterations=int(info["inner"]),
                       penalty=float(info["penalty"]))
            stalled = stall.update(carry[0], info["objective"], info["max_violation"])
        ev = Evaluator(problem)
        nc = len(problem.constraint_names())
        x, message = np.asarray(carry[0]), "fixed outer iterations"
        if stalled:
            x, message = np.asarray(stall.best(), dtype=float), stall.message()
        # the multiplier updates leave c of an active constraint alternating about 0 at the level of the
        # inexact inner solves (~1e-7): a last minimum-norm step onto the active constraints, as for SLSQP's
        # stalled ends (recorded as the final iterate)
        xr = restore_feasibility(ev, x, lo, hi)
        if xr is not None:
            x, message = xr, message + ", then one feasibility restoration"
        return _finish(problem, ev, rec, x, solver=self.name, converged=True,
                       message=message, iterations=len(rec.history), strict=True,
                       solver_multipliers=np.asarray(carry[1])[:nc], record_final=xr is not None)
