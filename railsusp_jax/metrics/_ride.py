"""Ride indices and suspension deflections: RMS / maxima over the run of the sampled outputs.

Conventions (docs/conventions.md): y_c1,2 = y_c +- l psi_c (lateral accelerations at
the body CG height above the front/rear bogie centres); y_ca is the arithmetic mean
of RMS(y_c), RMS(y_c1), RMS(y_c2) (Tables I, III). Everything is SI (m/s^2, rad/s^2,
m) inside; :meth:`RideIndices.paper_units` converts to mm/s^2 and mrad/s^2.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ..model._params import value_repr
from ..simulate import Simulation

RIDE_KEYS = ("yc", "yc1", "yc2", "yca", "psic", "thetac")
RIDE_UNITS = {"yc": "mm/s^2", "yc1": "mm/s^2", "yc2": "mm/s^2", "yca": "mm/s^2", "psic": "mrad/s^2",
              "thetac": "mrad/s^2"}


def _bcast(mask, x):
    return mask.reshape(mask.shape + (1,) * (x.ndim - 1))


def rms(x: jnp.ndarray, mask=None) -> jnp.ndarray:
    """RMS over samples (axis 0 and any others); ``mask`` selects the valid samples."""
    if mask is None:
        return jnp.sqrt(jnp.mean(x**2))
    m = _bcast(mask, x).astype(x.dtype)
    return jnp.sqrt(jnp.sum(m * x**2) / (jnp.sum(mask) * (x.size / x.shape[0])))


def absmax(x: jnp.ndarray, mask=None) -> jnp.ndarray:
    if mask is None:
        return jnp.max(jnp.abs(x))
    return jnp.max(jnp.where(_bcast(mask, x), jnp.abs(x), 0.0))


def ks_max(x: jnp.ndarray, scale, rho: float = 500.0, mask=None) -> jnp.ndarray:
    """Kreisselmeier-Steinhauser aggregate of max |x|: a smooth upper bound of the peak.

    With s = |x| / scale, KS = max s + ln(sum exp(rho (s - max s))) / rho, returned times ``scale``:
    max|x| <= KS <= max|x| (1 + ln(n) / (rho max s)) for n samples, so a constraint KS <= limit is
    conservative by at most scale ln(n) / rho (n = 80,000 samples, rho = 500: 2.3 % of ``scale``;
    typically far less, ln(number of samples near the peak) / rho). Its gradient blends the samples
    within ~1/rho of the peak, so the constraint stays smooth where the arg-max jumps."""
    s = jnp.abs(x) / scale
    if mask is not None:
        s = jnp.where(_bcast(mask, s), s, 0.0)
    m = jax.lax.stop_gradient(jnp.max(s))
    return (m + jnp.log(jnp.sum(jnp.exp(rho * (s - m)))) / rho) * scale


class RideIndices(eqx.Module):
    """RMS body accelerations over the run, SI: yc, yc1, yc2, yca (m/s^2), psic, thetac (rad/s^2)."""

    yc: jnp.ndarray
    yc1: jnp.ndarray
    yc2: jnp.ndarray
    yca: jnp.ndarray
    psic: jnp.ndarray
    thetac: jnp.ndarray

    def paper_units(self) -> dict[str, float]:
        """mm/s^2 and mrad/s^2 (host floats), keyed like the CLI's ``"ride"``."""
        return {k: float(getattr(self, k)) * 1e3 for k in RIDE_KEYS}

    def __repr__(self):
        return value_repr(self)


class Deflections(eqx.Module):
    """Maximum secondary (actuator stroke) and primary lateral deflections over the run (m)."""

    secondary_max: jnp.ndarray
    primary_max: jnp.ndarray

    def paper_units(self) -> dict[str, float]:
        return {"secondary_max_mm": float(self.secondary_max) * 1e3, "primary_max_mm": float(self.primary_max) * 1e3}

    def __repr__(self):
        return value_repr(self)


def ride(sim: Simulation) -> RideIndices:
    """Ride indices of Tables I and III (differentiable), SI: m/s^2 (yc, yc1, yc2, yca) and rad/s^2 (psic,
    thetac); the tables, ``optimize``'s objective and the CLI's JSON use mm/s^2 and mrad/s^2
    (:meth:`RideIndices.paper_units`).

    Arguments:
        sim: a :class:`~railsusp_jax.simulate.Simulation`.

    Returns:
        :class:`RideIndices` in m/s^2 and rad/s^2."""
    m = sim.mask
    yc, yc1, yc2 = rms(sim["yc_dd"], m), rms(sim["yc1_dd"], m), rms(sim["yc2_dd"], m)
    return RideIndices(yc=yc, yc1=yc1, yc2=yc2, yca=(yc + yc1 + yc2) / 3.0, psic=rms(sim["psic_dd"], m),
                       thetac=rms(sim["thetac_dd"], m))


def deflections(sim: Simulation) -> Deflections:
    """Maximum |z_i| (secondary) and primary lateral deflection (differentiable almost everywhere)."""
    m = sim.mask
    return Deflections(secondary_max=absmax(jnp.stack([sim["z1"], sim["z2"]], axis=1), m),
                       primary_max=absmax(jnp.stack([sim[f"primary{i}"] for i in range(1, 5)], axis=1), m))


def ride_indices(sim: Simulation) -> dict[str, jnp.ndarray]:
    """Ride indices and maximum deflections as one flat table (SI), for batched summaries."""
    r, d = ride(sim), deflections(sim)
    return {**{k: getattr(r, k) for k in RIDE_KEYS}, "secondary_max": d.secondary_max, "primary_max": d.primary_max}


def ride_report(ind) -> dict:
    """JSON-ready ``"ride"``, ``"ride_units"``, ``"deflection"`` in the paper's units."""
    return {
        "ride": {k: float(ind[k]) * 1e3 for k in RIDE_KEYS},
        "ride_units": dict(RIDE_UNITS),
        "deflection": {"secondary_max_mm": float(ind["secondary_max"]) * 1e3,
                       "primary_max_mm": float(ind["primary_max"]) * 1e3},
    }
