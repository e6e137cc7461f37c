"""Design under the guarded law (scenario A'): K_o's weights optimised for the ride that the guarded
eq (18) loop delivers, with its final storage as a constraint.

With the guard the store cannot drain past E_th + margin, so the energy constraint of the
LQR co-design (W <= budget) becomes a property of the loop; what a design still trades is
ride against how often the guard has to act. :func:`optimize_guarded` minimises the
guarded y_ca over log(rho1 = rho3) and log(rho4) of K_o (rho2 = 0.4 holds the scale gauge;
the frugal gain stays the paper's) subject to ending the run with no less energy in store
than it started with (final storage <= E_ini + budget_J). Both are smooth functions of the
weights (the switch and the guard are smooth blends; fixed steps on the sample grid make the
discrete solution smooth too), and their Jacobian is one reverse-mode pass per output through
the diffrax loop and the Riccati solve (FD-checked in tests/control/test_switching.py).
"""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np
import scipy.optimize

from ..control import K_O_RHO, SwitchingSettings, switching_system
from ..metrics import ride_indices
from ..model import ActuatorParams, VehicleParams
from ..simulate import diffrax_simulator, simulate
from ._scipy_driver import OptimizationError

#: log bounds of (rho1 = rho3, rho4)
GUARDED_BOUNDS = ((np.log(1e-4), np.log(1.0)), (np.log(1e-12), np.log(1e-8)))


@dataclasses.dataclass(frozen=True)
class GuardedOptimum:
    """K_o's weights for the guarded loop: design, guarded y_ca (mm/s^2), final storage (J), history."""

    design: dict
    objective: float
    final_storage_J: float
    max_rise_J: float
    start: dict  #: the same quantities at the paper's K_o
    iterations: int
    seconds: float
    success: bool
    message: str
    history: list


def guarded_run(p: VehicleParams, track, settings: SwitchingSettings, actuator: ActuatorParams | None = None,
                substeps: int = 1):
    """log(rho1 = rho3), log(rho4) -> (guarded y_ca in mm/s^2, final storage J, max storage J) (jit-able)."""
    sim_ = diffrax_simulator(rtol=1e-8, atol=1e-10, fixed=True)

    def f(logx):
        r13, r4 = jnp.exp(logx[0]), jnp.exp(logx[1])
        rho = jnp.stack([r13, jnp.asarray(K_O_RHO[1]), r13, r4])
        sysm = switching_system(p, weights_o=rho, settings=settings, actuator=actuator, guarded=True)
        res = simulate(sysm, track, substeps=substeps, simulator=sim_)
        W = res["storage_J"]
        return jnp.stack([1e3 * ride_indices(res)["yca"], W[-1], jnp.max(W)])

    return f


def optimize_guarded(p: VehicleParams, track, settings: SwitchingSettings | None = None,
                     actuator: ActuatorParams | None = None, budget_J: float = 0.0, maxiter: int = 30,
                     substeps: int = 1, progress=None) -> GuardedOptimum:
    """SLSQP on K_o's weights under the guard (exact Jacobians); starts from the paper's K_o."""
    settings = SwitchingSettings(mu=0.15) if settings is None else settings
    f = guarded_run(p, track, settings, actuator, substeps)
    fj, J = jax.jit(f), jax.jit(jax.jacrev(f))  # reverse mode: the Riccati solve of K_o has a VJP rule
    memo: dict = {}

    def ev(x):
        k = tuple(np.asarray(x, dtype=float))
        if k not in memo:
            v = np.asarray(fj(jnp.asarray(x)))
            if not np.all(np.isfinite(v)):
                raise OptimizationError(f"guarded design: non-finite ride or storage at log weights {list(k)}")
            memo[k] = v
        return memo[k]

    def jac(x):
        k = ("J",) + tuple(np.asarray(x, dtype=float))
        if k not in memo:
            memo[k] = np.asarray(J(jnp.asarray(x)))
        return memo[k]

    x0 = np.array([np.log(K_O_RHO[0]), np.log(K_O_RHO[3])])
    cap = settings.E_ini + budget_J
    history, t0 = [], time.perf_counter()

    def cb(x, *_):
        v = ev(x)
        history.append({"iteration": len(history) + 1, "objective": float(v[0]), "final_storage_J": float(v[1]),
                        "seconds": time.perf_counter() - t0})
        if progress is not None:
            progress(f"guarded design: iteration {len(history)}: y_ca {v[0]:.4f} mm/s^2, final storage "
                     f"{v[1]:.2f} J (cap {cap:g}), {time.perf_counter() - t0:.0f} s")

    start = ev(x0)
    res = scipy.optimize.minimize(
        lambda x: ev(x)[0], x0, jac=lambda x: jac(x)[0], method="SLSQP", bounds=GUARDED_BOUNDS, callback=cb,
        constraints=[{"type": "ineq", "fun": lambda x: np.array([(cap - ev(x)[1]) / 10.0]),
                      "jac": lambda x: -jac(x)[1:2] / 10.0}],
        options={"ftol": 1e-9, "maxiter": maxiter})
    v = ev(res.x)
    if v[1] > cap + 1e-4:
        raise OptimizationError(f"guarded design ended infeasible: final storage {v[1]:.4f} J > {cap:g} J "
                                f"({res.message})")
    design = {"rho1": float(np.exp(res.x[0])), "rho2": float(K_O_RHO[1]), "rho3": float(np.exp(res.x[0])),
              "rho4": float(np.exp(res.x[1]))}
    return GuardedOptimum(design, float(v[0]), float(v[1]), float(v[2]) - settings.E_th,
                          {"objective": float(start[0]), "final_storage_J": float(start[1]),
                           "max_rise_J": float(start[2]) - settings.E_th},
                          int(res.nit), time.perf_counter() - t0, bool(res.success), str(res.message), history)
