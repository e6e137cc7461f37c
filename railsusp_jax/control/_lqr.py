"""Output-weighted LQR of eqs (10)-(13).

y = [yc_dd, psic_dd, thetac_dd] = C x + D u (rows of A and B of the active plant),
Q1 = diag(rho1, rho2, rho3), R1 = rho4 I, and

    Q = C'Q1C,  R = D'Q1D + R1,  N = C'Q1D,  u = -K x

(python-control's sign; the paper's printed ``u = Kx`` uses MATLAB's K for ``u = -Kx``).
The paper's gains: K_o from rho = (0.01, 0.4, 0.01, 4e-11) and the frugal gain of
eq (18) (the paper's "K_p") from (0.01, 0.4, 0.01, 1e-10); Section VI prints rho4 as
4e11 / 1e10, Section III's 4e-11 / 1e-10 is what every check agrees with.
The gain is designed on the plant at the simulated speed.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._programs import Program
from ..model import ActivePlant, VehicleParams, active_plant
from ..model._config import RHO_INFO
from ..model._params import check_fields, guard_fields, is_traced, value_repr
from ._riccati import RiccatiError, care, check_riccati

K_O_RHO = (0.01, 0.4, 0.01, 4e-11)
K_FRUGAL_RHO = (0.01, 0.4, 0.01, 1e-10)


#: name -> (symbol, unit, kind) of the weights (model.check_fields)
_WEIGHTS_INFO = {k: (k, unit, kind) for k, (unit, kind) in RHO_INFO.items()}


class OutputWeights(eqx.Module):
    """LQR weights of eq (10): rho1 (y_c''), rho2 (psi_c''), rho3 (theta_c''), rho4 (U_1^2 + U_2^2, N^-2).

    Defaults: the paper's K_o. A pytree: ``jax.grad`` of a function of the weights returns
    an ``OutputWeights`` of derivatives. Concrete values must be finite, rho1..rho3 >= 0
    and rho4 > 0 (a ValueError); traced ones outside that range become NaN (the returned status, as
    for :class:`~railsusp_jax.VehicleParams`)."""

    rho1: float = K_O_RHO[0]
    rho2: float = K_O_RHO[1]
    rho3: float = K_O_RHO[2]
    rho4: float = K_O_RHO[3]

    def __post_init__(self):
        guard_fields(self, _WEIGHTS_INFO)

    def __check_init__(self):
        check_fields(self, _WEIGHTS_INFO, "OutputWeights (LQR weight)")

    @classmethod
    def of(cls, rho) -> "OutputWeights":
        """From an OutputWeights, a sequence (rho1, rho2, rho3, rho4) or None (K_o)."""
        if rho is None:
            return cls()
        if isinstance(rho, cls):
            return rho
        r = tuple(rho[i] for i in range(len(rho)))
        if len(r) != 4:
            raise ValueError(f"LQR weights: expected 4 values rho1..rho4, got {len(r)}")
        return cls(*r)

    def as_array(self) -> jnp.ndarray:
        return jnp.stack([jnp.asarray(getattr(self, k), dtype=jnp.float64) for k in ("rho1", "rho2", "rho3", "rho4")])

    def to_dict(self) -> dict[str, float]:
        return {k: float(getattr(self, k)) for k in ("rho1", "rho2", "rho3", "rho4")}

    def __repr__(self):
        return value_repr(self)


def _plant(p) -> ActivePlant:
    return p if isinstance(p, ActivePlant) else active_plant(p)


def lqr_weights(p: VehicleParams | ActivePlant, rho):
    """(A, B, Q, R, N) of eqs (10)-(13) for weights rho (OutputWeights or rho1..rho4)."""
    plant = _plant(p)
    rho = OutputWeights.of(rho).as_array()
    C, D = plant.ride_rows
    Q1 = jnp.diag(rho[:3])
    R1 = rho[3] * jnp.eye(2)
    sym = lambda M: 0.5 * (M + M.T)  # noqa: E731  (exactly symmetric for the oracles)
    return plant.A, plant.B, sym(C.T @ Q1 @ C), sym(D.T @ Q1 @ D + R1), C.T @ Q1 @ D


class LQRSolution(eqx.Module):
    """python-control's ``(K, S, E)`` for u = -K x, with the plant it was designed on.

    ``K`` (2 x 34) the gain, ``S`` the Riccati solution, ``E`` the closed-loop
    eigenvalues (computed on access). ``plant`` carries the speed, so
    :func:`close_loop` reuses it instead of rebuilding the model."""

    K: jnp.ndarray
    S: jnp.ndarray
    plant: ActivePlant
    weights: OutputWeights

    @property
    def E(self):
        return jnp.linalg.eigvals(self.plant.A - self.plant.B @ self.K)

    def check(self, tol: float = 1e-8) -> dict:
        """Host-side diagnostics; raises :class:`RiccatiError` naming the violated condition."""
        A, B, Q, R, N = lqr_weights(self.plant, self.weights)
        return check_riccati(A, B, Q, R, N, self.S, tol=tol)


def lqr_design(p: VehicleParams | ActivePlant, weights=None) -> LQRSolution:
    """Solve eqs (10)-(13) once: the gain K, the Riccati solution S.

    Differentiable under jit/vmap in both modes (``jax.jvp``/``jacfwd`` and ``jax.grad``/``jacrev``:
    one implicit tangent rule of the Riccati solve, transposed by JAX for reverse mode). An eager call
    whose gain is not finite raises :class:`RiccatiError`; a traced one returns it (NaN: the status)."""
    plant = _plant(p)
    w = OutputWeights.of(weights)
    A, B, Q, R, N = lqr_weights(plant, w)
    S = care(A, B, Q, R, N)
    K = jnp.linalg.solve(R, B.T @ S + N.T)
    if not is_traced(K) and not np.all(np.isfinite(np.asarray(K))):  # traced: the NaN gain is the status
        raise RiccatiError(f"lqr_design: the Riccati solve gave a non-finite gain at V = "
                           f"{float(np.ravel(np.asarray(plant.speed))[0]):g} m/s with {w!r} (the plant is not "
                           "stabilisable with these weights, or its parameters are singular)")
    return LQRSolution(K=K, S=S, plant=plant, weights=w)


#: the design as one program (disk-cached from the CLI: a later process loads it instead of tracing the solver)
_DESIGN = Program("lqr_design", lambda p, weights: (lqr_design(p, weights), lqr_weights(_plant(p), weights)))


def lqr_design_checked(p: VehicleParams, weights=None, tol: float = 1e-8) -> tuple[LQRSolution, dict]:
    """Compiled :func:`lqr_design` plus host-side Riccati diagnostics; raises RiccatiError if untrustworthy."""
    sol, (A, B, Q, R, N) = _DESIGN(p, OutputWeights.of(weights))  # the weights from the program: no eager ops
    return sol, check_riccati(*(np.asarray(v) for v in (A, B, Q, R, N)), np.asarray(sol.S), tol=tol)
