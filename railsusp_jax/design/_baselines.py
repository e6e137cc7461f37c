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
import numpy as np

from ._optimize import optimize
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


def family_problem(problem):
    """``problem`` with rho4 its only design variable: the space's fixed and start values (K_o's weights
    by default, the space's actuator) and, where rho4 is free in ``problem``, its bounds."""
    space = problem.space
    bounds = {"rho4": space.bounds[space.names.index("rho4")]} if "rho4" in space.names else None
    line = DesignSpace.create(("rho4",), rho=space.rho, actuator=space.actuator, bounds=bounds,
                              tie_back_emf=space.tie_back_emf)
    return eqx.tree_at(lambda q: q.space, problem, line)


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
