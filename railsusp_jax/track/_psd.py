"""Standard lateral alignment irregularity spectra (one-sided PSDs in spatial frequency).

All functions take the spatial angular frequency Omega (rad/m) and return the
one-sided PSD S(Omega) in m^2 / (rad/m), so that the variance over a band is the
integral of S dOmega over it.

- ERRI / ORE B176 ("German") alignment spectrum, low and high disturbance:
  S_a(Omega) = A_a Omega_c^2 / ((Omega^2 + Omega_r^2)(Omega^2 + Omega_c^2)),
  Omega_c = 0.8246 rad/m, Omega_r = 0.0206 rad/m, A_a = 2.119e-7 m rad (low),
  6.125e-7 m rad (high). Source: ORE B176 report RP1 (1989) as tabulated in
  W. Zhai, "Vehicle-Track Coupled Dynamics" (Springer 2020), ch. 2, and in
  Iwnicki (ed.), "Handbook of Railway Vehicle Dynamics", 2nd ed., ch. 11.
- US FRA alignment spectrum, track classes 1-6:
  S_a(Omega) = k A_a Omega_c^2 / (Omega^2 (Omega^2 + Omega_c^2)), k = 0.25,
  Omega_c = 0.8245 rad/m, A_a in cm^2 rad/m = 3.3634, 1.2107, 0.4128, 0.3027,
  0.0762, 0.0339 for classes 1..6 (result converted from cm^2 to m^2). Source:
  Garg & Dukkipati, "Dynamics of Railway Vehicle Systems" (Academic Press 1984),
  Table 9.1; Hamid & Yang, Transp. Res. Rec. 802 (1981).

The bundled tracks are scaled to a target RMS over a wavelength band, so only the
spectral *shape* inside the band matters for them; the level constants matter for
``railsusp spectral`` without ``--rms``.
"""

from __future__ import annotations

import numpy as np

GERMAN_OMEGA_C = 0.8246
GERMAN_OMEGA_R = 0.0206
GERMAN_A = {"low": 2.119e-7, "high": 6.125e-7}
FRA_OMEGA_C = 0.8245
FRA_K = 0.25
FRA_A_CM2 = {1: 3.3634, 2: 1.2107, 3: 0.4128, 4: 0.3027, 5: 0.0762, 6: 0.0339}


def german(omega, level: str = "low"):
    """ERRI/ORE B176 'German' alignment PSD, m^2/(rad/m)."""
    if level not in GERMAN_A:
        raise ValueError(f"German spectrum level must be 'low' or 'high', got {level!r}")
    om = np.asarray(omega, dtype=float)
    oc, orr = GERMAN_OMEGA_C, GERMAN_OMEGA_R
    return GERMAN_A[level] * oc**2 / ((om**2 + orr**2) * (om**2 + oc**2))


def fra(omega, track_class: int):
    """US FRA alignment PSD for track class 1..6, m^2/(rad/m)."""
    if track_class not in FRA_A_CM2:
        raise ValueError(f"FRA track class must be 1..6, got {track_class!r}")
    om = np.asarray(omega, dtype=float)
    oc = FRA_OMEGA_C
    with np.errstate(divide="ignore"):
        s_cm2 = FRA_K * FRA_A_CM2[track_class] * oc**2 / (om**2 * (om**2 + oc**2))
    return s_cm2 * 1e-4


def get_psd(name: str):
    """'german-low', 'german-high', 'fra-1'..'fra-6' -> callable S(Omega)."""
    name = name.lower()
    if name in ("german-low", "german-high"):
        level = name.split("-")[1]
        return lambda om: german(om, level)
    if name.startswith("fra-"):
        try:
            cls = int(name[4:])
        except ValueError:
            cls = -1
        if cls in FRA_A_CM2:
            return lambda om: fra(om, cls)
    raise ValueError(f"unknown spectrum {name!r}; expected german-low, german-high or fra-1 .. fra-6")


PSD_NAMES = ("german-low", "german-high") + tuple(f"fra-{k}" for k in range(1, 7))
