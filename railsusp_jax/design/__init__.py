"""Design layer: problems, actuators and solvers as objects, one :func:`optimize`, typed results.

- Problems (:class:`AbstractProblem`): :class:`CoDesignProblem` (time domain, per track, batched or
  an ensemble with a quantile constraint), :class:`SpectralProblem` (expected ride and energy of a
  track PSD), :class:`GuardedProblem` (K_o's weights under the guarded eq (18) law),
  :class:`JourneyProblem` (a route at its own speeds, the weights a :class:`ScheduleSpace` in speed).
- Actuators (:class:`AbstractActuator`): :class:`IdealActuator` (eq 14 with eta),
  :class:`Eq17Actuator`, :class:`ElectromechanicalActuator`; the :class:`Store` carries mu.
- Solvers (:class:`AbstractSolver`): :class:`SLSQP`, :class:`TrustConstr` (scipy with exact JAX
  Jacobians), :class:`AugmentedLagrangian` (pure JAX), :class:`Continuation` (the (eta, mu) design
  map by continuation on r(eta, mu)), :class:`Pareto` (ride against the energy budget).
- Results: :class:`DesignSolution`, :class:`DesignMap`, :class:`ParetoFront`, with ``.result``
  (:class:`RESULTS`) and ``.stats``.
"""

from ._actuators import AbstractActuator, ElectromechanicalActuator, Eq17Actuator, IdealActuator, Store
from ._continuation import Continuation, DesignMap, MapNode, endpoint_vectors, work_ratio_bound
from ._guarded import GuardedProblem
from ._journey import JourneyProblem, ScheduleSpace
from ._robust_journey import RobustJourneyProblem
from ._optimize import Pareto, ParetoFront, ParetoPoint, optimize
from ._problem import (ENERGY_SCALE_J, AbstractProblem, CoDesignProblem, Limits, energy_quantile,
                       parse_objective)
from ._solution import RESULTS, Constraint, DesignSolution, OptimizationError, Stats
from ._solvers import SLSQP, AbstractSolver, AugmentedLagrangian, TrustConstr
from ._space import ALIASES, DEFAULT_BOUNDS, KNOWN, LEGACY_KEYS, UNITS, DesignSpace, parse_bounds, parse_vary
from ._spectral import SpectralProblem

__all__ = [
    "AbstractProblem", "CoDesignProblem", "SpectralProblem", "GuardedProblem", "JourneyProblem", "RobustJourneyProblem", "ScheduleSpace", "DesignSpace", "Limits",
    "AbstractActuator", "IdealActuator", "Eq17Actuator", "ElectromechanicalActuator", "Store",
    "AbstractSolver", "SLSQP", "TrustConstr", "AugmentedLagrangian", "Continuation", "Pareto",
    "optimize", "DesignSolution", "DesignMap", "ParetoFront", "RESULTS", "OptimizationError",
]
