"""Beyond the paper (#28 item 4): robust journeys - one speed schedule self-powered on a share Q of a route's
journeys (each segment's track class and a speed scatter), the reliability-versus-ride curve at 90, 95 and 99 %
checked on 64 fresh journeys, beside K_o's family held to the same bound and tuned on the fresh journeys."""

import numpy as np

import railsusp_jax as rs
from railsusp_jax.design import IdealActuator, Limits, Store
from railsusp_jax.studies import md_table, run_robust_journeys, save_figure, save_json
from railsusp_jax.track import load_route

NAME = "robust_journeys"
TITLE = "Robust journeys: self-powered on 90, 95 and 99 % of a route's journeys (beyond the paper)"
ETA, MU = 0.35, 0.1
LABELS = {"family": "K_o's family (rho4) at the bound", "single": "best single design at the bound",
          "scheduled": "speed-scheduled design at the bound"}


def run(out_dir, quick=False, progress=print):
    route = load_route("branch_line")
    kw = dict(training=20, fresh=16, qs=(0.9,)) if quick else dict(training=24, fresh=64, qs=(0.90, 0.95, 0.99))
    res = run_robust_journeys(route, rs.VehicleParams(), actuator=IdealActuator(eta=ETA), store=Store(mu=MU),
                              limits=Limits(lateral_acceleration_m_s2=0.0), progress=progress, **kw)
    rows = []
    for r in res["curve"]:
        for key, d in r["designs"].items():
            if d.get("schedule") is None:
                rows.append([f"{r['Q']:g}", LABELS[key], d["message"], "", "", "", ""])
                continue
            f, t = d["fresh"], d["training"]
            rows.append([f"{r['Q']:g}", LABELS[key], f"{t['training_violations']}/{t['journeys']}",
                         f"{f['self_powered']}/{f['journeys']}", f"{f['count_needed_at_1pct']}",
                         f"{f['clopper_pearson_lower_99']:.3f}", f"{f['mean_yca_mm_s2']:.3f}"])
        m = r["family_at_fresh_count"]
        if m is not None:
            rows.append([f"{r['Q']:g}", f"K_o's family at that fresh count (in-sample, rho4 {m['rho4']:.3e})", "-",
                         f"{m['self_powered']}/{m['journeys']}", "-", "-", f"{m['mean_yca_mm_s2']:.3f}"])
    k = res["K_o"]
    rows.append(["-", "K_o at every speed", "-", f"{k['self_powered']}/{k['journeys']}", "-",
                 f"{k['clopper_pearson_lower_99']:.3f}", f"{k['mean_yca_mm_s2']:.3f}"])
    _figure(out_dir / "robust_journeys.png", res)
    j = res["journeys"]
    md = (f"Route: `branch_line` ({sum(float(s.track.length) for s in route.segments) / 1e3:.1f} km of the bundled "
          f"sections at {', '.join(f'{s.speed:g}' for s in route.segments)} m/s, a stop; a stand-in). A journey: "
          "every segment's track a seeded realisation of its class (its Welch PSD and 3-70 m RMS) - **synthetic**, "
          f"synthesised from the route's synthetic sections - and every speed x {', '.join(f'{f:g}' for f in j['speed_factors'])} "
          f"(training journeys in turn, fresh ones at random). {j['training']} training journeys (seeds 0..), "
          f"{j['fresh']} fresh (seeds {j['fresh_seed0']}..); eta {ETA}, mu {MU}, tangent track. Each design meets the "
          "normal tolerance bound mean + k sd of W/(E+ + |E-|) <= 0 over the training journeys (confidence 0.95), "
          "every training journey's strokes and Table VI's force and power, and stability at every speed level. "
          "Self-powered: W <= 1e-5 J.\n\n"
          + md_table(["Q", "design", "training violations", "fresh self-powered", "needed (1 % of Bin)",
                      "one-sided 99 % CP lower", "mean fresh y_ca (mm/s^2)"], rows)
          + "\n\n" + "\n".join(
              f"- Q {r['Q']:g}: the scheduled design rides {_pct(r['ride_vs_family_pct'])} against K_o's family and "
              f"{_pct(r['ride_vs_single_pct'])} against the best single design, both at the same bound, on the fresh "
              f"journeys; {_pct(r['ride_vs_family_at_fresh_count_pct'])} against K_o's family member tuned on the "
              "fresh journeys themselves to the same count (in-sample: it needs the fresh draws to be chosen)."
              for r in res["curve"])
          + "\n\n![reliability versus ride](robust_journeys/robust_journeys.png)\n")
    save_json(out_dir / "robust_journeys.json", res)
    summary = {f"Q{r['Q']:g}": {"fresh_self_powered": r["designs"]["scheduled"].get("fresh", {}).get("self_powered"),
                                "meets_target": r["designs"]["scheduled"].get("fresh", {}).get("meets_target"),
                                "vs_family_pct": r["ride_vs_family_pct"]} for r in res["curve"]}
    return {"markdown": md, "summary": summary}


def _pct(v):
    return "-" if v is None else f"{v:+.2f} %"


def _figure(path, res):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8.5, 5))
    fam = res["family_on_fresh"]
    n = res["journeys"]["fresh"]
    ax.plot([f["mean_yca_mm_s2"] for f in fam], [100 * f["self_powered"] / n for f in fam], "k.-", lw=0.8, ms=4,
            label="K_o's family on the fresh journeys (rho4 swept; tuned in-sample)")
    xs, ys = [], []
    for key, mk in (("family", "s"), ("single", "^"), ("scheduled", "o")):
        pts = [(r["designs"][key]["fresh"], r["Q"]) for r in res["curve"] if r["designs"][key].get("schedule")]
        if not pts:
            continue
        x = [f["mean_yca_mm_s2"] for f, _ in pts]
        y = [100 * f["share"] for f, _ in pts]
        lo = [100 * (f["share"] - f["clopper_pearson_lower_99"]) for f, _ in pts]
        ax.errorbar(x, y, yerr=[lo, [0] * len(lo)], fmt=mk, ms=7, capsize=3,
                    label=f"{LABELS[key]}, Q {', '.join(f'{q:g}' for _, q in pts)} (left to right)")
        xs += x
        ys += [a - b for a, b in zip(y, lo)]
        if key == "scheduled":
            for (_, q), xi, yi in zip(pts, x, y):
                ax.annotate(f"Q {q:g}", (xi, yi), textcoords="offset points", xytext=(-8, 8), fontsize=8)
    k = res["K_o"]
    ax.plot([k["mean_yca_mm_s2"]], [100 * k["share"]], "r*", ms=12, label="K_o at every speed")
    for q in sorted({r["Q"] for r in res["curve"]}):
        ax.axhline(100 * q, color="0.5", ls=":", lw=0.8)
    ax.set_xlim(min(xs + [k["mean_yca_mm_s2"]]) - 1.5, max(xs) + 1.5)
    ax.set_ylim(max(0.0, min(ys) - 4.0), 101.0)
    ax.set_xlabel("mean journey y_ca over the fresh journeys (mm/s^2)  (dotted: the target shares)")
    ax.set_ylabel(f"fresh journeys self-powered (%, of {n}); bars: one-sided 99 % lower bound")
    ax.set_title(f"{res['route']}: reliability versus ride ({res['journeys']['training']} training, {n} fresh journeys)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
