"""Comfort indices (EN 12299, Sperling) and spectral vs time-domain ride on the bundled tracks."""

import jax
import jax.numpy as jnp
import numpy as np
import scipy.signal

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO, close_loop, lqr_design
from railsusp_jax.metrics import (comfort_indices, omega_grid, output_psd, ride_indices, spectral_ride,
                                  track_psd_time_from_track, wd)
from railsusp_jax.model import passive
from railsusp_jax.studies import bundled_padded, lqr_result, md_table, passive_result, save_figure, save_json, write_csv

NAME = "comfort_spectral"
TITLE = "Comfort (EN 12299 W_d, Sperling W_z) and frequency-domain ride prediction"
BAND = (3.0, 70.0)


_ride = jax.jit(spectral_ride)
_psd = jax.jit(lambda sysm, St, om: output_psd(sysm, St, om, "yc_dd"))
_active = jax.jit(lambda p, rho: close_loop(p, lqr_design(p, rho)))


def run(out_dir, quick=False, progress=print):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = rs.VehicleParams()
    systems = {"passive": passive(p), "active": _active(p, jnp.asarray(K_O_RHO))}
    om = omega_grid(p.speed, BAND, 1500 if quick else 4000)
    data, rows_sp, rows_cf = {}, [], []
    fig, axes = plt.subplots(1, 1 if quick else 3, figsize=(7, 4.8) if quick else (19, 4.8), squeeze=False)
    axes = axes[0]
    fig.subplots_adjust(wspace=0.55)
    names = ("section1",) if quick else ("section1", "section2", "section3")
    for ax, name in zip(axes, names):
        progress(name)
        tp = bundled_padded(name)
        t = rs.bundled_track(name)
        St = track_psd_time_from_track(t, om, p.speed, t.info()["rms_mm"], BAND)
        d = {}
        for label, res in (("passive", passive_result(p, tp)), ("active", lqr_result(p, tp, jnp.asarray(K_O_RHO)))):
            ri = ride_indices(res)
            sr = _ride(systems[label], St, om)
            cf = comfort_indices(res)
            d[label] = {"time_yca": float(ri["yca"]) * 1e3, "spectral_yca": float(sr["yca"]) * 1e3,
                        "time_psic": float(ri["psic"]) * 1e3, "spectral_psic": float(sr["psic"]) * 1e3,
                        "comfort": cf}
            rows_sp.append([name, label, d[label]["time_yca"], d[label]["spectral_yca"],
                            d[label]["spectral_yca"] / d[label]["time_yca"], d[label]["time_psic"],
                            d[label]["spectral_psic"]])
            rows_cf.append([name, label, cf["yc"]["wd_rms_m_s2"], cf["yc1"]["wd_rms_m_s2"], cf["yc"]["N_y"],
                            cf["yc1"]["N_y"], cf["yc"]["sperling_wz"], cf["yc1"]["sperling_wz"],
                            cf["yc2"]["sperling_wz"]])
            f, S = _psd(systems[label], St, om)
            ax.loglog(np.asarray(f), np.asarray(S), label=f"{label}: spectral", lw=1.5)
            y = np.asarray(res.valid(res["yc_dd"]))
            fw, Pw = scipy.signal.welch(y, fs=1 / float(res.dt), nperseg=2048)
            sel = (fw >= float(f[0])) & (fw <= float(f[-1]))
            ax.loglog(fw[sel], Pw[sel], ".", ms=2, label=f"{label}: time domain (Welch)")
        ax2 = ax.twinx()
        fgrid = np.asarray(om) / (2 * np.pi)
        ax2.semilogx(fgrid, np.abs(np.asarray(wd(fgrid))) ** 2, "k--", lw=0.8, label="|W_d|^2")
        ax2.set_ylabel("|W_d|$^2$ (EN 12299)")
        ax2.set_ylim(0, 1.2)
        ax.set_xlabel("frequency (Hz)")
        ax.set_ylabel("PSD of body lateral acceleration ((m/s$^2$)$^2$/Hz)")
        ax.set_title(f"{name} (synthetic stand-in)")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=6, loc="lower left")
        data[name] = d
    fig.suptitle("Body lateral acceleration PSD: passive vs active (K_o), spectral prediction vs simulation")
    save_figure(fig, out_dir / "psd_yc.png")
    plt.close(fig)
    hs = ["track", "vehicle", "y_ca time (mm/s^2)", "y_ca spectral", "ratio", "psi_c time (mrad/s^2)", "psi_c spectral"]
    hc = ["track", "vehicle", "W_d RMS y_c (m/s^2)", "W_d RMS y_c1", "N_y (y_c)", "N_y (y_c1)", "Sperling y_c",
          "Sperling y_c1", "Sperling y_c2"]
    write_csv(out_dir / "spectral_vs_time.csv", hs, rows_sp)
    write_csv(out_dir / "comfort.csv", hc, rows_cf)
    save_json(out_dir / "comfort_spectral.json", data)
    md = ("Spectral prediction from each track's Welch PSD (band 3-70 m, wheelset delays exact) against the "
          "time-domain run. The bundled tracks are short and section 2 is not stationary (rough last 1.5 km), "
          "so a few % of scatter is expected; on a long stationary track the agreement is within 0.5 % "
          "(tests/metrics/test_frequency.py).\n\n" + md_table(hs, rows_sp)
          + "\n\nComfort: W_d-weighted RMS, N_y = 6 a_YP95 (lateral part of EN 12299 N_MV, 5 s windows) and "
            "Sperling W_z (lateral). The paper reports plain RMS only.\n\n" + md_table(hc, rows_cf)
          + "\n\n![psd](comfort_spectral/psd_yc.png)")
    return {"markdown": md, "data": data}
