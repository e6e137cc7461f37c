"""``optimize(problem, solver)``: the one entry point of the design layer (as diffrax's
``diffeqsolve(terms, solver, ...)``).

The problem says what is optimised (:class:`CoDesignProblem`, :class:`SpectralProblem`,
:class:`GuardedProblem`), the solver how (:class:`SLSQP`, :class:`TrustConstr`,
:class:`AugmentedLagrangian`, a design map by :class:`Continuation`, a Pareto front by
:class:`Pareto`); the result is typed (:class:`DesignSolution`, :class:`DesignMap`,
:class:`ParetoFront`), each with ``.result`` and ``.stats``.
"""

from __future__ import annotations

import dataclasses
import time
from typing import ClassVar

import numpy as np

from ._solution import RESULTS, DesignSolution, OptimizationError
from ._solvers import SLSQP, AbstractSolver


def optimize(problem, solver: AbstractSolver | None = None, *, x0=None, callbacks=(), checkpoint=None,
             resume: bool = False):
    """Best design of ``problem`` by ``solver``.

    Arguments:
        problem: an :class:`~railsusp_jax.design.AbstractProblem`.
        solver: an :class:`~railsusp_jax.design.AbstractSolver` (default :class:`SLSQP`).
        x0: start (log design; default the space's start values, the paper's K_o).
        callbacks: callables called with each iteration's record (a dict: iteration, objective,
            max_violation, design, seconds, ...; a design map's records carry a ``message``).
        checkpoint: a JSON path written after every iteration; ``resume`` continues from it
            (another problem's or solver's checkpoint is refused).

    Returns:
        the solver's typed result (:class:`DesignSolution` for point solvers). Raises
        :class:`OptimizationError` where no feasible point is found."""
    solver = SLSQP() if solver is None else solver
    return solver.run(problem, x0=x0, callbacks=callbacks, checkpoint=checkpoint, resume=resume)


@dataclasses.dataclass(frozen=True)
class ParetoPoint:
    """One budget of a Pareto front: its solution, or None with the solver's message where infeasible."""

    budget_J: float
    solution: DesignSolution | None
    message: str = ""


@dataclasses.dataclass(frozen=True)
class ParetoFront:
    """Best ride per energy budget; ``result`` is ``successful`` where every budget has a design."""

    points: tuple
    seconds: float

    @property
    def result(self) -> RESULTS:
        return RESULTS.successful if all(p.solution is not None for p in self.points) else RESULTS.infeasible

    @property
    def stats(self) -> dict:
        return {"solves": len(self.points), "seconds": self.seconds,
                "iterations": sum(p.solution.stats.iterations for p in self.points if p.solution is not None)}


class Pareto(AbstractSolver):
    """Best ride for each energy budget W <= b (J), warm-started along the sweep: ``optimize(problem,
    Pareto(budgets))`` returns a :class:`ParetoFront`; an infeasible budget is reported, not dropped.

    Arguments:
        budgets_J: the budgets (J).
        solver: the point solver (default :class:`SLSQP`).
    """

    budgets_J: tuple
    solver: AbstractSolver = SLSQP()
    name: ClassVar[str] = "pareto"

    def run(self, problem, x0=None, callbacks=(), checkpoint=None, resume=False) -> ParetoFront:
        if checkpoint is not None or resume:
            raise ValueError("checkpoint: a Pareto front is not checkpointed")
        t0, out, x = time.time(), [], x0
        for b in np.asarray(self.budgets_J, dtype=float):
            try:
                r = self.solver.run(problem.at(budget=float(b)), x0=x)
            except OptimizationError as e:  # e.g. a budget below the most any design can harvest
                out.append(ParetoPoint(float(b), None, str(e)))
                continue
            x = r.x
            out.append(ParetoPoint(float(b), r))
            for cb in callbacks:
                cb({"budget_J": float(b), "objective": r.objective,
                    "message": f"budget {b:+.1f} J: objective {r.objective:.4f}"})
        return ParetoFront(tuple(out), time.time() - t0)
