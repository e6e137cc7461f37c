"""Storage level of the switching law (eq 18): switch instants and a JSON-ready history."""

from __future__ import annotations

import numpy as np


def switch_times(t: np.ndarray, lam: np.ndarray, level: float = 0.5) -> list[float]:
    """Times where lambda_s crosses ``level`` (either direction), by linear interpolation."""
    t, lam = np.asarray(t), np.asarray(lam) - level
    k = np.nonzero(np.sign(lam[1:]) != np.sign(lam[:-1]))[0]
    return [float(t[i] + (t[i + 1] - t[i]) * (-lam[i]) / (lam[i + 1] - lam[i])) for i in k if lam[i + 1] != lam[i]]


def _decimate(t, y, max_points=2000):
    k = max(1, int(np.ceil(len(t) / max_points)))
    idx = np.unique(np.concatenate([np.arange(0, len(t), k), [len(t) - 1]]))
    return np.asarray(t)[idx], np.asarray(y)[idx]


def storage_report(t, W, lam=None, E_th=None) -> dict:
    """JSON-ready storage history: samples (decimated to <= 2000), switch times, rates."""
    t, W = np.asarray(t), np.asarray(W)
    ts, Ws = _decimate(t, W)
    out = {"storage_J": Ws.tolist(), "storage_t_s": ts.tolist(), "final_storage_J": float(W[-1]),
           "max_storage_J": float(W.max()), "min_storage_J": float(W.min())}
    if lam is not None:
        st = switch_times(t, lam)
        minutes = (t[-1] - t[0]) / 60.0
        out.update({"switch_times_s": st, "switches": len(st), "switches_per_minute": len(st) / minutes,
                    "time_on_K_p_fraction": float(np.mean(np.asarray(lam) > 0.5))})
    if E_th is not None:
        out["max_rise_above_threshold_J"] = float(W.max() - E_th)
    return out
