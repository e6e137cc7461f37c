"""Out-of-sample predictions: what the calibrated stand-ins give for the results nothing was fitted to
(Tables III-IV, Figs 3, 7, 8), beside the paper, with each difference and its explanation."""

import math

from railsusp_jax.studies import md_table, save_json, write_csv

NAME = "predictions"
TITLE = "Predictions - Tables III-IV, Figs 3, 7, 8 on the calibrated stand-ins (nothing fitted to them)"
NEEDS = ("fig3", "fig7", "section6")

#: why an item differs from the paper by more than 10 % (keyed like the rows)
EXPLAIN = {
    "table3": ("The paper's Table III passive y_ca (58.6) disagrees with its own Table I (64.0) for the same "
               "vehicle and track; the stand-ins are calibrated to Table I, so Table III's absolute values "
               "cannot all be met at once."),
    "storage": ("The storage level integrates the electrical energy over the run: it depends on the absolute "
                "works, which the calibration does not fit (K_o's works on the stand-ins are 5-14 % below those "
                "Table II implies), and on the full actuator model's losses, which no table pins down."),
    "table4": ("Table IV follows from scenario A's switching, i.e. from how often the store reaches E_th; a "
               "store that holds more energy (or drains more slowly) than the paper's keeps K_o on longer and "
               "improves more."),
    "fig3": ("A crossover is where A+/A- equals (1 - eta) / (1 + eta) (mu = 0) along a sweep; the stand-in "
             "matches A+/A- at K_o but not how fast it changes with the weights, which depends on the spectral "
             "content away from the fitted ride band."),
    "fig7": ("The equivalent eta is the full model's loss as an eq (14) eta: it depends on the copper losses "
             "f^2 / c_eq relative to the works, i.e. on the force spectrum, which the stand-in matches only "
             "through the passive ride and A+/A-; the paper gives its values from a figure."),
    "fig8": ("Whether scenario B drains or harvests is the sign of the full model's net electrical energy at "
             "mu = 15 %; it is a prediction, not tuned."),
}


def _rel(ours, paper):
    if ours is None or paper is None or paper == 0 or not math.isfinite(ours):
        return None
    return 100.0 * (ours / paper - 1.0)


def _row(item, ours, paper, key, fmt="{:.3g}", absolute=False, unit=""):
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
    return [item, fmt.format(ours) + unit, fmt.format(paper) + unit, dtext, EXPLAIN[key] if big else ""]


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
    if s6:
        act = s6["actuator"]
        for sc in ("A", "B", "C"):
            for k in ("yca", "yc", "psic"):
                rows.append(_row(f"Table III {sc}: {k} (section1, {act})", s6["table3"][sc][k],
                                 s6["paper_table3"][sc][k], "table3"))
        fs = s6["final_storage_J"]["section1"]
        for sc in ("A", "B"):
            rows.append(_row(f"Table III {sc}: final storage (J)", fs[sc], s6["paper_table3"][sc]["final_storage_J"],
                             "storage", fmt="{:.1f}", absolute=True))
        for name, imp in s6["improvement_A_percent"].items():
            p4 = s6["paper_table4"][name]
            rows.append(_row(f"Table IV {name}: y_ca improvement of A (%)", imp["yca"], p4["yca"], "table4"))
            rows.append(_row(f"Table IV {name}: final storage A (J)", s6["final_storage_J"][name]["A"],
                             p4["final_storage_A_J"], "storage", fmt="{:.1f}", absolute=True))
        b_final = fs["B"]
        rows.append(["Fig 8: scenario B on section1", f"{'drains' if b_final > -50.0 else 'harvests'} "
                     f"(final {b_final:.1f} J from -50 J)", "drains (to -14.3 J)", "-",
                     EXPLAIN["fig8"]])
        rows.append(["Fig 8: scenario A switches on section1", str(s6["switches_A"]["section1"]), "several (figure)",
                     "-", ""])
    f3 = s.get("fig3")
    if f3:
        for k, x in f3["crossover"].items():
            rows.append(_row(f"Fig 3 crossover {k} (self-powered {f3['self_powered_side'][k]})", x,
                             _crossover(f3["paper_crossover"][k]), "fig3"))
    f7 = s.get("fig7")
    if f7:
        for name, e in f7["eta_equivalent"].items():
            rows.append(_row(f"Fig 7 equivalent eta {name} (%)", 100 * e, 100 * f7["paper_eta"][name], "fig7",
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
