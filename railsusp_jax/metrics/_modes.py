"""Modal analysis of the passive (or any) vehicle, of the LQR closed loop, and the linear critical speed.

Eigenvalues lambda of A (eq 9): frequency |lambda| / 2 pi (Hz), damping ratio
-Re(lambda) / |lambda|, and the dominant body, by the share of modal kinetic
energy (M_ii |v_i|^2 of the displacement part of the eigenvector) per body.

The closed loop (:func:`closed_loop_modes_report`) is the active vehicle with ideal actuators,
u = -K x (eqs 10-13, K designed at the speed analysed): A - B K, the same modal table.

The linear critical (hunting) speed is the lowest V at which the largest real
part crosses zero: a batched scan over speed brackets the first sign change and
repeated scans of the bracket refine it.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._programs import Program
from ..control import OutputWeights, ideal_closed_loop, lqr_design
from ..control._riccati import check_riccati
from ..control._lqr import lqr_weights
from ..model import DOF_BODY, DOF_NAMES, NQ, VehicleParams, active_plant, build_model


def _a_and_mass_fn(p: VehicleParams, *, active: bool):
    model = build_model(p)
    A, _, _ = model.state_space(active)
    return A, jnp.diag(model.M)


_a_and_mass = Program("a_and_mass", _a_and_mass_fn)


def _closed_a_and_mass_fn(p: VehicleParams, weights):
    plant = active_plant(p)
    sol = lqr_design(plant, weights)
    return ideal_closed_loop(plant, sol.K).A, jnp.diag(build_model(p).M), sol.S, lqr_weights(plant, weights)


_closed_a_and_mass = Program("closed_a_and_mass", _closed_a_and_mass_fn)


def eigen(p: VehicleParams, active: bool = False):
    A, mdiag = _a_and_mass(p, active=active)
    lam, vec = np.linalg.eig(np.asarray(A))
    return lam, vec, np.asarray(mdiag)


def modal_table(p: VehicleParams, active: bool = False) -> list[dict]:
    """One row per eigenvalue, sorted by frequency."""
    return _table(*eigen(p, active))


def _table(lam, vec, mdiag) -> list[dict]:
    rows = []
    bodies = sorted(set(DOF_BODY), key=DOF_BODY.index)
    for k in np.argsort(np.abs(lam)):
        v = vec[:NQ, k]
        e = mdiag * np.abs(v) ** 2
        share = {b: float(sum(e[i] for i in range(NQ) if DOF_BODY[i] == b)) for b in bodies}
        tot = sum(share.values()) or 1.0
        dom = max(share, key=share.get)
        mag = abs(lam[k])
        rows.append({
            "re": float(lam[k].real), "im": float(lam[k].imag),
            "frequency_hz": float(mag / (2 * np.pi)),
            "damped_frequency_hz": float(abs(lam[k].imag) / (2 * np.pi)),
            "damping_ratio": float(-lam[k].real / mag) if mag > 0 else 1.0,
            "dominant_body": dom, "dominant_share": share[dom] / tot,
            "dominant_dof": DOF_NAMES[int(np.argmax(e))],
        })
    return rows


def max_real_part(p: VehicleParams, speed: float | None = None, active: bool = False) -> float:
    if speed is not None:
        p = p.replace(speed=float(speed))
    lam, _, _ = eigen(p, active)
    return float(np.max(lam.real))


def _a_over_speeds_fn(p: VehicleParams, speeds, *, active: bool):
    return jax.vmap(lambda v: build_model(eqx.tree_at(lambda q: q.speed, p, v)).state_space(active)[0])(speeds)


_a_over_speeds = Program("a_over_speeds", _a_over_speeds_fn)


def _max_real_parts(p: VehicleParams, speeds, active: bool) -> np.ndarray:
    A = np.asarray(_a_over_speeds(p, np.asarray(speeds, dtype=float), active=active))
    return np.max(np.linalg.eigvals(A).real, axis=1)


def critical_speed(p: VehicleParams, v_min: float = 5.0, v_max: float = 500.0, n_scan: int = 100,
                   active: bool = False, xtol: float = 1e-9) -> float | None:
    """Lowest speed (m/s) in [v_min, v_max] where max Re(lambda) crosses 0; None if none.

    A batched scan (one compiled call for all speeds, eigenvalues in one LAPACK batch) brackets the
    first sign change; repeated 16-point scans of the bracket shrink it below ``xtol`` (each by 15x),
    and the root is the linear interpolation in the last bracket."""
    vs = np.linspace(v_min, v_max, n_scan)
    f = _max_real_parts(p, vs, active)
    k = np.flatnonzero((f[:-1] < 0) & (f[1:] >= 0))
    if k.size == 0:
        return None
    lo, hi, f_lo, f_hi = vs[k[0]], vs[k[0] + 1], f[k[0]], f[k[0] + 1]
    while hi - lo > xtol:
        v = np.linspace(lo, hi, 16)
        g = _max_real_parts(p, v, active)
        g[0], g[-1] = f_lo, f_hi
        j = int(np.flatnonzero((g[:-1] < 0) & (g[1:] >= 0))[0])
        lo, hi, f_lo, f_hi = v[j], v[j + 1], g[j], g[j + 1]
    return float(lo - f_lo * (hi - lo) / (f_hi - f_lo))


def modes_report(p: VehicleParams, speed: float | None = None) -> dict:
    if speed is not None:
        p = p.replace(speed=float(speed))
    rows = modal_table(p)
    vc = critical_speed(p)
    return {
        "speed_m_s": float(p.speed),
        "eigenvalues": [[r["re"], r["im"]] for r in rows],
        "modes": rows,
        "max_real_part": max(r["re"] for r in rows),
        "stable": max(r["re"] for r in rows) < 0,
        "critical_speed_m_s": vc,
        "critical_speed_search_m_s": [5.0, 500.0],
    }


def closed_loop_modes_report(p: VehicleParams, rho=None) -> dict:
    """Modes of the LQR closed loop with ideal actuators, A - B K (eqs 9-13; K designed at ``p.speed`` from the
    weights ``rho``: an :class:`~railsusp_jax.control.OutputWeights`, rho1..rho4 or None for K_o).

    Returns the keys of :func:`modes_report` (speed m/s, eigenvalues 1/s, the modal table, max real part
    1/s, stable) without the critical speed (the gain is redesigned at every speed: the closed loop has no
    one critical speed to scan for), plus ``controller`` "lqr", ``rho`` and the Riccati ``riccati_residual``.
    Raises :class:`~railsusp_jax.control.RiccatiError` for an untrustworthy Riccati solve."""
    w = OutputWeights.of(rho)
    A, mdiag, S, lw = _closed_a_and_mass(p, w)
    diag = check_riccati(*lw, S)
    lam, vec = np.linalg.eig(np.asarray(A))
    rows = _table(lam, vec, np.asarray(mdiag))
    top = max(r["re"] for r in rows)
    return {"speed_m_s": float(p.speed), "controller": "lqr", "rho": w.to_dict(),
            "eigenvalues": [[r["re"], r["im"]] for r in rows], "modes": rows, "max_real_part": top,
            "stable": top < 0, "riccati_residual": diag["residual"]}
