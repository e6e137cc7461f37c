"""Typed results of :func:`~railsusp_jax.design.optimize`: a result code, statistics, the solution.

The KKT residual and the active set are computed the same way for every solver, from the end point
alone (:func:`fitted_multipliers`): multipliers lambda >= 0 fitted by one non-negative least-squares
problem over every constraint, |P(grad f + sum lambda_i grad c_i)|^2 + sum_i (lambda_i s_i)^2 with
s_i = -c_i off the boundary (c < -``ACTIVE_TOL``; 0 on it): stationarity projected on the bounds
and complementarity, so an interior-point end a little inside a binding constraint (trust-constr's
barrier leaves W <= 0 at c ~ -1e-4 .. -1e-2) is measured by how far it is from a KKT point instead of
by |grad f| (a residual of exactly 1 with "no active constraint" before #26). The residual is
sqrt(|stationarity|^2 + |complementarity|^2) / |grad f|. A constraint is *active* where it is on its
boundary (c > -``ACTIVE_TOL``) or binding: its fitted multiplier balances at least ``BINDING_SHARE``
of the objective's gradient (lambda_i |grad c_i| >= BINDING_SHARE |grad f|).
"""

from __future__ import annotations

import dataclasses
import enum
from typing import NamedTuple

import numpy as np
import scipy.optimize

from .._errors import NumericalError

ACTIVE_TOL = 1e-5
#: share of |grad f| a fitted multiplier must balance (lambda_i |grad c_i|) for its constraint to count as active
#: off its boundary (an interior-point end next to a binding constraint)
BINDING_SHARE = 0.1
#: max violation of the normalised constraints a solution may have
FEASIBILITY_TOL = 1e-6


class OptimizationError(NumericalError, RuntimeError):
    """The optimiser failed (no convergence, NaN, infeasible); the message says where."""


class RESULTS(enum.Enum):
    """How a solve ended (as diffrax's ``RESULTS``)."""

    successful = "successful"  #: converged (or stopped at a feasible point with a KKT residual below the test)
    stalled = "stalled"  #: feasible, the solver stopped without reporting convergence
    infeasible = "infeasible"  #: no point meeting the constraints was found


class Stats(NamedTuple):
    """Solver statistics: iterations, evaluations (value passes), Jacobian passes, wall seconds,
    rejected trial points (unstable loops), the KKT residual at the end."""

    iterations: int
    evaluations: int
    jacobians: int
    seconds: float
    rejected_trial_points: int
    kkt_residual: float


class Constraint(NamedTuple):
    """One constraint at the solution: normalised ``value`` (<= 0 feasible), fitted ``multiplier``,
    ``active`` flag, and the solver's own multiplier (NaN where it gives none)."""

    value: float
    multiplier: float
    active: bool
    solver_multiplier: float


@dataclasses.dataclass(frozen=True)
class DesignSolution:
    """An optimum: ``x`` (log design), ``design`` (raw values), ``objective`` (mm/s^2),
    ``constraints`` by name, ``result`` (:class:`RESULTS`), ``stats`` (:class:`Stats`),
    ``history`` (one entry per iteration), the Jacobian of [f, c] and the solver's message."""

    x: np.ndarray
    design: dict
    objective: float
    c: np.ndarray
    constraint_names: tuple
    jacobian: np.ndarray
    multipliers: np.ndarray
    log_bounds: tuple
    free_names: tuple
    result: RESULTS
    stats: Stats
    solver: str
    message: str
    history: tuple
    solver_multipliers: np.ndarray

    @property
    def success(self) -> bool:
        return self.result is RESULTS.successful

    @property
    def kkt_residual(self) -> float:
        return self.stats.kkt_residual

    @property
    def max_violation(self) -> float:
        return float(max(0.0, np.max(self.c, initial=0.0)))

    @property
    def active(self) -> list:
        """Names of the active constraints: on the boundary (c > -ACTIVE_TOL) or binding (:func:`active_mask`)."""
        mask = active_mask(self.c, self.multipliers, self.jacobian)
        return [n for n, a in zip(self.constraint_names, mask) if a]

    @property
    def at_bounds(self) -> list:
        """Names of the design variables at a bound."""
        lo, hi = self.log_bounds
        return [n for n, xi, a, b in zip(self.free_names, self.x, lo, hi) if xi <= a + 1e-9 or xi >= b - 1e-9]

    @property
    def constraints(self) -> dict:
        """{name: :class:`Constraint`}."""
        lam_s = self.solver_multipliers
        ok = lam_s is not None and len(lam_s) == len(self.c)
        return {n: Constraint(float(self.c[i]), float(self.multipliers[i]), n in self.active,
                              float(lam_s[i]) if ok else float("nan"))
                for i, n in enumerate(self.constraint_names)}

    def constraints_json(self) -> dict:
        """JSON ``constraints``: {name: {"c", "multiplier", "active"[, "solver_multiplier"]}}."""
        out = {}
        for n, k in self.constraints.items():
            d = {"c": k.value, "multiplier": k.multiplier, "active": k.active}
            if np.isfinite(k.solver_multiplier):
                d["solver_multiplier"] = k.solver_multiplier
            out[n] = d
        return out

    def kkt_residual_at(self, multipliers) -> float:
        """Projected |grad f + sum lambda_i grad c_i| / |grad f| for given multipliers."""
        lo, hi = self.log_bounds
        J = np.asarray(self.jacobian)
        return projected_residual(np.asarray(self.x), J[0], J[1:], np.asarray(multipliers), lo, hi)


def free(x, lo, hi):
    """Variables not at a bound (within 1e-9 in log coordinates)."""
    return ~((x <= lo + 1e-9) | (x >= hi - 1e-9))


def fitted_multipliers(x, J, c, lo, hi, active_tol=ACTIVE_TOL):
    """(lambda >= 0, KKT residual) at x from J = d[f, c]/dx: one non-negative least-squares fit over every
    constraint of |grad f + G' lambda|^2 (free variables) + sum_i (lambda_i s_i)^2, s_i = -c_i where
    c_i < -active_tol (else 0: on the boundary a multiplier costs nothing); the residual is
    sqrt(|projected stationarity|^2 + |lambda s|^2) / |grad f| (see the module docstring)."""
    gf, G = J[0], J[1:]
    c = np.asarray(c, dtype=float)
    s = np.where(c > -active_tol, 0.0, -c)
    f = free(x, lo, hi)
    lam = np.zeros(len(c))
    if len(c) and f.any():
        A = np.vstack([G[:, f].T, np.diag(s)])
        lam = scipy.optimize.nnls(A, np.concatenate([-gf[f], np.zeros(len(c))]))[0]
    stat = projected_residual(x, gf, G, lam, lo, hi) * max(np.linalg.norm(gf), 1e-300)
    comp = np.linalg.norm(lam * s)
    return lam, float(np.hypot(stat, comp) / max(np.linalg.norm(gf), 1e-300))


def active_mask(c, lam, J) -> np.ndarray:
    """Active constraints: on the boundary (c > -ACTIVE_TOL) or binding, lambda_i |grad c_i| >= BINDING_SHARE
    |grad f| (fitted multipliers ``lam``, J = d[f, c]/dx)."""
    J = np.asarray(J, dtype=float)
    gnorm = np.linalg.norm(J[1:], axis=1) if J.shape[0] > 1 else np.zeros(0)
    binding = np.asarray(lam, dtype=float) * gnorm >= BINDING_SHARE * np.linalg.norm(J[0])
    return (np.asarray(c) > -ACTIVE_TOL) | (binding & (np.asarray(lam) > 0))


def projected_residual(x, gf, G, lam, lo, hi) -> float:
    """|grad f + G' lambda| / |grad f|; at a lower bound grad L >= 0 is stationary, at an upper bound <= 0."""
    r = gf + G.T @ lam
    r = np.where(x <= lo + 1e-9, np.minimum(r, 0.0), r)
    r = np.where(x >= hi - 1e-9, np.maximum(r, 0.0), r)
    return float(np.linalg.norm(r) / max(np.linalg.norm(gf), 1e-300))


def solution(problem, x, v, J, *, solver: str, result: RESULTS, message: str, history, counts,
             solver_multipliers=None) -> DesignSolution:
    """The :class:`DesignSolution` at x (multipliers fitted, KKT residual); ``counts``: (iterations,
    evaluations, jacobians, seconds, rejected)."""
    lo, hi = problem.space.log_bounds()
    x, v, J = np.asarray(x, dtype=float), np.asarray(v, dtype=float), np.asarray(J, dtype=float)
    lam, kkt = fitted_multipliers(x, J, v[1:], lo, hi)
    lam_s = np.full(v.size - 1, np.nan) if solver_multipliers is None else np.asarray(solver_multipliers, dtype=float)
    return DesignSolution(x=x, design=problem.describe(x), objective=float(v[0]), c=v[1:],
                          constraint_names=tuple(problem.constraint_names()), jacobian=J, multipliers=lam,
                          log_bounds=(lo, hi), free_names=tuple(problem.space.names), result=result,
                          stats=Stats(*counts[:5], kkt), solver=solver, message=message, history=tuple(history),
                          solver_multipliers=lam_s)
