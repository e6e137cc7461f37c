"""The bundled stand-in tracks: their calibration to the paper's published responses, a figure of
each track and its PSD against the ERRI B176 spectrum."""

import numpy as np

import railsusp_jax as rs
from railsusp_jax.metrics import track_spatial_psd
from railsusp_jax.studies import (PAPER_TARGETS, md_table, save_figure, save_json, stand_in_responses,
                                  write_csv)
from railsusp_jax.track import BUNDLED, german, spectral_shape, synthesis_kwargs_from_provenance

NAME = "tracks"
TITLE = "Stand-in tracks - calibration to Tables I-II, irregularity and PSD against ERRI B176"


def _expected_psd(kw, om):
    """The family's PSD scaled to the track's RMS (envelope and fade-in averaged out)."""
    lmin, lmax = kw["band_m"]
    grid = np.linspace(2 * np.pi / lmax, 2 * np.pi / lmin, 20000)
    S = lambda o: german(o, "low") * spectral_shape(o, kw["highpass_m"], kw["highpass_order"], kw["tilt"])  # noqa: E731
    scale = (1e-3 * kw["rms_mm"]) ** 2 / np.trapezoid(S(grid), grid)
    inb = (om >= 2 * np.pi / lmax) & (om <= 2 * np.pi / lmin)
    return np.where(inb, scale * S(om), np.nan)


def run(out_dir, quick=False, progress=print):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = rs.VehicleParams()
    fit_rows, data = [], {}
    fig, axes = plt.subplots(2, 3, figsize=(17, 8.5))
    fig.subplots_adjust(hspace=0.35, wspace=0.28)
    for k, name in enumerate(BUNDLED):
        progress(f"{name}: passive and K_o responses")
        t = rs.bundled_track(name)
        kw = synthesis_kwargs_from_provenance(t.provenance)
        tg = PAPER_TARGETS[name]
        r = stand_in_responses(t, p)
        data[name] = {"generator": {k_: v for k_, v in kw.items()}, "responses": r,
                      "target": {"passive_yca": tg.passive_yca, "eta_at_W0": tg.eta_at_W0, "max_mm": tg.max_mm,
                                 "rms_mm": tg.rms_mm, "paper_implied_A_plus": tg.A_plus,
                                 "paper_implied_A_minus": tg.A_minus}}
        fit_rows.append([name, kw["seed"], kw["highpass_m"], kw["tilt"], kw["rms_mm"], r["max_mm"], tg.max_mm,
                         1e3 * r["passive_yca"], 1e3 * tg.passive_yca, 100 * r["eta_at_W0"], 100 * tg.eta_at_W0])
        s = np.asarray(t.distance) / 1e3
        y = np.asarray(t.lateral)
        ax = axes[0, k]
        ax.plot(s, 1e3 * y, lw=0.4, color="C0")
        ax.set_xlabel("distance (km)")
        ax.set_ylabel("lateral irregularity (mm)")
        ax.set_title(f"{name}: RMS {r['rms_mm']:.2f} mm, max {r['max_mm']:.1f} mm (paper {tg.max_mm:g})", fontsize=9)
        ax.grid(alpha=0.3)
        om, S = track_spatial_psd(t, nperseg=int(512 / t.spacing))  # 512 m Hann segments
        om, S = om[1:], S[1:]
        ax = axes[1, k]
        ax.loglog(om, S, color="C0", lw=0.8, label="stand-in (Welch estimate)")
        ax.loglog(om, german(om, "low"), "k--", lw=1, label="ERRI B176 German low")
        ax.loglog(om, german(om, "high"), "k:", lw=1, label="ERRI B176 German high")
        ax.loglog(om, _expected_psd(kw, om), color="C3", lw=1.2,
                  label=f"fitted family (corner {kw['highpass_m']:.0f} m, tilt {kw['tilt']:+.2f})")
        ax.set_xlim(2 * np.pi / 600, 2 * np.pi / 2)
        ax.set_ylim(1e-10, 1e-4)
        ax.set_xlabel("spatial frequency Omega (rad/m)")
        ax.set_ylabel("one-sided PSD (m$^2$/(rad/m))")
        ax.grid(alpha=0.3, which="both")
        sec = ax.secondary_xaxis("top", functions=(lambda o: 2 * np.pi / np.maximum(o, 1e-9),
                                                   lambda lam: 2 * np.pi / np.maximum(lam, 1e-9)))
        sec.set_xlabel("wavelength (m)")
        ax.legend(fontsize=7, loc="lower left")
    fig.suptitle("Bundled stand-in tracks (synthetic, calibrated to the paper's Tables I-II): irregularity and PSD")
    save_figure(fig, out_dir / "tracks.png")
    plt.close(fig)
    h_fit = ["track", "seed", "highpass corner (m)", "tilt", "RMS (mm)", "max (mm)", "paper max", "passive y_ca",
             "paper (Table I)", "eta at W=0 (%)", "paper (Table II)"]
    write_csv(out_dir / "calibration.csv", h_fit, fit_rows)
    save_json(out_dir / "tracks.json", data)
    md = ("The measured Paddington-Bristol sections are not public. Each bundled stand-in is a seeded Gaussian "
          "realisation of the ERRI B176 German-low alignment spectrum times a Butterworth high-pass (order 2, "
          "corner fitted) and a power-law tilt about 20 m (fitted), wavelengths 3-1000 m, scaled to Table I's RMS; "
          "section 2's last 1.5 km carry 3x the level of the rest. The two shape parameters are fitted "
          "(Gauss-Newton, forward-mode Jacobian through synthesis, Riccati solve and simulation) to the passive "
          "y_ca of Table I and the eta at which W = 0 (mu = 10 %) of Table II, i.e. to the ratio A+/A- of the "
          "K_o design's works; among seeds 0-15 the realisation whose maximum is closest to Table I's is kept "
          "(`python -m railsusp_jax.studies._standins`; every file's header records the arguments, targets and residuals, and a "
          "test regenerates each file bit for bit). Responses below are simulated from the files.\n\n"
          + md_table(h_fit, fit_rows)
          + "\n\nNot fitted: the mechanical works A+, A- of K_o themselves. The eta at W = 0 depends on A+/A- "
            "alone, which the fit matches; the works are compared with those Table II's rows imply in the "
            "Table II section (they come out below the paper's, so absolute energies in Tables II-IV and Fig 8 "
            "are smaller than the paper's at equal ratios).\n\nThe maxima of the rough sections stay below Table I's (a stationary Gaussian realisation at this "
            "RMS and spectrum has a crest factor of 3-4; measured maxima come from local defects). Fitting "
            "section 2's rough level to its 13.4 mm maximum fails: with ride and eta matched, the maximum "
            "reaches 10.7 mm even at 10x over the last 1 km.\n\n![tracks](tracks/tracks.png)")
    return {"markdown": md, "data": data,
            "summary": {"eta_at_W0": {n: data[n]["responses"]["eta_at_W0"] for n in data},
                        "passive_yca": {n: data[n]["responses"]["passive_yca"] for n in data}}}
