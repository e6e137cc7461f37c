"""Table I: ride indices of the passive and the LQR-active vehicle (K_o) and W (eta 35 %, mu 0)."""

import jax.numpy as jnp

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO
from railsusp_jax.metrics import eq14_from_works
from railsusp_jax.studies import bundled_padded, lqr_study, md_table, passive_study, save_json, write_csv

NAME = "table1"
TITLE = "Table I - ride quality and energy, passive vs active (K_o, eta = 35 %, mu = 0)"
# paper Table I: track -> (max mm, rms mm, km, passive yca, psic, thetac, active yca, psic, thetac, W J)
PAPER = {
    "section1": (3.7, 1.0, 2.5, 64.0, 8.6, 12.2, 27.8, 3.9, 5.5, -1.3),
    "section2": (13.4, 1.5, 6.0, 99.2, 13.5, 18.8, 44.3, 6.2, 8.8, -78.0),
    "section3": (12.8, 3.2, 1.0, 199.0, 27.2, 37.8, 90.1, 12.3, 18.2, -75.4),
}


def run(out_dir, quick=False, progress=print):
    p = rs.VehicleParams()
    rows, data = [], {}
    for name in PAPER:
        progress(f"{name}: passive + active")
        t = bundled_padded(name)
        pas = passive_study(p, t)
        act = lqr_study(p, t, jnp.asarray(K_O_RHO))
        W = eq14_from_works(act["A_plus"], act["A_minus"], 0.35, 0.0).W
        ours = {
            "passive": {k: float(pas[k]) * 1e3 for k in ("yca", "psic", "thetac")},
            "active": {k: float(act[k]) * 1e3 for k in ("yca", "psic", "thetac")},
            "W_J": float(W),
            "secondary_max_mm": float(act["secondary_max"]) * 1e3,
            "primary_max_mm": float(act["primary_max"]) * 1e3,
            "track": t.info() | {"provenance": None},
        }
        data[name] = ours
        pp = PAPER[name]
        rows.append([name, t.info()["max_mm"], t.info()["rms_mm"], t.length / 1e3,
                     ours["passive"]["yca"], pp[3], ours["passive"]["psic"], pp[4], ours["passive"]["thetac"], pp[5],
                     ours["active"]["yca"], pp[6], ours["active"]["psic"], pp[7], ours["active"]["thetac"], pp[8],
                     ours["active"]["yca"] / ours["passive"]["yca"], pp[6] / pp[3], ours["W_J"], pp[9]])
    header = ["track", "max_mm", "rms_mm", "km", "pas_yca", "paper", "pas_psic", "paper", "pas_thetac", "paper",
              "act_yca", "paper", "act_psic", "paper", "act_thetac", "paper", "ratio_yca", "paper_ratio", "W_J",
              "paper_W_J"]
    write_csv(out_dir / "table1.csv", header, rows)
    save_json(out_dir / "table1.json", data)
    md = ("Ride RMS in mm/s^2 (y_ca) and mrad/s^2 (psi_c, theta_c; accelerations: the paper's Table I header "
          "says rad/s, see docs/conventions.md); ours beside the paper's. The reproducible quantity is the "
          "active/passive ratio.\n\n" + md_table(header, rows))
    ratios = {n: data[n]["active"]["yca"] / data[n]["passive"]["yca"] for n in data}
    return {"markdown": md, "data": data,
            "summary": {"yca_ratio": ratios, "W_J": {n: data[n]["W_J"] for n in data},
                        "paper_W_J": {n: PAPER[n][9] for n in data}}}
