"""Out-of-sample predictions: what the calibrated stand-ins give for the results nothing was fitted to
(Tables III-IV, Figs 3, 7, 8), beside the paper, with each difference and its explanation."""

import math

from railsusp_jax.studies import TABLE2_W, md_table, paper_implied_works, save_json, write_csv

from .fig7 import PAPER_ETA as FIG7_ETA  # Fig 7's equivalent eta per track
from .section6 import MU as MU6  # the storage loss of Section VI

NAME = "predictions"
TITLE = "Predictions - Tables III-IV, Figs 3, 7, 8 on the calibrated stand-ins (nothing fitted to them)"
NEEDS = ("table1", "fig3", "fig7", "section6")


def _implied_B_drain(name):
    """Scenario B's consumption (J) that the paper's Fig 7 eta and Table II works imply via eq (14) at mu 15 %."""
    ap, am = paper_implied_works(TABLE2_W[name])
    e = FIG7_ETA[name]
    return (1 + e) * ap - (1 - MU6) * (1 - e) * am


def _explanations(s6, t1=None):
    """Why each kind of item differs from the paper by more than 10 % (numbers from this run and the paper)."""
    ex = {}
    ex["fig3"] = ("Fig 3 is drawn at eta 35 %, mu 0, the conditions of Table I's energy column, where the paper has "
                  "K_o self-powered (W = -1.3 J); Table II's works imply W = +7.5 J there instead (docs/"
                  "conventions.md). The stand-ins follow Table II"
                  + ("" if not t1 else f" (W = {t1['W_J']['section1']:+.1f} J at K_o)")
                  + ", so K_o sits on the spending side and every crossover moves to the frugal side of K_o (rho1 = rho3 and rho2 "
                  "below 0.01 and 0.4, rho4 above 4e-11).")
    ex["fig7"] = ("The equivalent eta is the full model's loss expressed as an eq (14) eta: mainly copper loss "
                  "f^2 / c_eq against the works |f zdot|, so it grows with the force-to-velocity ratio "
                  "|f| / (c_eq |zdot|) of the demanded forces - a property of the track's spectrum that the "
                  "calibration (passive ride, A+/A- of K_o) does not pin down. The paper reads its values from "
                  "a figure.")
    if not s6:
        return ex
    share = s6["frugal_share_A"]["section1"]
    used = {n: v["B"] + 50.0 for n, v in s6["final_storage_J"].items() if n in s6["paper_table4"]}  # K_o's consumption (J) over each run
    paper = s6["paper_table4"]
    kp = {n: v["yca"] for n, v in s6["frugal_only_improvement_percent"].items() if n in paper}
    ex["table3"] = ("Scenario A runs on K_p while the store is above E_th. Here K_o alone (B) consumes "
                    f"{used['section1']:.1f} J over section 1 (paper: 35.7 J), so A spends only {100 * share:.0f} % "
                    "of the time on K_p and rides close to B; the paper's A, with about the ride of K_p, had its "
                    "store at E_th most of the run. The paper's own Fig 7 eta (28 %) and Table II works imply a "
                    f"K_o consumption of {_implied_B_drain('section1'):.1f} J at mu 15 % (eq 14), close to ours "
                    "and not to its Table III's 35.7 J.")
    ex["table3_C"] = ("Table III's passive run disagrees with the paper's own Table I for the same vehicle and "
                      "track (y_ca 58.6 vs 64.0, psi_c 7.7 vs 8.6); the stand-ins are calibrated to Table I.")
    for n in used:
        implied = _implied_B_drain(n)
        why = ("the stand-in's lower equivalent eta (Fig 7 row) makes K_o harvest where the paper's would spend, so "
               "A stays on K_o and ends below E_th by what it harvested (K_p, when used, harvests faster still)"
               if used[n] < 0 < implied else
               "the difference follows the equivalent eta of the Fig 7 row and the works of the Table II section")
        ex[f"storage:{n}"] = (f"K_o alone changes the store by {used[n]:+.1f} J over this stand-in; the paper's own "
                              f"Fig 7 eta ({100 * FIG7_ETA[n]:.1f} %) and Table II works imply {implied:+.0f} J "
                              f"(eq 14, mu 15 %): {why}.")
    ex["table4"] = ("The paper's Table IV improvements (29-36 % in y_ca) are those of the frugal gain K_p alone "
                    "(" + " / ".join(f"{v:.0f}" for v in kp.values()) + " % on the stand-ins): its A ran mostly on "
                    "K_p. Ours runs mostly on K_o (time on K_p: " + " / ".join(
                        f"{100 * v:.0f}" for n, v in s6["frugal_share_A"].items() if n in paper) + " %), for the reason given for "
                    "Table III A, and improves about as much as K_o.")
    ex["fig8"] = ("Scenario B's sign is a prediction (not tuned): the full model's net electrical energy of K_o "
                  f"at mu 15 %, here {used['section1']:+.1f} J on section 1; see Table III B's storage.")
    return ex


def _rel(ours, paper):
    if ours is None or paper is None or paper == 0 or not math.isfinite(ours):
        return None
    return 100.0 * (ours / paper - 1.0)


def _row(explain, item, ours, paper, key, fmt="{:.3g}", absolute=False, unit=""):
    if ours is None:
        return [item, "not run", fmt.format(paper) + unit, "-", ""]
    if absolute:
        diff = ours - paper
        big = abs(diff) > 0.1 * abs(paper)
        dtext = f"{diff:+.3g}{unit}"
    else:
        d = _rel(ours, paper)
        big = d is not None and abs(d) > 10
        dtext = "-" if d is None else f"{d:+.1f} %"
    return [item, fmt.format(ours) + unit, fmt.format(paper) + unit, dtext, explain[key] if big else ""]


def _crossover(text):
    """The paper's Fig 3 crossover as a number (the middle of a printed range)."""
    if "between" in text:
        a, b = (float(v) for v in text.replace("between", "").split("and"))
        return math.sqrt(a * b)
    return float(text)


def run(out_dir, quick=False, progress=print, summaries=None):
    s = summaries or {}
    missing = [n for n in NEEDS if n not in s]
    rows = []
    s6 = s.get("section6")
    ex = _explanations(s6, s.get("table1"))
    if s6:
        act = s6["actuator"]
        for sc in ("A", "B", "C"):
            for k in ("yca", "yc", "psic"):
                rows.append(_row(ex, f"Table III {sc}: {k} (section1, {act})", s6["table3"][sc][k],
                                 s6["paper_table3"][sc][k], "table3_C" if sc == "C" else "table3"))
        fs = s6["final_storage_J"]["section1"]
        for sc in ("A", "B"):
            rows.append(_row(ex, f"Table III {sc}: final storage (J)", fs[sc], s6["paper_table3"][sc]["final_storage_J"],
                             "table3", fmt="{:.1f}", absolute=True))
        for name, imp in s6["improvement_A_percent"].items():
            if name not in s6["paper_table4"]:
                continue  # the stress track is not in the paper
            p4 = s6["paper_table4"][name]
            rows.append(_row(ex, f"Table IV {name}: y_ca improvement of A (%)", imp["yca"], p4["yca"], "table4"))
            rows.append(_row(ex, f"Table IV {name}: final storage A (J)", s6["final_storage_J"][name]["A"],
                             p4["final_storage_A_J"], f"storage:{name}", fmt="{:.1f}", absolute=True))
        b_final = fs["B"]
        rows.append(["Fig 8: scenario B on section1", f"{'drains' if b_final > -50.0 else 'harvests'} "
                     f"(final {b_final:.1f} J from -50 J)", "drains (to -14.3 J)", "-",
                     ex["fig8"]])
        rows.append(["Fig 8: scenario A switches on section1", str(s6["switches_A"]["section1"]), "several (figure)",
                     "-", ""])
    f3 = s.get("fig3")
    if f3:
        for k, x in f3["crossover"].items():
            rows.append(_row(ex, f"Fig 3 crossover {k} (self-powered {f3['self_powered_side'][k]})", x,
                             _crossover(f3["paper_crossover"][k]), "fig3"))
    f7 = s.get("fig7")
    if f7:
        for name, e in f7["eta_equivalent"].items():
            rows.append(_row(ex, f"Fig 7 equivalent eta {name} (%)", 100 * e, 100 * f7["paper_eta"][name], "fig7",
                             fmt="{:.1f}"))
    header = ["item", "ours", "paper", "difference", "explanation (where above 10 %)"]
    write_csv(out_dir / "predictions.csv", header, rows)
    save_json(out_dir / "predictions.json", {"rows": [dict(zip(header, r)) for r in rows], "missing": missing})
    big = sum(1 for r in rows if r[4])
    md = ("Nothing in the stand-ins is fitted to these results (the calibration uses Table I's passive ride and "
          "Table II's W = 0 crossing only). Relative differences for ride, absolute ones for storage levels "
          f"(J). {len(rows)} items, {big} differ by more than 10 %.\n\n" + md_table(header, rows)
          + ("" if not missing else f"\n\nNot run in this report: {', '.join(missing)} (`railsusp reproduce --only`)."))
    return {"markdown": md, "data": {"rows": rows}, "summary": {"items": len(rows), "above_10_percent": big,
                                                               "missing": missing}}
