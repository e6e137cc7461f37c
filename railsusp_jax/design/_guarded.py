"""Design under the guarded law (scenario A'): K_o's weights optimised for the ride that the guarded
eq (18) loop delivers, with its final storage as a constraint.

With the guard the store cannot drain past E_th + margin, so the energy constraint of the
LQR co-design (W <= budget) becomes a property of the loop; what a design still trades is
ride against how often the guard has to act. ``optimize(GuardedProblem(...), SLSQP(...))`` minimises the
guarded y_ca over log(rho1 = rho3) and log(rho4) of K_o (rho2 = 0.4 holds the scale gauge;
the frugal gain stays the paper's) subject to ending the run with no less energy in store
than it started with (final storage <= E_ini + budget_J). Both are smooth functions of the
weights (the switch and the guard are smooth blends; fixed steps on the sample grid make the
discrete solution smooth too), and their Jacobian is one reverse-mode pass per output through
the diffrax loop and the Riccati solve (FD-checked in tests/control/test_switching.py).
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp

from ..control import SwitchingSettings, switching_system
from ..metrics import ride_indices
from ..model import ActuatorParams, VehicleParams
from ..simulate import diffrax_simulator, simulate
from ..track import Track
from ._actuators import AbstractActuator, Store
from ._problem import AbstractProblem, Limits, problem_programs
from ._space import DesignSpace

#: bounds of (rho1 = rho3, rho4)
GUARDED_BOUNDS = {"rho13": (1e-4, 1.0), "rho4": (1e-12, 1e-8)}


class GuardedLoop(AbstractActuator):
    """The electromechanical actuator under the guarded eq (18) law (its energy is the store's trajectory)."""

    name: ClassVar[str] = "electromechanical"

    def track_measures(self, sim, space, x, store, width, limits):
        return {}

    def describe(self, space, x):
        return space.describe(x)


class GuardedProblem(AbstractProblem):
    """K_o's weights (rho1 = rho3, rho4; rho2 = 0.4 holds the scale gauge, the frugal gain stays the paper's)
    for the best guarded y_ca subject to final storage <= E_ini + budget on one track.

    Arguments:
        track: the :class:`~railsusp_jax.track.Track`.
        p: the vehicle.
        settings: the :class:`~railsusp_jax.control.SwitchingSettings` (thresholds, guard, eta, mu).
        actuator_params: the electromechanical actuator (None: the ideal actuator).
        budget: J the run may draw from the store.
        substeps: fixed diffrax steps per track sample.
    """

    track: Track
    p: VehicleParams
    settings: SwitchingSettings
    actuator_params: ActuatorParams | None
    budget: float
    space: DesignSpace
    substeps: int = eqx.field(static=True)
    limits: Limits = eqx.field(static=True)
    _programs: ClassVar[tuple] = problem_programs("guarded")

    def __init__(self, track: Track, p: VehicleParams | None = None, settings: SwitchingSettings | None = None,
                 actuator_params: ActuatorParams | None = None, *, budget: float = 0.0, substeps: int = 1):
        self.track, self.p = track, VehicleParams() if p is None else p
        self.settings = SwitchingSettings(mu=0.15) if settings is None else settings
        self.actuator_params, self.budget, self.substeps = actuator_params, float(budget), int(substeps)
        self.space = DesignSpace.create(("rho13", "rho4"), bounds=GUARDED_BOUNDS)
        self.limits = Limits()

    @property
    def actuator(self):
        return GuardedLoop()

    @property
    def store(self):
        return Store(self.settings.mu)

    @property
    def track_names(self) -> list[str]:
        return [self.track.name]

    def constraint_names(self) -> list[str]:
        return [f"final_storage[{self.track.name}]"]

    def measures(self, x):
        """Guarded y_ca (m/s^2), final and maximum storage (J) of log(rho1 = rho3), log(rho4)."""
        sim_ = diffrax_simulator(rtol=1e-8, atol=1e-10, fixed=True)
        rho = self.space.rho_of(jnp.asarray(x))
        sysm = switching_system(self.p, weights_o=rho, settings=self.settings, actuator=self.actuator_params,
                                guarded=True)
        res = simulate(sysm, self.track, substeps=self.substeps, simulator=sim_)
        W = res["storage_J"]
        return {"yca": ride_indices(res)["yca"], "final_storage_J": W[-1], "max_storage_J": jnp.max(W)}

    def from_measures(self, m):
        cap = self.settings.E_ini + self.budget
        return 1e3 * m["yca"], ((m["final_storage_J"] - cap) / 10.0)[None]

    def jacobian(self, x):
        """Reverse mode: diffrax's checkpointed adjoint differentiates the loop in reverse only."""
        return self.reverse_jacobian(x)

    def report(self, x, evaluation=None) -> dict:
        """Guarded y_ca (mm/s^2), final storage (J) and the largest rise above E_th (J)."""
        m = (self.compiled_evaluation(x) if evaluation is None else evaluation)[0]
        return {"objective": 1e3 * float(m["yca"]), "final_storage_J": float(m["final_storage_J"]),
                "max_rise_J": float(m["max_storage_J"]) - float(self.settings.E_th)}
