"""Beyond the paper (#28): self-powered over a journey - the stand-in Paddington-Bristol route, K_o at every
speed against K_o's family, the best single design and the speed-scheduled design, and the store under the guard."""

import numpy as np

import railsusp_jax as rs
from railsusp_jax.control import Guarded, SpeedSchedule
from railsusp_jax.design import IdealActuator, JourneyProblem, Limits, ScheduleSpace, Store
from railsusp_jax.studies import md_table, run_journey_design, save_figure, save_json, simulate_journey
from railsusp_jax.track import Route, load_route

NAME = "journey"
TITLE = "Self-powered over a journey: the stand-in Paddington-Bristol route (beyond the paper)"
ETA, MU = 0.35, 0.1
LABELS = {"K_o": "K_o at every speed", "family": "K_o's family (rho4, one value)", "single": "best single design",
          "scheduled": "speed-scheduled design"}


def run(out_dir, quick=False, progress=print):
    route = load_route("paddington_bristol")
    knots = (35.0, 45.0, 56.0)
    if quick:  # the first run of the route (three segments, 8.5 km, to the first stop), two knots
        route, knots = Route(route.segments[:3], route.store, "paddington_bristol (first 8.5 km)"), (40.0, 56.0)
    p = rs.VehicleParams()
    problem = JourneyProblem(route, p, ScheduleSpace("rho", knots), IdealActuator(eta=ETA), Store(mu=MU),
                             limits=Limits(lateral_acceleration_m_s2=0.0))
    res = run_journey_design(problem, route, out=out_dir / "design", force=True, progress=progress)
    rows = []
    for k, d in res["designs"].items():
        if d.get("schedule") is None:
            rows.append([LABELS[k], d["message"], "", "", "", ""])
            continue
        s = d["simulated"]
        rows.append([LABELS[k], f"{d['ride']['yca']:.3f}", f"{d['W_J']:+.3f}", f"{s['W_J']:+.3f}",
                     f"{s['storage_min_J']:.1f}..{s['storage_max_J']:.1f}", "yes" if d["feasible"] else "no"])
    sched = res["designs"]["scheduled"]["schedule"]
    progress("the guarded law over the route (K_o, and the scheduled design's weights as its K_o)")
    guarded = {k: simulate_journey(route, p, controller=Guarded(), rho=rho, eta=ETA, mu=MU)
               for k, rho in (("K_o", None), ("scheduled", SpeedSchedule.from_dict(sched)))}
    runs = {"LQR, K_o at every speed": simulate_journey(route, p, eta=ETA, mu=MU),
            "guarded, K_o": guarded["K_o"],
            "LQR, speed-scheduled design": simulate_journey(route, p, rho=SpeedSchedule.from_dict(sched), eta=ETA, mu=MU)}
    _figure(out_dir / "journey_storage.png", runs, route)
    grows = [[f"guarded, {k}", f"{g['journey']['ride']['yca']:.3f}", g["journey"]["energy"]["storage_min_J"],
              g["journey"]["energy"]["storage_max_J"], g["journey"]["energy"]["storage_final_J"],
              "no" if g["journey"]["energy"]["left_window"] else "yes"] for k, g in guarded.items()]
    left = [LABELS[k] for k, d in res["designs"].items() if d.get("schedule") is not None and d["simulated"]["left_window"]]
    gain = res["improvement_percent"]
    st = route.store
    md = (f"Route: {route.name}, {sum(float(s.track.length) for s in route.segments) / 1e3:.1f} km of the bundled "
          f"**synthetic** sections at {', '.join(f'{s.speed:g}' for s in route.segments)} m/s with "
          f"{sum(s.dwell_s > 0 for s in route.segments)} stop(s) (tracks/paddington_bristol.toml: a stand-in, not a "
          f"timetable); eta {ETA}, mu {MU}; the designs meet W <= 0 over the journey, the strokes, Table VI's force "
          f"and power and stability on {len(res['stability']['speeds_m_s'])} speeds "
          f"{min(res['stability']['speeds_m_s']):g}..{max(res['stability']['speeds_m_s']):g} m/s; tangent track (the "
          "stand-ins carry no curvature: the curving constraint is off, as in the paper). Each design is checked "
          "by simulating the journey (`simulate_journey`): its ride and W agree with the optimiser's.\n\n"
          + md_table(["design", "journey y_ca (mm/s^2)", "W (J)", "W simulated (J)", "store (J)", "feasible"], rows)
          + f"\n\nThe scheduled design (knots {', '.join(f'{v:g}' for v in knots)} m/s) rides "
          f"{gain['single']:+.2f} % against the best single design, {gain['family']:+.2f} % against K_o's family "
          f"and {gain['K_o']:+.2f} % against K_o (which overspends: W > 0). Along the journey "
          + (f"{len(left)} LQR design(s) leave the store's {st.min_J:g}..{st.max_J:g} J window ({', '.join(left)}; "
             f"the store starts at {st.initial_J:g} J): the balance alone does not keep the store in its window."
             if left else f"no LQR design leaves the store's {st.min_J:g}..{st.max_J:g} J window (it starts at "
             f"{st.initial_J:g} J).")
          + " The guarded law keeps the store inside whatever the gain (the store at the end, beside its start, "
          "says what it spent or saved):\n\n"
          + md_table(["law", "journey y_ca (mm/s^2)", "store min (J)", "store max (J)", "store at the end (J)",
                      "inside the window"], grows)
          + "\n\n![store over the journey](journey/journey_storage.png)\n")
    save_json(out_dir / "journey.json", {"design": res, "guarded": {k: g["journey"] for k, g in guarded.items()}})
    summary = {"scheduled_vs_single_pct": gain["single"], "scheduled_vs_family_pct": gain["family"],
               "guarded_inside_window": all(not g["journey"]["energy"]["left_window"] for g in guarded.values())}
    return {"markdown": md, "summary": summary}


def _figure(path, runs, route):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(10, 4.5))
    for label, res in runs.items():
        ax.plot(np.asarray(res["storage"]["t_s"]), np.asarray(res["storage"]["stored_J"]), lw=1.0, label=label)
    for v, ls, what in ((route.store.min_J, "--", "empty"), (route.store.max_J, ":", "full")):
        ax.axhline(v, color="k", ls=ls, lw=0.8, label=f"store {what}, {v:g} J")
    t0 = 0.0
    for seg, d in zip(route.segments, next(iter(runs.values()))["segments"]):
        t0 += d["duration_s"]
        if seg.dwell_s:
            ax.axvspan(t0, t0 + seg.dwell_s, color="C2", alpha=0.15, zorder=0)
            t0 += seg.dwell_s
    ax.set_xlabel("time (s)  (green: station stops)")
    ax.set_ylabel("stored energy (J)")
    ax.set_title(f"{route.name}: the store over the journey (window {route.store.min_J:g}..{route.store.max_J:g} J, "
                 f"eta {ETA}, mu {MU})")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
