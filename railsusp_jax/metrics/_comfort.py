"""Ride comfort indices beside the plain RMS: EN 12299 / ISO 2631-1 W_d and Sperling W_z.

W_d (lateral, EN 12299:2009 Annex A = ISO 2631-1:1997 Table 3/Annex A), the product of
- band limiting high-pass  H_h = s^2 / (s^2 + w1 s / Q1 + w1^2),  f1 = 0.4 Hz, Q1 = 1/sqrt(2)
- band limiting low-pass   H_l = w2^2 / (s^2 + w2 s / Q1 + w2^2), f2 = 100 Hz
- a-v transition           H_t = (1 + s / w3) / (1 + s / (Q4 w4) + s^2 / w4^2), f3 = f4 = 2.0 Hz, Q4 = 0.63
(w = 2 pi f; W_d has no upward step). It is applied exactly in the frequency domain
(FFT of the whole record, multiplication by W_d(j 2 pi f), inverse FFT), so there is
no bilinear-transform warping near the band limits.

EN 12299 continuous comfort: CC_y(t) = RMS of the W_d-weighted lateral acceleration
over the preceding 5 s (m/s^2); the mean comfort (standard method) uses the 95th
percentile a_YP95 of the 5 s RMS values; its lateral contribution is N_y = 6 a_YP95.

Sperling ride index (lateral), from Sperling (1941) as given in Garg & Dukkipati,
"Dynamics of Railway Vehicle Systems" (1984) and Iwnicki (ed.), "Handbook of Railway
Vehicle Dynamics": per frequency component of peak amplitude b (cm/s^2) at f (Hz),
W_z,i = 0.896 (b^3 F(f) / f)^(1/10), F(f) = 0.8 f^2 (0.5-5.4 Hz), 650 / f^2 (5.4-26 Hz),
1 above 26 Hz (lateral; below 0.5 Hz taken as at 0.5 Hz); W_z = (sum W_z,i^10)^(1/10).
Components are the FFT bins of the record (b = 2 |Y_k| / N).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from .._programs import Program

WD_F1, WD_F2, WD_F3, WD_F4, WD_Q1, WD_Q4 = 0.4, 100.0, 2.0, 2.0, 1.0 / np.sqrt(2.0), 0.63


def wd(f):
    """Complex W_d(j 2 pi f) (jnp, differentiable); |W_d(1 Hz)| ~ 1.011."""
    s = 2j * jnp.pi * jnp.asarray(f, dtype=jnp.complex128)
    w1, w2, w3, w4 = (2 * jnp.pi * x for x in (WD_F1, WD_F2, WD_F3, WD_F4))
    hh = s**2 / (s**2 + w1 * s / WD_Q1 + w1**2)
    hl = w2**2 / (s**2 + w2 * s / WD_Q1 + w2**2)
    ht = (1 + s / w3) / (1 + s / (WD_Q4 * w4) + s**2 / w4**2)
    return hh * hl * ht


def wd_weighted(y, dt):
    """W_d-weighted signal: exact frequency-domain weighting of a real record (axis 0)."""
    n = y.shape[0]
    f = jnp.fft.rfftfreq(n, d=dt)
    Y = jnp.fft.rfft(y, axis=0)
    Wf = wd(f)
    return jnp.fft.irfft(Y * (Wf if y.ndim == 1 else Wf[:, None]), n=n, axis=0)


def continuous_comfort(y, dt, window_s: float = 5.0):
    """CC_y(t): RMS of the W_d-weighted acceleration over consecutive 5 s windows (m/s^2)."""
    return _windowed_rms(np.asarray(wd_weighted(jnp.asarray(y), dt)), dt, window_s)


def _windowed_rms(aw, dt, window_s: float = 5.0):
    m = int(round(window_s / float(dt)))
    k = aw.size // m
    if k == 0:
        return np.array([float(np.sqrt(np.mean(aw**2)))])
    return np.sqrt(np.mean(aw[: k * m].reshape(k, m) ** 2, axis=1))


def sperling_factor_lateral(f):
    f = jnp.maximum(jnp.asarray(f), 0.5)
    return jnp.where(f < 5.4, 0.8 * f**2, jnp.where(f < 26.0, 650.0 / f**2, 1.0))


def sperling_from_amplitudes(b_cm, f):
    """W_z from peak amplitudes b (cm/s^2) at frequencies f (Hz), lateral weighting."""
    f = jnp.asarray(f)
    ok = f > 0
    fz = jnp.where(ok, f, 1.0)
    wz10 = jnp.where(ok, 0.896**10 * b_cm**3 * sperling_factor_lateral(fz) / fz, 0.0)
    return jnp.sum(wz10) ** 0.1


def sperling(y, dt):
    """Sperling W_z (lateral) of an acceleration record y (m/s^2)."""
    n = y.shape[0]
    Y = jnp.fft.rfft(y)
    b = 2.0 * jnp.abs(Y) / n * 100.0  # peak amplitude, cm/s^2
    return sperling_from_amplitudes(b, jnp.fft.rfftfreq(n, d=dt))


def sperling_from_psd(f, S):
    """W_z from a one-sided acceleration PSD S(f) ((m/s^2)^2/Hz) on a uniform grid f (Hz)."""
    df = f[1] - f[0]
    b = jnp.sqrt(2.0 * S * df) * 100.0
    return sperling_from_amplitudes(b, f)


def _weighted_and_sperling_fn(Y, dt):
    return wd_weighted(Y, dt), jax.vmap(sperling, in_axes=(1, None))(Y, dt)


#: W_d-weighted columns of Y and their Sperling W_z: one compiled program
_weighted_and_sperling = Program("comfort", _weighted_and_sperling_fn)


def comfort_indices(res) -> dict:
    """JSON-ready comfort block for a Simulation (lateral: y_c, y_c1, y_c2)."""
    dt = float(res.dt)
    keys = (("yc", "yc_dd"), ("yc1", "yc1_dd"), ("yc2", "yc2_dd"))
    Y = res.valid(np.asarray(res.y)[:, [res.outputs.index(name) for _, name in keys]])
    aw, wz = (np.asarray(v) for v in _weighted_and_sperling(Y, dt))
    out = {}
    for j, (key, _) in enumerate(keys):
        cc = _windowed_rms(aw[:, j], dt)
        out[key] = {"wd_rms_m_s2": float(np.sqrt(np.mean(aw[:, j] ** 2))),
                    "cc_y_max_m_s2": float(np.max(cc)),
                    "a_yp95_m_s2": float(np.percentile(cc, 95)),
                    "N_y": 6.0 * float(np.percentile(cc, 95)),
                    "sperling_wz": float(wz[j])}
    out["standard"] = "EN 12299 / ISO 2631-1 W_d (exact, frequency domain); Sperling W_z lateral"
    return out
