"""``railsusp simulate --out DIR``: the run's time histories and PSDs as CSV (docs/outputs.md).

``DIR/simulate.json`` is the command's JSON (with its ``inputs`` echo); ``DIR/time_histories.csv`` one
row per sample: time, distance, every output of the loop (ride accelerations, secondary strokes and
their rates, primary deflections, actuator forces; with the electromechanical actuator also the force
demand, armature voltage and current and motor speed; with switching the store and the blend), the
actuator's mechanical power U_i zdot_i and the storage level; ``DIR/psd.csv`` the one-sided Welch PSD
of each of these (Hann window, 1024-sample segments, half overlap). Column names end with the unit
(``yc_dd_m_s2``: m/s^2; ``yc_dd_psd_m2_s4_per_Hz``: (m/s^2)^2/Hz). The folder goes through
:mod:`railsusp_jax._outdir` (one run at a time, an earlier export refused unless ``--force``, which
replaces it only once the new one is written)."""

from __future__ import annotations

import numpy as np

from .._outdir import output_folder
from ..studies import save_json, write_csv

#: the files of ``simulate --out``
SIMULATE_FILES = ("simulate.json", "time_histories.csv", "psd.csv")

#: unit suffix of a time-history column and of its PSD, by output name (the loop's outputs are SI)
_SUFFIX = {"yc_dd": ("m_s2", "m2_s4_per_Hz"), "yc1_dd": ("m_s2", "m2_s4_per_Hz"), "yc2_dd": ("m_s2", "m2_s4_per_Hz"),
           "psic_dd": ("rad_s2", "rad2_s4_per_Hz"), "thetac_dd": ("rad_s2", "rad2_s4_per_Hz"),
           "z1": ("m", "m2_per_Hz"), "z2": ("m", "m2_per_Hz"), "zdot1": ("m_s", "m2_s2_per_Hz"),
           "zdot2": ("m_s", "m2_s2_per_Hz"), "U1": ("N", "N2_per_Hz"), "U2": ("N", "N2_per_Hz"),
           "f_demand1": ("N", "N2_per_Hz"), "f_demand2": ("N", "N2_per_Hz"), "v_a1": ("V", "V2_per_Hz"),
           "v_a2": ("V", "V2_per_Hz"), "i_a1": ("A", "A2_per_Hz"), "i_a2": ("A", "A2_per_Hz"),
           "motor_speed1": ("rad_s", "rad2_s2_per_Hz"), "motor_speed2": ("rad_s", "rad2_s2_per_Hz"),
           "storage_J": ("", "J2_per_Hz"), "lambda_s": ("", "per_Hz"), "mode_flag": ("", "per_Hz"),
           "guard_level": ("", "per_Hz"), "power1_W": ("", "W2_per_Hz"), "power2_W": ("", "W2_per_Hz"),
           "storage_level_J": ("", "J2_per_Hz")}
_SUFFIX.update({f"primary{i}": ("m", "m2_per_Hz") for i in range(1, 5)})
WELCH_SEGMENT = 1024


def _column(name: str) -> str:
    unit = _SUFFIX[name][0]
    return f"{name}_{unit}" if unit else name


def histories(res) -> dict:
    """name -> samples (SI) of a simulated case: its outputs, the actuator powers U_i zdot_i (W) and the
    storage level (J, E_ini + consumed energy) where the case has a gain."""
    sim = res.sim
    n = sim.n_valid
    y = np.asarray(sim.y)[:n]
    cols = {nm: y[:, i] for i, nm in enumerate(sim.outputs)}
    if "U1" in cols:
        for i in (1, 2):
            cols[f"power{i}_W"] = cols[f"U{i}"] * cols[f"zdot{i}"]
    if res.storage is not None and "storage_J" not in cols and len(res.storage[1]) == n:
        cols["storage_level_J"] = np.asarray(res.storage[1], dtype=float)
    return cols


def write_export(out_dir, res, obj: dict) -> None:
    """simulate.json, time_histories.csv and psd.csv of case ``res`` (its JSON ``obj``) into ``out_dir``."""
    from scipy.signal import welch

    cols = histories(res)
    dt = float(res.sim.dt)
    n = len(next(iter(cols.values())))
    t = dt * np.arange(n)
    names = list(cols)
    write_csv(out_dir / "time_histories.csv", ["t_s", "distance_m", *map(_column, names)],
              np.column_stack([t, t * res.speed, *(cols[k] for k in names)]).tolist())
    f, S = welch(np.stack([cols[k] for k in names]), fs=1.0 / dt, nperseg=min(WELCH_SEGMENT, n), axis=-1)
    write_csv(out_dir / "psd.csv", ["frequency_Hz", *(f"{k}_psd_{_SUFFIX[k][1]}" for k in names)],
              np.column_stack([f, *S]).tolist())
    save_json(out_dir / "simulate.json", obj)


def export(args, res, obj: dict) -> None:
    """Write ``--out`` (locked; an earlier export refused unless ``--force``)."""
    if res.sim is None:
        raise ValueError(f"--out: the track is run in chunks (too long to keep the run in memory): no time "
                         f"histories to write; crop the track (at most the samples of a single run)")
    with output_folder(args.out, entries=SIMULATE_FILES, what="simulation export", force=args.force,
                       finished="simulate.json") as where:
        write_export(where, res, obj)
