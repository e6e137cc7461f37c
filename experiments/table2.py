"""Table II: W for mu = 10 % and five eta values per track, and the eta at which W = 0."""

import jax.numpy as jnp

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO
from railsusp_jax.metrics import eq14_from_works, eta_at_zero_W
from railsusp_jax.studies import (TABLE2_ETAS, TABLE2_MU, TABLE2_W, bundled_padded, lqr_study, md_table,
                                  paper_eta_at_zero_W, paper_implied_works, save_json, write_csv)

NAME = "table2"
TITLE = "Table II - energy W (J) against eta at mu = 10 %, and the eta at which W = 0"
ETAS, MU, PAPER = TABLE2_ETAS, TABLE2_MU, TABLE2_W


def run(out_dir, quick=False, progress=print):
    p = rs.VehicleParams()
    rows, data, works = [], {}, []
    for name in PAPER:
        progress(name)
        r = lqr_study(p, bundled_padded(name), jnp.asarray(K_O_RHO))
        Ws = [float(eq14_from_works(r["A_plus"], r["A_minus"], e, MU).W) for e in ETAS]
        eta0 = float(eta_at_zero_W(r["A_plus"], r["A_minus"], MU))
        peta0 = paper_eta_at_zero_W(PAPER[name])
        pap, pam = paper_implied_works(PAPER[name])
        ap, am = float(r["A_plus"]), float(r["A_minus"])
        data[name] = {"W_J": dict(zip([f"eta_{e}" for e in ETAS], Ws)), "eta_at_W0": eta0, "paper_eta_at_W0": peta0,
                      "A_plus_J": ap, "A_minus_J": am, "paper_implied_A_plus_J": pap, "paper_implied_A_minus_J": pam}
        works.append([name, ap, pap, 100 * (ap / pap - 1), am, pam, 100 * (am / pam - 1), ap / am, pap / pam])
        row = [name]
        for w, pw in zip(Ws, PAPER[name]):
            row += [w, pw]
        rows.append(row + [100 * eta0, 100 * peta0, eta0 / peta0])
    header = ["track"] + sum([[f"W(eta={100 * e:g}%)", "paper"] for e in ETAS], []) + [
        "eta_W0_%", "paper_eta_W0_%", "ratio"]
    hw = ["track", "A+ (J)", "paper-implied", "diff %", "A- (J)", "paper-implied", "diff %", "A+/A-", "paper"]
    write_csv(out_dir / "table2.csv", header, rows)
    write_csv(out_dir / "works.csv", hw, works)
    save_json(out_dir / "table2.json", data)
    md = ("W is exactly linear in eta for fixed mu (W = (1 + eta) A+ - (1 - mu)(1 - eta) A-), as the paper's "
          "Table II is. The stand-ins are calibrated so that the eta at W = 0 matches the paper's (interpolated "
          "from its own row), which fixes A+/A- of the K_o design; their absolute energies are not fitted.\n\n"
          + md_table(header, rows)
          + "\n\nThe mechanical works of K_o beside those that the paper's rows imply (least squares of the "
            "linear law over each row; the crossover eta depends on A+/A- alone: eta0 = ((1 - mu) - r) / "
            "((1 - mu) + r), r = A+/A-, so a 1 % change of r moves eta0 by about 0.5 percentage points):\n\n"
          + md_table(hw, works))
    return {"markdown": md, "data": data,
            "summary": {"eta_at_W0": {n: data[n]["eta_at_W0"] for n in data}}}
