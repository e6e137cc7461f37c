"""railsusp_jax: differentiable design of self-powered active lateral secondary
suspensions for railway vehicles (after Wang, Mei, Zhang, Li, "Self-powered Active
Lateral Secondary Suspension for Railway Vehicles").

Importing the package switches JAX to float64 (``jax_enable_x64``): LQR weights
of 1e-11 and stiffnesses of 1e7 meet in the same Riccati equation.

Layers, each a subpackage that imports only the ones before it:
model -> control -> track -> simulate -> metrics -> design -> studies -> cli.
The names below are the public API; the design names (problems, actuators, solvers,
``optimize`` and its results) load the design layer (scipy.optimize, optax) on first use.
"""

import importlib as _importlib

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from ._errors import NumericalError, UnstableSystemError  # noqa: E402
from .control import (K_FRUGAL_RHO, K_O_RHO, LQR, Guarded, LQRSolution, OutputWeights, Passive,  # noqa: E402
                      RiccatiError, Switching, SwitchingSettings, close_loop, lqr, lqr_design, switching_system)
from .metrics import (ActuatorDuty, Deflections, EnergyFlows, RideIndices, actuator_duty, deflections,  # noqa: E402
                      electrical_energy, energy, eq14_from_works, mechanical_works, ride)
from .model import (ActuatorParams, LTISystem, VehicleModel, VehicleParams, active_plant, build_model,  # noqa: E402
                    load_config, passive, state_space)
from .simulate import Simulation, simulate  # noqa: E402
from .track import Track, bundled_track, load_track, synthesize_track, write_track  # noqa: E402

_DESIGN = ("CoDesignProblem", "SpectralProblem", "GuardedProblem", "DesignSpace", "Limits", "IdealActuator",
           "Eq17Actuator", "ElectromechanicalActuator", "Store", "SLSQP", "TrustConstr", "AugmentedLagrangian",
           "Continuation", "Pareto", "optimize", "DesignSolution", "DesignMap", "ParetoFront", "RESULTS",
           "OptimizationError")
_LAZY = {name: "design" for name in _DESIGN}


def __getattr__(name):
    if name in _LAZY:
        return getattr(_importlib.import_module(f".{_LAZY[name]}", __name__), name)
    raise AttributeError(f"module 'railsusp_jax' has no attribute {name!r}")


__all__ = [
    "NumericalError", "UnstableSystemError",
    # model
    "VehicleParams", "ActuatorParams", "load_config", "VehicleModel", "build_model", "state_space", "LTISystem",
    "active_plant", "passive",
    # control
    "OutputWeights", "LQRSolution", "lqr_design", "lqr", "RiccatiError", "close_loop", "K_O_RHO", "K_FRUGAL_RHO",
    "SwitchingSettings", "switching_system", "Passive", "LQR", "Switching", "Guarded",
    # track
    "Track", "bundled_track", "load_track", "synthesize_track", "write_track",
    # simulate
    "Simulation", "simulate",
    # metrics
    "RideIndices", "ride", "Deflections", "deflections", "EnergyFlows", "energy", "eq14_from_works",
    "mechanical_works", "electrical_energy", "ActuatorDuty", "actuator_duty",
    # design (lazy)
    *_DESIGN,
]
__version__ = "0.3.0"
