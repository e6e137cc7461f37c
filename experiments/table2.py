"""Table II: W for mu = 10 % and five eta values per track, and the eta at which W = 0."""

import jax.numpy as jnp

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO
from railsusp_jax.metrics import eq14_from_works, eta_at_zero_W
from railsusp_jax.studies import bundled_padded, lqr_study, md_table, save_json, write_csv

NAME = "table2"
TITLE = "Table II - energy W (J) against eta at mu = 10 %, and the eta at which W = 0"
ETAS = (0.25, 0.285, 0.315, 0.325, 0.35)
MU = 0.10
PAPER = {
    "section1": (-13.60, -0.29, 10.93, 14.92, 24.43),
    "section2": (-148.87, -68.40, -0.57, 23.57, 81.05),
    "section3": (-126.01, -67.46, -18.12, -0.55, 41.27),
}


def _paper_eta0(Ws):
    # linear interpolation of the paper's own row for its W = 0 crossing
    for (e0, w0), (e1, w1) in zip(zip(ETAS, Ws), zip(ETAS[1:], Ws[1:])):
        if w0 <= 0 <= w1:
            return e0 + (e1 - e0) * (-w0) / (w1 - w0)
    return float("nan")


def run(out_dir, quick=False, progress=print):
    p = rs.VehicleParams()
    rows, data = [], {}
    for name in PAPER:
        progress(name)
        r = lqr_study(p, bundled_padded(name), jnp.asarray(K_O_RHO))
        Ws = [float(eq14_from_works(r["A_plus"], r["A_minus"], e, MU).W) for e in ETAS]
        eta0 = float(eta_at_zero_W(r["A_plus"], r["A_minus"], MU))
        peta0 = _paper_eta0(PAPER[name])
        data[name] = {"W_J": dict(zip([f"eta_{e}" for e in ETAS], Ws)), "eta_at_W0": eta0, "paper_eta_at_W0": peta0,
                      "A_plus_J": float(r["A_plus"]), "A_minus_J": float(r["A_minus"])}
        row = [name]
        for w, pw in zip(Ws, PAPER[name]):
            row += [w, pw]
        rows.append(row + [100 * eta0, 100 * peta0, eta0 / peta0])
    header = ["track"] + sum([[f"W(eta={100 * e:g}%)", "paper"] for e in ETAS], []) + [
        "eta_W0_%", "paper_eta_W0_%", "ratio"]
    write_csv(out_dir / "table2.csv", header, rows)
    save_json(out_dir / "table2.json", data)
    md = ("W is exactly linear in eta for fixed mu (W = (1 + eta) A+ - (1 - mu)(1 - eta) A-), as the paper's "
          "Table II is. Absolute energies depend on the track's spectral content (synthetic stand-ins); the "
          "comparable quantity is the eta at which W = 0 (paper's value interpolated from its own row).\n\n"
          + md_table(header, rows))
    return {"markdown": md, "data": data,
            "summary": {"eta_at_W0": {n: data[n]["eta_at_W0"] for n in data}}}
