"""Section VI: scenarios A (switching), B (K_o), C (passive); Tables III-IV, Figs 8-9."""

import equinox as eqx
import jax.numpy as jnp
import numpy as np

import railsusp_jax as rs
from railsusp_jax.control import K_FRUGAL_RHO, K_O_RHO, SwitchingSettings, switching_system
from railsusp_jax.metrics import electrical_energy_history, energy_history, ride_indices, switch_times
from railsusp_jax.simulate import DiffraxSimulator, simulate
from railsusp_jax.studies import (bundled_padded, em_result, em_study, lqr_result, lqr_study, md_table, passive_result,
                                  save_figure, save_json, write_csv)

NAME = "section6"
TITLE = "Section VI - gain switching: Table III, Table IV, Fig 8, Fig 9 (mu = 15 %, E_ini = E_th = -50 J)"
KEYS = ("yc", "yc1", "yc2", "yca", "psic", "thetac")
PAPER_T3 = {"A": (16.0, 48.4, 52.7, 39.3, 5.3, 8.5, -49.9), "B": (10.5, 34.3, 38.4, 27.7, 3.9, 5.5, -14.3),
            "C": (26.7, 75.8, 73.3, 58.6, 7.7, 12.7, None)}
PAPER_T4 = {"section1": (40.1, 36.2, 28.1, 32.9, 31.2, 33.1, -49.9),
            "section2": (41.4, 38.9, 31.3, 36.2, 34.7, 36.8, -59.2),
            "section3": (28.3, 32.8, 25.2, 29.0, 29.0, 25.6, -77.5)}
MU = 0.15


@eqx.filter_jit
def _switching(sysm, track):
    """Scenario A: the eq (18) loop on diffrax (Tsit5, rtol 1e-8, atol 1e-10), from W = E_ini."""
    return simulate(sysm, track, simulator=DiffraxSimulator(rtol=1e-8, atol=1e-10))


def _storage_B(p, track, em, settings):
    """Scenario B storage: E_ini + the exact running energy of the K_o loop."""
    if em:
        res = em_result(p, rs.ActuatorParams(), track, jnp.asarray(K_O_RHO), substeps=4)
        W = res.valid(np.asarray(electrical_energy_history(res, MU)))
    else:
        res = lqr_result(p, track, jnp.asarray(K_O_RHO))
        W = res.valid(np.asarray(energy_history(res, settings.eta, MU)))
    return res, settings.E_ini + W


def _running_rms(y):
    y = np.asarray(y)
    return np.sqrt(np.cumsum(y**2) / np.arange(1, y.size + 1))


def run(out_dir, quick=False, progress=print):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    em = not quick
    label = "electromechanical actuator" if em else "ideal actuator, eq (14) eta = 35 % (quick mode)"
    p = rs.VehicleParams()
    settings = SwitchingSettings(mu=MU)
    data, t4_rows = {}, []
    series = {}
    names = ("section1",) if quick else ("section1", "section2", "section3", "stress")
    guard_rows = []
    for name in names:
        progress(f"{name}: scenario A (switching, {label})")
        t = rs.bundled_track(name)
        A = _switching(switching_system(p, settings=settings, electromechanical=em), t)
        progress(f"{name}: scenario A' (guarded)")
        Ag = _switching(switching_system(p, settings=settings, electromechanical=em, guarded=True), t)
        progress(f"{name}: scenarios B, C")
        tp = bundled_padded(name) if name in PAPER_T4 else t  # B and C share the compiled programs of Table I
        B, WB = _storage_B(p, tp, em, settings)
        C = passive_result(p, tp)
        rA, rB, rC, rG = (ride_indices(r) for r in (A, B, C, Ag))
        kp = (em_study(p, rs.ActuatorParams(), tp, jnp.asarray(K_FRUGAL_RHO), substeps=4) if em
              else lqr_study(p, tp, jnp.asarray(K_FRUGAL_RHO)))  # the frugal gain alone, for comparison
        WA = np.asarray(A["storage_J"])
        tt = np.asarray(A.t)
        st = switch_times(tt, np.asarray(A["lambda_s"]))
        def improvement(r, rC=rC):
            return {k: 100 * (1 - float(r[k] / rC[k])) for k in KEYS}  # % below the passive vehicle

        d = {s: {k: float(r[k]) * 1e3 for k in KEYS} for s, r in (("A", rA), ("B", rB), ("C", rC), ("A'", rG))}
        WG = np.asarray(Ag["storage_J"])
        d["guarded"] = {"final_storage_J": float(WG[-1]), "max_rise_J": float(WG.max()) - settings.E_th,
                        "active_share": float(np.mean(np.asarray(Ag["guard_level"]) > 0.5)),
                        "improvement_percent": improvement(rG),
                        "ride_between_B_and_C": all(float(rB[k]) <= float(rG[k]) <= float(rC[k]) for k in KEYS)}
        d.update({"final_storage_A_J": float(WA[-1]), "final_storage_B_J": float(WB[-1]),
                  "max_storage_A_J": float(WA.max()), "max_storage_B_J": float(WB.max()),
                  "switches_A": len(st), "switches_per_minute_A": len(st) / (tt[-1] / 60.0),
                  "frugal_share_A": float(np.mean(np.asarray(A["lambda_s"]) > 0.5)),
                  "frugal_only_improvement_percent": improvement(kp),
                  "improvement_A_percent": improvement(rA)})
        g = d["guarded"]
        guard_rows.append([name, d["improvement_A_percent"]["yca"], g["improvement_percent"]["yca"],
                           d["max_storage_A_J"] - settings.E_th, g["max_rise_J"], d["final_storage_A_J"],
                           g["final_storage_J"], 100 * g["active_share"], "yes" if g["ride_between_B_and_C"] else "NO"])
        data[name] = d
        imp = d["improvement_A_percent"]
        pp = PAPER_T4.get(name, ("-",) * 7)
        row = [name]
        for k, pv in zip(KEYS, pp[:6]):
            row += [imp[k], pv]
        t4_rows.append(row + [d["final_storage_A_J"], pp[6], d["max_storage_A_J"] + 50.0, 100 * d["frugal_share_A"],
                              d["frugal_only_improvement_percent"]["yca"]])
        if name == "section1":
            series = {"t": tt, "WA": WA, "WB": WB, "WG": WG, "tG": np.asarray(Ag.t), "lam": np.asarray(A["lambda_s"]),
                      "ts": [tt, B.valid(np.asarray(B.t)), C.valid(np.asarray(C.t))],
                      "yc": [r.valid(np.asarray(r["yc_dd"])) for r in (A, B, C)],
                      "psic": [r.valid(np.asarray(r["psic_dd"])) for r in (A, B, C)]}
    # Table III (section1)
    s1 = data["section1"]
    t3_rows = []
    for sc in ("A", "B", "C"):
        pp = PAPER_T3[sc]
        row = [sc]
        for k, pv in zip(KEYS, pp[:6]):
            row += [s1[sc][k], pv]
        fin = {"A": s1["final_storage_A_J"], "B": s1["final_storage_B_J"], "C": None}[sc]
        row += ["-" if fin is None else fin, "-" if pp[6] is None else pp[6]]
        t3_rows.append(row)
    h3 = ["scenario"] + sum([[k, "paper"] for k in KEYS], []) + ["final storage (J)", "paper"]
    h4 = ["track"] + sum([[f"{k} %", "paper"] for k in KEYS], []) + ["final storage A (J)", "paper",
                                                                     "max rise above E_th (J)", "A's time on K_p (%)",
                                                                     "K_p alone: yca %"]
    write_csv(out_dir / "table3.csv", h3, t3_rows)
    write_csv(out_dir / "table4.csv", h4, t4_rows)
    save_json(out_dir / "section6.json", data)
    # Fig 8
    tt = series["t"]
    fig, ax = plt.subplots(figsize=(7, 4.2))
    ax.plot(tt, series["WA"], "r-", label="A: switching K_o / K_p")
    ax.plot(series["ts"][1], series["WB"], "b-", label="B: K_o only")
    ax.plot(series["tG"], series["WG"], "-", color="C2", label=f"A': guarded (ceiling E_th + {settings.guard_margin_J:g} J)")
    ax.axhline(settings.E_th + settings.guard_margin_J, color="C2", ls=":", lw=0.8)
    ax.axhline(-50.0, color="k", ls="--", lw=0.8, label="E_ini = E_th = -50 J")
    ax2 = ax.twinx()
    ax2.plot(tt, series["lam"], color="grey", lw=0.6, alpha=0.6)
    ax2.set_ylabel("lambda_s (0: K_o, 1: K_p)", color="grey")
    ax2.set_ylim(-0.05, 3)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("storage level W (J)  (negative = energy in store)")
    ax.set_title(f"Fig 8 reproduction: section1 (synthetic stand-in), {label}; A' = guarded law", fontsize=9)
    ax.legend(fontsize=8, loc="upper left")
    save_figure(fig, out_dir / "fig8.png")
    plt.close(fig)
    # Fig 9
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.2))
    for ax, key, unit, lab in ((axes[0], "yc", "mm/s$^2$", "(a) lateral acceleration y_c"),
                               (axes[1], "psic", "mrad/s$^2$", r"(b) yaw acceleration $\ddot\psi_c$")):
        for yv, tv, sc, c in zip(series[key], series["ts"], ("A", "B", "C"), ("r", "b", "k")):
            ax.plot(tv, 1e3 * _running_rms(yv), c, label=f"{sc}")
        ax.set_xlabel("time (s)")
        ax.set_ylabel(f"running RMS ({unit})")
        ax.set_title(lab)
        ax.legend(["A: switching", "B: K_o", "C: passive"], fontsize=8)
    fig.suptitle(f"Fig 9 reproduction: section1 (synthetic stand-in), {label}")
    save_figure(fig, out_dir / "fig9.png")
    plt.close(fig)
    WB_on_A = np.interp(tt, series["ts"][1], series["WB"])
    write_csv(out_dir / "fig8_section1.csv", ["t_s", "W_A_J", "W_B_J", "lambda_s"],
              [[float(a), float(b), float(c), float(d)] for a, b, c, d in
               zip(tt[::10], series["WA"][::10], WB_on_A[::10], series["lam"][::10])])
    md = (f"Actuator: {label}; mu = 15 %, E_ini = E_th = -50 J, hysteresis 1 J, ramp 0.5 s.\n\n"
          "**Table III** (section1; RMS in mm/s^2 and mrad/s^2):\n\n" + md_table(h3, t3_rows)
          + "\n\n**Table IV** (improvement of A over passive, %" + ("; quick mode: section1 only" if quick else "")
          + "):\n\n" + md_table(h4, t4_rows)
          + "\n\nOn the rough stand-ins (sections 2, 3) even K_p alone draws bursts of energy at the force peaks "
            "(copper losses f^2 / c_eq), so the store cannot be held within 5 J of E_th there by switching "
            "between K_o and K_p; the 'max rise' column shows how far it rises. The last two columns: the share "
            "of the run scenario A spends on K_p, and what K_p alone improves (the paper's A improvements are "
            "close to the latter).\n\n"
            + "\n\n**Guarded law (scenario A')** beside the paper's (A): eq (18) plus the energy guard "
            f"(ceiling E_th + {settings.guard_margin_J:g} J; "
            + ("the converter voltage is steered onto v_a i_a <= 0" if em else "the force is steered onto f zdot <= 0")
            + ", see docs/conventions.md), " + ("on section1 (quick mode)" if quick else
                                         "on the three sections and on the stress track (twice section 3's RMS)")
            + ":\n\n"
            + md_table(["track", "A: y_ca improvement %", "A': y_ca improvement %", "A: max rise above E_th (J)",
                        "A': max rise (J)", "A: final storage (J)", "A': final storage (J)", "A': guard active (% of run)",
                        "A' ride between B and C on every index"], guard_rows)
            + "\n\n![fig8](section6/fig8.png)\n\n![fig9](section6/fig9.png)")
    return {"markdown": md, "data": data,
            "summary": {"max_rise_A_J": {k: v["max_storage_A_J"] + 50.0 for k, v in data.items()},
                        "guarded": {k: v["guarded"] for k, v in data.items()},
                        "actuator": "electromechanical" if em else "ideal",
                        "table3": {sc: dict(s1[sc]) for sc in ("A", "B", "C")},
                        "final_storage_J": {k: {"A": v["final_storage_A_J"], "B": v["final_storage_B_J"]}
                                            for k, v in data.items()},
                        "switches_A": {k: v["switches_A"] for k, v in data.items()},
                        "frugal_share_A": {k: v["frugal_share_A"] for k, v in data.items()},
                        "frugal_only_improvement_percent": {k: v["frugal_only_improvement_percent"]
                                                            for k, v in data.items()},
                        "improvement_A_percent": {k: v["improvement_A_percent"] for k, v in data.items()},
                        "paper_table3": {sc: dict(zip(KEYS + ("final_storage_J",), v)) for sc, v in PAPER_T3.items()},
                        "paper_table4": {k: dict(zip(KEYS + ("final_storage_A_J",), v)) for k, v in PAPER_T4.items()}}}
