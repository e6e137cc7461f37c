"""Constrained co-design by scipy (SLSQP / trust-constr) with exact, jitted JAX derivatives.

    minimise   ride objective (y_ca by default, mean over tracks)     over x (design.py)
    subject to c(x) <= 0   (CoDesignProblem: W <= budget per track, strokes, motor limits, stability)
               bounds on x (log coordinates)

Values and the Jacobian come from one compiled forward-mode pass per design variable
(:meth:`CoDesignProblem.jacobian`; the Riccati solution enters through its implicit JVP).
Every iteration can be checkpointed (``checkpoint``: a JSON file written atomically) and
a run resumed from it: scipy's quasi-Newton state is not serialisable, so a resumed run
restarts the solver at the last iterate and keeps the history; it converges to the same
optimum (tests/design/test_optimize.py).

The result carries the solver's multipliers (SLSQP) and multipliers fitted by
non-negative least squares on the active set, and the KKT residual
|grad f + sum lambda_i grad c_i| (projected on the bounds) / |grad f|.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

from .._errors import NumericalError
from .._fileio import save_json
from ..model import VehicleParams
from ._problem import ENERGY_SCALE_J, CoDesignProblem
from ._space import DesignSpace

ACTIVE_TOL = 1e-5


class OptimizationError(NumericalError, RuntimeError):
    """The optimiser failed (no convergence, NaN, infeasible); the message says where."""


@dataclasses.dataclass(frozen=True)
class OptimizeResult:
    """A co-design optimum: ``x`` (log design), ``design`` (raw values), ``objective``
    (mm/s^2), constraints ``c`` (normalised, <= 0 feasible) named by ``constraint_names``
    with fitted ``multipliers`` (and the solver's own), the Jacobian of [f, c], the
    projected KKT residual, the history of iterates and the solver's report."""

    x: np.ndarray
    design: dict
    objective: float
    c: np.ndarray
    constraint_names: list
    jacobian: np.ndarray
    multipliers: np.ndarray
    kkt_residual: float
    max_violation: float
    active: list
    at_bounds: list
    log_bounds: tuple
    eta: float
    mu: float
    budget_J: float
    method: str = ""
    success: bool = False
    message: str = ""
    iterations: int = 0
    solver_multipliers: np.ndarray | None = None
    history: list = dataclasses.field(default_factory=list)
    evaluations: int = 0
    rejected_trial_points: int = 0

    @property
    def constraints(self) -> dict:
        """{name: {"c", "multiplier", "active"[, "solver_multiplier"]}} (the CLI's JSON block)."""
        return constraints_json(self)

    def replace(self, **changes) -> "OptimizeResult":
        return dataclasses.replace(self, **changes)


class _Evaluator:
    """Compiled values and Jacobian with a cache per point (scipy asks for f, c and their gradients
    separately): while the solver asks for the Jacobian at most points it evaluates (SLSQP), a
    new point gets value and Jacobian in one call; when it starts evaluating trial points
    without gradients (line searches), new points get a value-only pass.

    The objective is divided by its start value inside the solver (SLSQP's first step is
    the raw gradient: unscaled, it jumps by e-folds in log coordinates); values handed
    back to the caller are unscaled. A trial point where the simulation blows up (an
    unstable loop: inf/NaN) gets a huge objective and violation so the line search backs
    off; such a point is never returned as an optimum (``finish`` checks)."""

    def __init__(self, problem: CoDesignProblem, eta, mu, budget):
        self.problem, self.eta, self.mu, self.budget = problem, float(eta), float(mu), float(budget)
        self._jac, self._vec = problem.compiled_jacobian, problem.compiled_vector
        self._cache: dict = {}  # key -> [v, J or None, bad, Jacobian asked for]
        self._points: list = []
        self.calls = 0
        self.jacobians = 0
        # c of the stability constraint at which the loop is unstable (max Re >= 0): its simulation is
        # meaningless (a blow-up, finite or not) and the point is rejected like a NaN
        self._i_stab = 1 + problem.constraint_names().index("stability")
        self._c_unstable = 10.0 * problem.limits.stability_margin
        self.rejected = 0
        self.scale = 1.0

    def _bad(self, v, J=None):
        finite = np.all(np.isfinite(v)) and (J is None or np.all(np.isfinite(J)))
        return not finite or v[self._i_stab] >= self._c_unstable

    def _reject(self, v):
        self.rejected += 1
        return np.concatenate([[1e6 * max(abs(v[0]), 1.0) if np.isfinite(v[0]) else 1e12], np.full(v.size - 1, 1e3)])

    def _entry(self, x, need_jacobian: bool):
        key = np.asarray(x, dtype=float).tobytes()
        e = self._cache.get(key)
        args = (np.asarray(x, dtype=float), self.eta, self.mu, self.budget)
        if e is None:
            if len(self._cache) > 64:
                self._cache.clear()
            # SLSQP asks for the Jacobian at (almost) every point it evaluates: while that holds, the
            # value and the Jacobian come from one call (the Jacobian pass yields the value anyway)
            if need_jacobian or self._jacobian_rate > 0.5 or self.problem._VALUES_FROM_JACOBIAN:
                v, J = (np.array(a) for a in self._jac(*args))
                self.jacobians += 1
            else:
                v, J = np.array(self._vec(*args)), None
            self.calls += 1
            self._points.append(key)
            bad = self._bad(v, J)
            e = self._cache[key] = [self._reject(v) if bad else v, None if J is None else
                                    (np.zeros_like(J) if bad else J), bad, need_jacobian]
        elif need_jacobian and e[1] is None:
            if e[2]:
                e[1] = np.zeros((e[0].size, np.asarray(x).size))
            else:
                v, J = (np.array(a) for a in self._jac(*args))
                self.jacobians += 1
                e[1] = J
        if need_jacobian:
            e[3] = True
        return e

    @property
    def _jacobian_rate(self) -> float:
        """Share of the last 8 evaluated points at which the solver asked for the Jacobian."""
        recent = [self._cache[k][3] for k in self._points[-8:] if k in self._cache]
        return 1.0 if not recent else sum(recent) / len(recent)

    def value(self, x):
        return self._entry(x, False)[0]

    def raw(self, x):
        e = self._entry(x, True)
        return e[0], e[1]

    def _scales(self, n):
        s = np.ones((n,))
        s[0] = self.scale
        return s

    def scaled_value(self, x):
        v = self.value(x)
        return v / self._scales(v.size)

    def scaled_jacobian(self, x):
        v, J = self.raw(x)
        return J / self._scales(v.size)[:, None]

    def checked(self, x):
        v, J = self.raw(x)
        if self._entry(x, True)[2]:
            design = self.problem.space.describe(x, self.problem.actuator_model)
            raise FloatingPointError(f"unstable closed loop or non-finite objective/constraint at design {design}")
        return v, J


def _track_digest(t) -> str:
    h = hashlib.sha256(np.ascontiguousarray(np.asarray(t.distance, dtype=float)).tobytes())
    h.update(np.ascontiguousarray(np.asarray(t.lateral, dtype=float)).tobytes())
    return h.hexdigest()[:16]


def signature(problem: CoDesignProblem, eta, mu, budget, method) -> dict:
    """What a checkpoint must match to be resumed: everything that defines the problem (vehicle and
    actuator parameters, track names and contents, eta, mu, budget, design space, bounds, objective,
    limits, method)."""
    act = problem.space.actuator
    return {"tracks": problem.track_names, "tracks_sha256": [_track_digest(t) for t in problem.tracks],
            "actuator_model": problem.actuator_model, "vary": list(problem.space.names),
            "fixed_rho": [float(r) for r in problem.space.rho],
            "bounds": [list(b) for b in problem.space.bounds], "eta": float(eta), "mu": float(mu),
            "budget_J": float(budget), "objective": [list(o) for o in problem.objective], "method": method,
            "limits": dict(problem.limits.__dict__), "speed_m_s": float(problem.p.speed),
            "vehicle": problem.p.to_dict() if hasattr(problem.p, "to_dict") else
            {k: float(v) for k, v in vars(problem.p).items()},
            "actuator": {f.name: float(getattr(act, f.name)) for f in dataclasses.fields(act)
                         if np.ndim(getattr(act, f.name)) == 0},
            "smooth_width": problem.smooth_width, "substeps": problem.substeps}


def load_checkpoint(path, sig: dict) -> dict:
    path = Path(path)
    try:
        ck = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: cannot read checkpoint ({e})") from None
    if not isinstance(ck, dict) or "history" not in ck or "x" not in ck:
        raise ValueError(f"{path}: not a railsusp checkpoint (missing 'x'/'history'); use a fresh --out or --force")
    if ck.get("signature") != sig:
        diff = sorted(k for k in sig if ck.get("signature", {}).get(k) != sig[k])
        raise ValueError(f"{path}: checkpoint is of a different problem (differs in {diff}); "
                         "use a fresh --out or drop --resume")
    return ck


def solve(problem: CoDesignProblem, eta=None, mu=None, budget=None, x0=None, method="SLSQP", maxiter=200,
          tol=1e-10, checkpoint=None, resume=False, progress=None, strict=True,
          kkt_stop: float | None = None) -> OptimizeResult:
    """Optimise with scipy (SLSQP or trust-constr) fed by the jitted JAX Jacobian.

    ``kkt_stop``: also stop at the first iterate that is feasible (max violation <= 1e-9) with a
    KKT residual (fitted multipliers, see :func:`kkt_residual`) at or below it - the test SLSQP
    lacks: warm-started at or next to an optimum it can spend dozens of iterations on steps of
    1e-9 ("Positive directional derivative"); the design maps use 1e-6.

    Raises :class:`OptimizationError` if the end point is infeasible, and (``strict``) if the
    solver did not report convergence unless the point is feasible with a KKT residual
    below 1e-4; with ``strict=False`` a feasible, unconverged end point is returned with
    ``success`` False."""
    space = problem.space
    eta, mu, budget = problem._defaults(eta, mu, budget)
    ev = _Evaluator(problem, eta, mu, budget)
    sig = signature(problem, eta, mu, budget, method)
    history: list[dict] = []
    if resume:
        if checkpoint is None or not Path(checkpoint).exists():
            raise ValueError(f"--resume: no checkpoint at {checkpoint}")
        ck = load_checkpoint(checkpoint, sig)
        history = ck["history"]
        x0 = np.asarray(ck["x"])
    x0 = space.x0() if x0 is None else np.asarray(x0, dtype=float)
    lo, hi = space.log_bounds()
    t0 = time.time()
    v0, _ = ev.checked(x0)
    ev.scale = max(abs(float(v0[0])), 1e-12)

    def record(x, final=False):
        v = ev.value(x)
        entry = {"iteration": len(history), "objective": float(v[0]), "max_violation": float(max(0.0, v[1:].max())),
                 "x": [float(t) for t in x], "design": space.describe(x, problem.actuator_model),
                 "evaluations": ev.calls, "jacobians": ev.jacobians, "seconds": time.time() - t0,
                 # an unstable/non-finite trial point the evaluator replaced by a huge penalty (not a design)
                 "rejected": bool(ev._entry(x, False)[2])}
        history.append(entry)
        if checkpoint is not None:
            save_json(checkpoint, {"signature": sig, "x": entry["x"], "history": history, "finished": final})
        if progress is not None:
            progress(entry)

    if not history:
        record(x0)

    stopped = []

    def cb(intermediate_result):
        x = np.asarray(intermediate_result.x)
        record(x)
        if kkt_stop is not None:
            v, J = ev.raw(x)
            if not ev._entry(x, False)[2] and max(0.0, v[1:].max()) <= 1e-9:
                if fitted_multipliers(x, J, v[1:], lo, hi)[1] <= kkt_stop:
                    stopped.append(x)
                    raise StopIteration

    fun = lambda x: ev.scaled_value(x)[0]  # noqa: E731
    jac = lambda x: ev.scaled_jacobian(x)[0]  # noqa: E731
    if method == "SLSQP":
        cons = [{"type": "ineq", "fun": lambda x: -ev.scaled_value(x)[1:], "jac": lambda x: -ev.scaled_jacobian(x)[1:]}]
        res = scipy.optimize.minimize(fun, x0, jac=jac, method="SLSQP", bounds=list(zip(lo, hi)),
                                      constraints=cons, callback=cb, options={"ftol": tol, "maxiter": maxiter})
        # SLSQP's line search can stall next to the optimum ("Positive directional derivative", mode 8) with
        # the constraints met to only ~1e-5: restart from where it stopped (a fresh quasi-Newton model),
        # at most twice; a restart that does not improve feasibility is discarded
        for _ in range(2):
            v0 = ev.scaled_value(np.asarray(res.x))[1:]
            if stopped or res.status != 8 or np.max(v0, initial=0.0) <= 1e-6:
                break
            again = scipy.optimize.minimize(fun, np.asarray(res.x), jac=jac, method="SLSQP", bounds=list(zip(lo, hi)),
                                            constraints=cons, callback=cb, options={"ftol": tol, "maxiter": maxiter})
            if np.max(ev.scaled_value(np.asarray(again.x))[1:], initial=0.0) > np.max(v0, initial=0.0):
                break
            again.nit = int(res.nit) + int(again.nit)
            res = again
        if not stopped and res.status == 8:
            # still stalled next to the optimum slightly outside the feasible set: project onto the active
            # constraints (Gauss-Newton steps on the linearised constraints, the objective moves by O(violation))
            xr = restore_feasibility(ev, np.asarray(res.x), lo, hi)
            if xr is not None:
                res.x, res.message = xr, f"{res.message}; then projected onto the active constraints"
        solver_lam = ev.scale * np.asarray(getattr(res, "multipliers", np.full(len(ev.value(res.x)) - 1, np.nan)),
                                           dtype=float)
    elif method == "trust-constr":
        nlc = scipy.optimize.NonlinearConstraint(lambda x: ev.scaled_value(x)[1:], -np.inf, 0.0,
                                                 jac=lambda x: ev.scaled_jacobian(x)[1:], hess=scipy.optimize.BFGS())
        res = scipy.optimize.minimize(fun, x0, jac=jac, hess=scipy.optimize.BFGS(), method="trust-constr",
                                      bounds=scipy.optimize.Bounds(lo, hi), constraints=[nlc], callback=cb,
                                      options={"gtol": tol, "xtol": tol, "maxiter": maxiter})
        solver_lam = ev.scale * np.abs(np.asarray(res.v[0], dtype=float))
    else:
        raise ValueError(f"unknown method {method!r}; expected 'SLSQP' or 'trust-constr' (or use auglag.solve)")
    x = np.asarray(stopped[-1] if stopped else res.x)
    v, J = ev.checked(x)
    record(x, final=True)
    if stopped:
        res.success, res.message = True, f"KKT residual <= {kkt_stop:g} at a feasible iterate"
    out = finish(problem, x, v, J, eta, mu, budget).replace(
        method=method, success=bool(res.success), message=str(res.message), iterations=int(res.nit),
        solver_multipliers=solver_lam, history=history, evaluations=ev.calls, rejected_trial_points=ev.rejected)
    if out.max_violation > 1e-6 or (strict and not res.success and out.kkt_residual >= 1e-4):
        raise OptimizationError(f"{method} did not converge: {res.message} (objective {out.objective:.6g}, "
                                f"max violation {out.max_violation:.3g}, KKT residual {out.kkt_residual:.3g}); "
                                f"last design {out.design}")
    return out


def _free(x, lo, hi):
    """Variables not at a bound (within 1e-9 in log coordinates)."""
    return ~((x <= lo + 1e-9) | (x >= hi - 1e-9))


def restore_feasibility(ev, x, lo, hi, steps: int = 4, tol: float = 1e-9, max_violation: float = 1e-3):
    """A point next to ``x`` that meets every constraint to ``tol`` (None if none found): minimum-norm
    Gauss-Newton steps on the constraints that are active or violated (c > -ACTIVE_TOL), free variables
    only, clipped to the bounds. For SLSQP ends that stall ("Positive directional derivative") a hair
    outside the feasible set; a start more than ``max_violation`` outside is left alone."""
    v, J = ev.raw(x)
    if ev._entry(x, False)[2] or not 0.0 < v[1:].max() <= max_violation:
        return None
    for _ in range(steps):
        c = v[1:]
        act = c > -ACTIVE_TOL
        free = _free(x, lo, hi)
        if not act.any() or not free.any():
            return None
        dx = np.linalg.lstsq(J[1:][act][:, free], -c[act], rcond=None)[0]
        x = x.copy()
        x[free] = np.clip(x[free] + dx, lo[free], hi[free])
        v, J = ev.raw(x)
        if ev._entry(x, False)[2]:
            return None
        if v[1:].max() <= tol:
            return x
    return None


def fitted_multipliers(x, J, c, lo, hi, active_tol=ACTIVE_TOL):
    """lambda >= 0 on the active constraints minimising |grad f + J_c' lambda| (projected on bounds)."""
    gf, G = J[0], J[1:]
    active = c > -active_tol
    free = _free(x, lo, hi)
    lam = np.zeros(len(c))
    if active.any() and free.any():
        sol, _ = scipy.optimize.nnls(G[active][:, free].T, -gf[free])
        lam[active] = sol
    return lam, _projected_residual(x, gf, G, lam, lo, hi)


def _projected_residual(x, gf, G, lam, lo, hi) -> float:
    """|grad f + G' lambda| / |grad f|; at a lower bound grad L >= 0 is stationary, at an upper bound <= 0."""
    r = gf + G.T @ lam
    r = np.where(x <= lo + 1e-9, np.minimum(r, 0.0), r)
    r = np.where(x >= hi - 1e-9, np.maximum(r, 0.0), r)
    return float(np.linalg.norm(r) / max(np.linalg.norm(gf), 1e-300))


def kkt_residual(result: OptimizeResult, multipliers=None) -> float:
    """Projected |grad f + sum lambda_i grad c_i| / |grad f| at the optimum for given multipliers."""
    x, J = np.asarray(result.x), np.asarray(result.jacobian)
    lam = result.multipliers if multipliers is None else np.asarray(multipliers)
    lo, hi = result.log_bounds
    return _projected_residual(x, J[0], J[1:], lam, lo, hi)


def finish(problem: CoDesignProblem, x, v, J, eta, mu, budget) -> OptimizeResult:
    """Everything the CLI and the tests need about a point x (multipliers fitted, KKT residual)."""
    lo, hi = problem.space.log_bounds()
    c = v[1:]
    lam, kkt = fitted_multipliers(x, J, c, lo, hi)
    names = problem.constraint_names()
    return OptimizeResult(
        x=np.asarray(x), design=problem.space.describe(x, problem.actuator_model),
        objective=float(v[0]), c=c, constraint_names=names, jacobian=J,
        multipliers=lam, kkt_residual=kkt, max_violation=float(max(0.0, c.max())),
        active=[n for n, ci in zip(names, c) if ci > -ACTIVE_TOL],
        at_bounds=[n for n, xi, a, b in zip(problem.space.names, x, lo, hi) if xi <= a + 1e-9 or xi >= b - 1e-9],
        log_bounds=(lo, hi), eta=float(eta), mu=float(mu), budget_J=float(budget))


def constraints_json(result: OptimizeResult) -> dict:
    """JSON 'constraints': normalised value c (<= 0 feasible), multiplier, active flag per constraint."""
    lam_s = result.solver_multipliers
    out = {}
    for i, n in enumerate(result.constraint_names):
        d = {"c": float(result.c[i]), "multiplier": float(result.multipliers[i]),
             "active": n in result.active}
        if lam_s is not None and len(lam_s) == len(result.c):
            d["solver_multiplier"] = float(lam_s[i])
        out[n] = d
    return out


