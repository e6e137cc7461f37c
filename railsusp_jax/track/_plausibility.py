"""Plausibility rules of track data: one implementation for the loader, the synthesis, the ensembles'
track classes and (later) imports.

- sample spacing within :data:`SPACING_RANGE_M` (1 cm .. 5 m);
- lateral RMS within :data:`LATERAL_RMS_RANGE_MM` (1 micrometre .. 50 mm), and (in files) no single value
  beyond :data:`LATERAL_PEAK_MAX_MM` (half a metre).

A value outside is refused with the value found, the allowed range and the likely cause: a unit mix-up
(distances in mm or km, lateral values in micrometres or metres) where the value times or divided by
1000 is plausible. Messages start with ``where`` (a parameter name, or ``FILE:LINE``).
"""

from __future__ import annotations

import math

import numpy as np

SPACING_RANGE_M = (0.01, 5.0)
LATERAL_RMS_RANGE_MM = (1e-3, 50.0)
LATERAL_PEAK_MAX_MM = 500.0


def _within(v: float, rng) -> bool:
    return rng[0] <= v <= rng[1]


def spacing_problem(spacing_m: float, unit_note: str = "the distance_m column must hold metres") -> str | None:
    """What is implausible about a sample spacing (m), with the likely cause; None if it is plausible.
    ``unit_note`` says what must hold metres."""
    lo, hi = SPACING_RANGE_M
    if _within(spacing_m, SPACING_RANGE_M):
        return None
    allowed = f"allowed {lo:g} .. {hi:g} m"
    if spacing_m > hi or not math.isfinite(spacing_m):
        units = [u for u, f in (("millimetres", 1000), ("centimetres", 100)) if _within(spacing_m / f, SPACING_RANGE_M)]
        cause = f"that looks like {' or '.join(units)}" if units else "no track is sampled that coarsely"
        return f"sample spacing {spacing_m:g} m is above {hi:g} m ({allowed}): {cause}; {unit_note}"
    cause = ("that looks like kilometres" if _within(spacing_m * 1000, SPACING_RANGE_M)
             else "finer than any model needs")
    return f"sample spacing {spacing_m:g} m is below {lo:g} m ({allowed}): {cause}; {unit_note}"


def rms_problem(rms_mm: float, unit_note: str) -> str | None:
    """What is implausible about a lateral RMS (mm); ``unit_note`` says what must hold millimetres."""
    lo, hi = LATERAL_RMS_RANGE_MM
    if _within(rms_mm, LATERAL_RMS_RANGE_MM):
        return None
    allowed = f"allowed {lo:g} .. {hi:g} mm"
    if rms_mm > hi or not math.isfinite(rms_mm):
        cause = ("the values look 1000x too large: micrometres where millimetres are expected"
                 if _within(rms_mm / 1000, LATERAL_RMS_RANGE_MM) else "far too large for a lateral irregularity")
        return f"lateral RMS {rms_mm:.4g} mm is above {hi:g} mm ({allowed}): {cause}; {unit_note}"
    if rms_mm == 0:
        return f"lateral RMS 0 mm ({allowed}): every value is zero, a track without irregularity (nothing to simulate)"
    cause = ("the values look 1000x too small: metres where millimetres are expected"
             if _within(rms_mm * 1000, LATERAL_RMS_RANGE_MM) else "far too small for a lateral irregularity")
    return f"lateral RMS {rms_mm:.4g} mm is below {lo:g} mm ({allowed}): {cause}; {unit_note}"


def robust_rms(values) -> float:
    """RMS without overflow (values up to the largest float): max|v| * sqrt(mean((v / max|v|)^2))."""
    v = np.asarray(values, dtype=float)
    peak = float(np.max(np.abs(v))) if v.size else 0.0
    if peak == 0.0 or not math.isfinite(peak):
        return peak
    return peak * float(np.sqrt(np.mean((v / peak) ** 2)))


def require_spacing(spacing_m: float, where: str, unit_note: str = "spacing_m is in metres") -> None:
    problem = spacing_problem(float(spacing_m), unit_note)
    if problem is not None:
        raise ValueError(f"{where}: {problem}")


def require_rms(rms_mm: float, where: str, unit_note: str = "rms_mm is in millimetres") -> None:
    problem = rms_problem(float(rms_mm), unit_note)
    if problem is not None:
        raise ValueError(f"{where}: {problem}")


def peak_problem(peak_mm: float) -> str | None:
    """What is implausible about the largest |lateral| value (mm); None if it is plausible."""
    if peak_mm <= LATERAL_PEAK_MAX_MM:
        return None
    return (f"lateral value {peak_mm:.4g} mm is beyond +-{LATERAL_PEAK_MAX_MM:g} mm (no alignment error is half a "
            "metre): a spike or a corrupt value")
