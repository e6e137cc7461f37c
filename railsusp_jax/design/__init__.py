"""Design layer: the design space (log coordinates, bounds, scale gauge), the co-design
problem (ride objective, per-track constraints), the scipy driver with exact JAX Jacobians,
the pure-JAX augmented Lagrangian and its (eta, mu) design map, the (eta, mu) design map by
continuation on the work-ratio bound r(eta, mu), and K_o's weights designed for
the guarded eq (18) loop."""

from ._guarded import GUARDED_BOUNDS, GuardedOptimum, guarded_run, optimize_guarded
from ._spectral import SpectralProblem
from ._continuation import ContinuationMap, MapNode, continuation_map, endpoint_vectors, work_ratio_bound
from ._auglag import design_map, problem_solver, solve_al, solve_al_stepwise
from ._optimize import METHODS, optimize, pareto_front
from ._problem import (ACTUATOR_MODELS, ENERGY_SCALE_J, CoDesignProblem, CompiledProblem, Limits, Problem,
                       energy_quantile, parse_objective)
from ._scipy_driver import (OptimizationError, OptimizeResult, constraints_json, finish, fitted_multipliers,
                            kkt_residual, load_checkpoint, signature, solve)
from ._space import ALIASES, DEFAULT_BOUNDS, KNOWN, LEGACY_KEYS, UNITS, DesignSpace, parse_bounds, parse_vary

__all__ = [
    "GUARDED_BOUNDS", "GuardedOptimum", "guarded_run", "optimize_guarded",
    "SpectralProblem", "ContinuationMap", "MapNode", "continuation_map", "endpoint_vectors", "work_ratio_bound",
    "design_map", "problem_solver", "solve_al", "solve_al_stepwise", "METHODS", "optimize", "pareto_front",
    "ACTUATOR_MODELS", "ENERGY_SCALE_J", "CoDesignProblem", "CompiledProblem", "Limits", "Problem", "energy_quantile",
    "parse_objective",
    "OptimizationError", "OptimizeResult", "constraints_json", "finish", "fitted_multipliers", "kkt_residual",
    "load_checkpoint", "signature", "solve",
    "ALIASES", "DEFAULT_BOUNDS", "KNOWN", "LEGACY_KEYS", "UNITS", "DesignSpace", "parse_bounds", "parse_vary",
]
