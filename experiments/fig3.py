"""Fig 3: ride RMS and E+ / |E-| against the LQR weights (section1, eta = 35 %, mu = 0)."""

import jax.numpy as jnp
import numpy as np

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO
from railsusp_jax.metrics import eq14_from_works
from railsusp_jax.studies import bundled_padded, lqr_study, md_table, passive_study, save_figure, save_json, write_csv

NAME = "fig3"
TITLE = "Fig 3 - impact of rho1 = rho3, rho2 and rho4 on ride and energy (section1)"
ETA, MU = 0.35, 0.0
PAPER_CROSSOVER = {"rho1=rho3": "0.012", "rho2": "0.42", "rho4": "between 2e-11 and 4e-11"}


def _sweeps(quick):
    n = 5 if quick else 12
    return {
        "rho1=rho3": (np.linspace(0.005, 0.04, n), lambda v: (v, K_O_RHO[1], v, K_O_RHO[3]), "yc", "RMS y_c (mm/s$^2$)"),
        "rho2": (np.linspace(0.1, 1.0, n), lambda v: (K_O_RHO[0], v, K_O_RHO[2], K_O_RHO[3]), "psic",
                 r"RMS $\ddot\psi_c$ (mrad/s$^2$)"),
        "rho4": (np.geomspace(1e-11, 1e-10, n), lambda v: (K_O_RHO[0], K_O_RHO[1], K_O_RHO[2], v), "yca",
                 "RMS y_ca (mm/s$^2$)"),
    }


def _crossover(x, Ep, Em):
    d = np.asarray(Ep) + np.asarray(Em)  # E+ - |E-| = W
    for k in range(1, len(x)):
        if d[k - 1] * d[k] <= 0 and d[k - 1] != d[k]:
            return float(x[k - 1] + (x[k] - x[k - 1]) * (-d[k - 1]) / (d[k] - d[k - 1]))
    return None


def run(out_dir, quick=False, progress=print):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = rs.VehicleParams()
    track = bundled_padded("section1")
    pas = passive_study(p, track)
    data, rows = {}, []
    fig, axes = plt.subplots(1, 3, figsize=(18, 4.8))
    fig.subplots_adjust(wspace=0.55)
    for ax, (label, (xs, mk, idx, ylabel)) in zip(axes, _sweeps(quick).items()):
        progress(f"sweep {label} ({len(xs)} designs)")
        res = [lqr_study(p, track, jnp.asarray(mk(float(v)))) for v in xs]
        rms = np.array([float(r[idx]) * 1e3 for r in res])
        E = [eq14_from_works(r["A_plus"], r["A_minus"], ETA, MU) for r in res]
        Ep = np.array([float(e.E_plus) for e in E])
        Em = np.array([float(e.E_minus) for e in E])
        x0 = _crossover(xs, Ep, Em)
        data[label] = {"x": xs.tolist(), f"rms_{idx}": rms.tolist(), "E_plus": Ep.tolist(), "E_minus": Em.tolist(),
                       "crossover": x0, "passive_rms": float(pas[idx]) * 1e3}
        W = Ep + Em
        side = ("everywhere" if np.all(W <= 0) else "nowhere" if np.all(W > 0)
                else "below" if W[0] <= 0 else "above")
        data[label]["self_powered_side"] = side
        rows.append([label, "none in range" if x0 is None else f"{x0:.3g}", side, PAPER_CROSSOVER[label]])
        ax.plot(xs, rms, "b-o", ms=3, label="active RMS")
        ax.axhline(float(pas[idx]) * 1e3, color="b", ls="--", label="passive RMS")
        ax.set_xlabel(label if label != "rho4" else "rho4 (N$^{-2}$)")
        ax.set_ylabel(ylabel, color="b")
        if label == "rho4":
            ax.set_xscale("log")
        ax2 = ax.twinx()
        ax2.plot(xs, Ep, "r-s", ms=3, label="E+")
        ax2.plot(xs, -Em, "g-^", ms=3, label="|E-|")
        if x0 is not None:
            ax2.axvline(x0, color="k", ls=":", label=f"E+ = |E-| at {x0:.3g}")
        ax2.set_ylabel("energy (J)")
        h1, l1 = ax.get_legend_handles_labels()
        h2, l2 = ax2.get_legend_handles_labels()
        ax.legend(h1 + h2, l1 + l2, fontsize=7, loc="best")
        ax.set_title(f"sweep of {label}")
        write_csv(out_dir / f"sweep_{label.replace('=', '_')}.csv", ["x", f"rms_{idx}", "E_plus_J", "E_minus_J"],
                  [[float(a), float(b), float(c), float(d)] for a, b, c, d in zip(xs, rms, Ep, Em)])
    fig.suptitle("Fig 3 reproduction: section1 (synthetic stand-in), eta = 35 %, mu = 0; other weights at K_o")
    save_figure(fig, out_dir / "fig3.png")
    plt.close(fig)
    save_json(out_dir / "fig3.json", data)
    md = ("Crossover where E+ = |E-| (W = 0); the design is self-powered on the side where |E-| exceeds E+ "
          "(computed from the sweep: lighter ride weights or a heavier force weight ask for less force).\n\n"
          + md_table(["weight", "ours", "self-powered", "paper"], rows) + "\n\n![fig3](fig3/fig3.png)")
    return {"markdown": md, "data": data, "summary": {"crossover": {k: v["crossover"] for k, v in data.items()},
                                                 "self_powered_side": {k: v["self_powered_side"] for k, v in data.items()},
                                                 "paper_crossover": dict(PAPER_CROSSOVER)}}
