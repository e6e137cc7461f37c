"""Output-weighted LQR of eqs (10)-(13) and the ideal-actuator closed loop.

y = [yc_dd, psic_dd, thetac_dd] = C x + D u (rows of A and B of the active model),
Q1 = diag(rho1, rho2, rho3), R1 = rho4 I, and

    Q = C'Q1C,  R = D'Q1D + R1,  N = C'Q1D,  u = -K x  (ERRATA 3).

K_o uses rho = (0.01, 0.4, 0.01, 4e-11), K_p uses (0.01, 0.4, 0.01, 1e-10)
(ERRATA 4). The gain is designed on the model at the simulated speed.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .lqr import check_riccati, care, lqr_gain
from .params import VehicleParams
from .system import active_plant, closed_loop_system

K_O_RHO = (0.01, 0.4, 0.01, 4e-11)
K_P_RHO = (0.01, 0.4, 0.01, 1e-10)


def lqr_weights(p: VehicleParams, rho):
    """(A, B, Q, R, N) of eqs (10)-(13) for weights rho = (rho1, rho2, rho3, rho4)."""
    rho = jnp.asarray(rho, dtype=jnp.float64)
    A, B, _, Cx, Du, _ = active_plant(p)
    C, D = Cx[:3], Du[:3]
    Q1 = jnp.diag(rho[:3])
    R1 = rho[3] * jnp.eye(2)
    sym = lambda M: 0.5 * (M + M.T)  # noqa: E731  (exactly symmetric for the oracles)
    return A, B, sym(C.T @ Q1 @ C), sym(D.T @ Q1 @ D + R1), C.T @ Q1 @ D


def design_gain(p: VehicleParams, rho, forward_mode: bool = False) -> jnp.ndarray:
    """K (2 x 34) for u = -K x; differentiable in rho and in every vehicle parameter.

    ``forward_mode=True`` uses the Riccati JVP rule (for ``jax.jacfwd``/``jax.jvp``)
    instead of its VJP (``jax.grad``/``jax.jacrev``)."""
    return lqr_gain(*lqr_weights(p, rho), forward_mode=forward_mode)


design_gain_jit = jax.jit(design_gain)
@jax.jit
def _design_jit(p, rho):
    A, B, Q, R, N = lqr_weights(p, rho)
    X = care(A, B, Q, R, N)  # one Riccati solve for both K and the diagnostics
    return jnp.linalg.solve(R, B.T @ X + N.T), (A, B, Q, R, N), X


def design_gain_checked(p: VehicleParams, rho, tol: float = 1e-8):
    """K plus Riccati diagnostics; raises RiccatiError if the solve is not trustworthy."""
    K, (A, B, Q, R, N), X = _design_jit(p, jnp.asarray(rho, dtype=jnp.float64))
    d = check_riccati(A, B, Q, R, N, X, tol=tol)
    return K, d


def closed_loop_eigenvalues(p: VehicleParams, K) -> np.ndarray:
    A, B, *_ = active_plant(p)
    return np.linalg.eigvals(np.asarray(A - B @ K))


def run_lqr_case(track, p: VehicleParams, engine: str = "auto", rho=None, eta: float = 0.35,
                 mu: float = 0.0, with_history: bool = False) -> dict:
    """One ideal-actuator LQR run, JSON-ready (paper units, energies in J)."""
    from .energy import energy_from_result
    from .ride import ride_indices, ride_report
    from .simulate import simulate

    rho = tuple(K_O_RHO if rho is None else rho)
    K, diag = design_gain_checked(p, rho)
    system = closed_loop_system(p, K)
    res = simulate(system, track, p, engine=engine)
    out = ride_report(ride_indices(res))
    e = energy_from_result(res, eta, mu)
    out["energy"] = {k: float(v) for k, v in e.items()}
    out["_result"] = res
    if with_history:
        from .energy import actuator_signals, energy_history
        U, zd = actuator_signals(res)
        out["_history"] = (np.asarray(res.t), np.asarray(energy_history(U, zd, res.dt, eta, mu)["W"]))
    out.update({
        "controller": "lqr", "engine": "foh" if engine == "auto" else engine, "speed_m_s": float(p.speed),
        "rho": {f"rho{i + 1}": float(r) for i, r in enumerate(rho)}, "eta": eta, "mu": mu,
        "closed_loop": {"max_real_part": float(np.max(diag["closed_loop_eigenvalues"].real)),
                        "riccati_residual": diag["residual"]},
    })
    return out
