"""Exact gradients of ride RMS and energy w.r.t. LQR weights, eta, mu and speed.

``ride_and_energy(theta, p, track)`` is a pure function of the design dict
``theta = {"rho1".."rho4", "eta", "mu", "speed"}``: Riccati solve (implicit
derivative), FOH simulation, ride indices and eq (14) energies. ``jax.jacrev``
of it gives every derivative in one reverse pass per output.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from ..control import LQR, Passive, K_O_RHO, build_system
from ..metrics import energy, ride_indices
from ..model import VehicleParams
from ..simulate import simulate

OUTPUT_KEYS = ("yc", "yc1", "yc2", "yca", "psic", "thetac", "E_plus", "E_minus", "W")
PARAM_KEYS = ("rho1", "rho2", "rho3", "rho4", "eta", "mu", "speed")


def default_theta(rho=None, eta=0.35, mu=0.0, speed=50.0) -> dict:
    rho = K_O_RHO if rho is None else rho
    th = {f"rho{i + 1}": jnp.asarray(float(r)) for i, r in enumerate(rho)}
    th.update(eta=jnp.asarray(float(eta)), mu=jnp.asarray(float(mu)), speed=jnp.asarray(float(speed)))
    return th


def ride_and_energy(theta: dict, p: VehicleParams, track, smooth_width=None) -> dict:
    """Ride indices (SI) and E+, E-, W (J) as differentiable functions of theta."""
    p = p.replace(speed=theta["speed"])
    rho = jnp.stack([theta["rho1"], theta["rho2"], theta["rho3"], theta["rho4"]])
    system, _ = build_system(p, LQR(), rho)
    res = simulate(system, track)
    out = {k: v for k, v in ride_indices(res).items() if k in OUTPUT_KEYS + ("secondary_max", "primary_max")}
    e = energy(res, theta["eta"], theta["mu"], smooth_width)
    out.update(E_plus=e.E_plus, E_minus=e.E_minus, W=e.W)
    return out


def sensitivity(p: VehicleParams, track, rho=None, eta=0.35, mu=0.0, smooth_width=None) -> dict:
    """JSON-ready values and gradients: raw d out / d param and log-space d out / d log param."""
    theta = default_theta(rho, eta, mu, float(p.speed))
    f = jax.jit(lambda th: ride_and_energy(th, p, track, smooth_width))
    val = {k: v for k, v in f(theta).items() if k in OUTPUT_KEYS}
    jac = jax.jit(jax.jacrev(lambda th: {k: v for k, v in ride_and_energy(th, p, track, smooth_width).items()
                                         if k in OUTPUT_KEYS}))(theta)
    scale = {k: 1e3 if k in ("yc", "yc1", "yc2", "yca", "psic", "thetac") else 1.0 for k in OUTPUT_KEYS}
    grad = {o: {k: float(jac[o][k]) * scale[o] for k in PARAM_KEYS} for o in OUTPUT_KEYS}
    glog = {o: {k: grad[o][k] * float(theta[k]) for k in PARAM_KEYS} for o in OUTPUT_KEYS}
    return {
        "value": {o: float(val[o]) * scale[o] for o in OUTPUT_KEYS},
        "gradient": grad,
        "gradient_log": glog,
        "at": {k: float(v) for k, v in theta.items()},
        "units": {"ride": "mm/s^2 or mrad/s^2 per unit of the parameter", "energy": "J per unit",
                  "gradient_log": "d output / d ln(parameter)"},
    }
