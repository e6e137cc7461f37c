"""Honest baselines of a co-design (#26): the paper's K_o as it is, and K_o's family held to the same
constraints.

The paper tunes one weight: rho1 = rho3 = 0.01 and rho2 = 0.4 are kept and rho4 is raised or lowered
(Section III, Figs 4 and 5) until the vehicle is self-powered. K_o itself may overspend on a given track
(W > budget: infeasible) or leave a surplus (W < budget: it rides worse than it could). The fair baseline of
an optimum is therefore the best member of K_o's family under the *same* constraints: the space's fixed
and start values (K_o's weights, the actuator) with rho4 alone free, optimised by
``optimize(family_problem(problem), SLSQP())`` - on that line W = budget on the binding track where the
ride improves as rho4 falls (raised where K_o overspends, lowered where it has a surplus), an interior
optimum of the line otherwise. An optimum's improvement is quoted against that member.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._optimize import optimize
from ._problem import AbstractProblem
from ._solution import FEASIBILITY_TOL, OptimizationError
from ._solvers import SLSQP, AbstractSolver
from ._space import DesignSpace


@dataclasses.dataclass(frozen=True)
class Baseline:
    """One baseline design.

    Fields: ``design`` (raw rho1..rho4 and the actuator's entries; None where none was found),
    ``objective_mm_s2`` (the problem's objective, mm/s^2 or mrad/s^2), ``W_J`` and ``W_exact_J`` (per track:
    the W of the energy constraint, smoothed as the optimiser sees it, and without smoothing; J),
    ``max_violation`` (normalised constraints, as :class:`DesignSolution`), ``feasible`` (max violation
    within FEASIBILITY_TOL), ``message`` (how it was found), ``iterations`` (of its solve; 0 for K_o)."""

    design: dict | None
    objective_mm_s2: float | None
    W_J: dict
    W_exact_J: dict
    max_violation: float | None
    feasible: bool
    message: str = ""
    iterations: int = 0

    @property
    def rho4(self) -> float | None:
        """rho4 of the design (N^-2)."""
        return None if self.design is None else self.design["rho4"]

    def to_json(self) -> dict:
        """JSON block: rho4 (N^-2), design, objective_mm_s2, W_J, W_exact_J, max_violation, feasible, message."""
        return {"rho4": self.rho4, "design": self.design, "objective_mm_s2": self.objective_mm_s2, "W_J": self.W_J,
                "W_exact_J": self.W_exact_J, "max_violation": self.max_violation, "feasible": self.feasible,
                "message": self.message, "iterations": self.iterations}


class OnLine(AbstractProblem):
    """``base`` restricted to the affine subspace x_base = ``offset`` + ``E`` x of its design vectors (a line
    along one coordinate, the others held; or one design tied across a schedule's knots): the same measures,
    constraints and reports, evaluated by the base problem's compiled programs (nothing compiles anew: the
    Jacobian is the base's times E)."""

    base: AbstractProblem
    space: DesignSpace
    offset: np.ndarray
    E: np.ndarray

    @classmethod
    def coordinate(cls, base, space, x_base, index: int) -> "OnLine":
        """The line along coordinate ``index`` of ``base``, the others held at ``x_base``."""
        offset = np.array(x_base, dtype=float)
        offset[index] = 0.0
        E = np.zeros((offset.size, 1))
        E[index, 0] = 1.0
        return cls(base, space, offset, E)

    budget = property(lambda self: self.base.budget)
    limits = property(lambda self: self.base.limits)
    actuator = property(lambda self: self.base.actuator)
    store = property(lambda self: self.base.store)
    p = property(lambda self: self.base.p)
    tracks = property(lambda self: getattr(self.base, "tracks", ()))
    track_names = property(lambda self: self.base.track_names)
    values_from_jacobian = property(lambda self: self.base.values_from_jacobian)

    def embed(self, x):
        """The base problem's design of subspace point x (traceable)."""
        return jnp.asarray(self.offset) + jnp.asarray(self.E) @ jnp.asarray(x)

    def _host(self, x) -> np.ndarray:
        return self.offset + self.E @ np.asarray(x, dtype=float).reshape(-1)

    def measures(self, x):
        return self.base.measures(self.embed(x))

    def from_measures(self, m):
        return self.base.from_measures(m)

    def constraint_names(self) -> list[str]:
        return self.base.constraint_names()

    def compiled_vector(self, x):
        return self.base.compiled_vector(self._host(x))

    def compiled_jacobian(self, x):
        v, jac = self.base.compiled_jacobian(self._host(x))
        return v, np.asarray(jac) @ self.E

    def compiled_evaluation(self, x):
        return self.base.compiled_evaluation(self._host(x))

    def report(self, x, evaluation=None) -> dict:
        return self.base.report(self._host(x), evaluation)

    def describe(self, x) -> dict:
        return self.base.describe(self._host(x))


def family_problem(problem):
    """``problem`` with rho4 its only design variable: the space's fixed and start values (K_o's weights
    by default, the space's actuator) and, where rho4 is free in ``problem``, its bounds. Where
    ``problem``'s own start is that line's K_o point (rho4 free, nothing clipped into its bounds), the
    family runs on ``problem``'s compiled programs (:class:`OnLine`); otherwise it is a problem of its own."""
    space = problem.space
    bounds = {"rho4": space.bounds[space.names.index("rho4")]} if "rho4" in space.names else None
    line = DesignSpace.create(("rho4",), rho=space.rho, actuator=space.actuator, bounds=bounds,
                              tie_back_emf=space.tie_back_emf)
    own = eqx.tree_at(lambda q: q.space, problem, line)
    if "rho4" not in space.names:
        return own
    on = OnLine.coordinate(problem, line, np.asarray(space.x0(), dtype=float), space.names.index("rho4"))
    a, b = on.describe(line.x0()), own.describe(line.x0())
    same = a.keys() == b.keys() and all(np.isclose(a[k], b[k], rtol=1e-12, atol=0.0) for k in a)
    return on if same else own


def _baseline(line, x, message: str, iterations: int = 0) -> Baseline:
    rep = line.report(x)
    viol = float(max(0.0, max(rep["constraints"].values())))
    per = rep["per_track"]
    return Baseline(design=line.describe(x), objective_mm_s2=float(rep["objective"]),
                    W_J={t: float(d["W_J"]) for t, d in per.items()},
                    W_exact_J={t: float(d["W_exact_J"]) for t, d in per.items()}, max_violation=viol,
                    feasible=viol <= FEASIBILITY_TOL, message=message, iterations=iterations)


def paper_baselines(problem, solver: AbstractSolver | None = None) -> dict:
    """The paper's baselines of a :class:`~railsusp_jax.design.CoDesignProblem` (Section III).

    Arguments:
        problem: the co-design problem (its space's start values are K_o's weights unless configured).
        solver: the solver of K_o's family (default ``SLSQP(strict=False)``).

    Returns:
        {"paper_K_o": :class:`Baseline` (K_o as it is), "paper_family": :class:`Baseline` (the best rho4 of
        K_o's line under the problem's constraints; ``feasible`` False, with the solver's message, where no
        rho4 within its bounds meets them)}."""
    line = family_problem(problem)
    x0 = line.space.x0()
    out = {"paper_K_o": _baseline(line, x0, "the paper's K_o (Section III weights) as it is")}
    try:
        r = optimize(line, SLSQP(strict=False) if solver is None else solver)
    except (OptimizationError, FloatingPointError) as e:
        out["paper_family"] = Baseline(None, None, {}, {}, None, False, f"K_o's family (rho4 varied): {e}")
    else:
        out["paper_family"] = _baseline(line, r.x, f"K_o's family (rho4 varied) under the same constraints: "
                                                    f"{r.message}", r.stats.iterations)
    return out


def improvement_percent(objective: float, baseline: Baseline) -> float | None:
    """100 (1 - objective / baseline objective): % by which ``objective`` rides better (None without one)."""
    b = baseline.objective_mm_s2
    return None if b is None or not np.isfinite(b) else 100.0 * (1.0 - float(objective) / b)
