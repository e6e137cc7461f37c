"""railsusp_jax: differentiable design of self-powered active lateral secondary
suspensions for railway vehicles (after Wang, Mei, Zhang, Li, "Self-powered Active
Lateral Secondary Suspension for Railway Vehicles").

The package runs in float64 (``jax_enable_x64``): LQR weights of 1e-11 and stiffnesses
of 1e7 meet in the same Riccati equation. Importing it switches JAX over where JAX is
loaded already, and otherwise sets ``JAX_ENABLE_X64=1`` in the environment, which JAX
reads when it loads (so child processes inherit it): either way before JAX makes an array.

Layers, each a subpackage that imports only the ones before it:
model -> control -> track -> simulate -> metrics -> design -> studies -> cli.
The names below are the public API. Importing the package imports none of them (nor JAX):
each loads its subpackage on first use (the design names load the design layer: scipy.optimize,
optax), so that the ``railsusp`` command can take over Ctrl-C before JAX is imported.
"""

import importlib as _importlib
import os as _os
import sys as _sys
import types as _types

if "jax" in _sys.modules:
    _sys.modules["jax"].config.update("jax_enable_x64", True)
else:
    _os.environ["JAX_ENABLE_X64"] = "1"

from ._errors import NumericalError, UnstableSystemError  # noqa: E402  (no imports of its own)

_DESIGN = ("CoDesignProblem", "SpectralProblem", "GuardedProblem", "DesignSpace", "Limits", "IdealActuator",
           "Eq17Actuator", "ElectromechanicalActuator", "Store", "SLSQP", "TrustConstr", "AugmentedLagrangian",
           "Continuation", "Pareto", "optimize", "DesignSolution", "DesignMap", "ParetoFront", "RESULTS",
           "OptimizationError")
#: subpackage -> the names of the public API it defines, in ``__all__`` order
_FROM = {
    "model": ("VehicleParams", "ActuatorParams", "load_config", "VehicleModel", "build_model", "state_space",
              "LTISystem", "active_plant", "passive"),
    "control": ("OutputWeights", "LQRSolution", "lqr_design", "lqr", "RiccatiError", "close_loop", "K_O_RHO",
                "K_FRUGAL_RHO", "SwitchingSettings", "switching_system", "Passive", "LQR", "Switching", "Guarded"),
    "track": ("Track", "bundled_track", "load_track", "synthesize_track", "write_track"),
    "simulate": ("Simulation", "simulate"),
    "metrics": ("RideIndices", "ride", "Deflections", "deflections", "EnergyFlows", "energy", "eq14_from_works",
                "mechanical_works", "electrical_energy", "ActuatorDuty", "actuator_duty"),
    "design": _DESIGN,
}
_LAZY = {name: sub for sub, names in _FROM.items() for name in names}
_SUBPACKAGES = ("model", "control", "track", "simulate", "metrics", "design", "studies")


def __getattr__(name):
    if name in _LAZY:
        value = getattr(_importlib.import_module(f".{_LAZY[name]}", __name__), name)
        globals()[name] = value
        return value
    if name in _SUBPACKAGES:  # `import railsusp_jax; railsusp_jax.track.PSD_NAMES`
        return _importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module 'railsusp_jax' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(__all__))


class _Package(_types.ModuleType):
    """The package's module type: ``railsusp_jax.simulate`` stays the function :func:`simulate` when the
    subpackage of that name is imported (the import system then sets the attribute to the subpackage)."""

    @property
    def simulate(self):
        if "simulate" in self.__dict__:
            return self.__dict__["simulate"]
        return _importlib.import_module(".simulate", __name__).simulate

    @simulate.setter
    def simulate(self, value):
        if not isinstance(value, _types.ModuleType):  # a user's (monkeypatch's) replacement is kept
            self.__dict__["simulate"] = value

    @simulate.deleter
    def simulate(self):
        self.__dict__.pop("simulate", None)


_sys.modules[__name__].__class__ = _Package

__all__ = [
    "NumericalError", "UnstableSystemError",
    *(name for names in _FROM.values() for name in names),
]
__version__ = "0.3.0"
