"""``railsusp journey ROUTE``: a route of segments at their own speeds, with stops, and the store over it (#28)."""

from __future__ import annotations

from ..control import CONTROLLERS
from ..control._schedule import read_schedule
from ..studies._journey import journey_figure, simulate_journey
from ..track import load_route
from ._common import (INPUTS_KEY, check_plot, emit, energy_parent, inputs_echo, json_parent, progress_line, vehicle,
                      vehicle_parent, weights, weights_parent)


def add_parser(sub):
    jp = sub.add_parser("journey", help="ride and energy over a route (segments at their own speeds, stops, a store)",
                        parents=[vehicle_parent(), weights_parent(), energy_parent(), json_parent()])
    jp.add_argument("route", help="a route TOML file ([[segment]] track, speed, start_m, end_m, dwell_s; [store]) or "
                                  "a bundled route's name (paddington_bristol: a 20.5 km stand-in of synthetic sections)")
    jp.add_argument("--controller", default="lqr", choices=["passive", "lqr", "switching", "guarded"],
                    help="the passive vehicle, the LQR loop (the --rho weights, or the --schedule, at every segment's "
                         "speed), eq (18)'s switching law or the guarded law (their store: the route's [store] "
                         "window, threshold and guard above min_J, shedding at max_J)")
    jp.add_argument("--schedule", default=None, metavar="FILE.toml",
                    help="LQR weights scheduled in speed (the schedule.toml of optimize --route; instead of --rho)")
    jp.add_argument("--quiet", action="store_true", help="no per-segment progress on stderr")
    jp.add_argument("--plot", default=None, metavar="FILE.png", help="the store and the speed over the journey")
    jp.add_argument("--force", action="store_true", help="replace an existing --plot file")
    jp.set_defaults(func=run)


def run(args) -> int:
    if args.speed is not None:
        raise ValueError("--speed: a journey's speeds are its segments' (speed = ... in each [[segment]] of the route)")
    check_plot(args)
    p = vehicle(args)
    route = load_route(args.route)
    controller = CONTROLLERS[args.controller]()
    gain = controller.has_gain
    if args.schedule is not None and (args.rho is not None or not gain):
        raise ValueError("--schedule: the scheduled weights replace --rho (and the passive vehicle has none)")
    schedule = None if args.schedule is None else read_schedule(args.schedule)
    rho = schedule if schedule is not None else weights(args)
    res = simulate_journey(route, p, controller=controller, rho=rho, eta=args.eta, mu=args.mu,
                           progress=None if args.quiet else progress_line)
    res[INPUTS_KEY] = inputs_echo(args, p=p, act="ideal" if gain else "passive",
                                  rho=rho if gain and schedule is None else False,  # a schedule: its own block
                                  tracks=[s.track for s in route.segments], eta=args.eta if gain else None,
                                  mu=args.mu if gain else None, route=str(args.route),
                                  schedule=None if schedule is None else schedule.to_dict())
    text = _text(res)
    if args.plot is not None:
        journey_figure(res, args.plot)
        res["plot"] = str(args.plot)
        text += f"wrote {args.plot}\n"
    emit(res, args.json, text)
    return 0


def _text(res: dict) -> str:
    lines = [f"journey {res['route']} ({res['controller']}): {len(res['segments'])} segments"]
    for i, s in enumerate(res["segments"], start=1):
        e = s["energy"]
        lines.append(f"  {i}. {s['track']} at {s['speed_m_s']:g} m/s: {s['length_m']:.1f} m in {s['duration_s']:.1f} s, "
                     f"y_ca {s['ride']['yca']:.3f} mm/s^2" + ("" if e is None else f", W {e['W']:+.2f} J")
                     + (f"; stop {s['dwell_s']:g} s" if s["dwell_s"] else ""))
    j = res["journey"]
    lines.append(f"journey: {j['length_m'] / 1000:.3f} km, {j['duration_s']:.1f} s ({j['running_s']:.1f} s running), "
                 f"y_ca {j['ride']['yca']:.3f} mm/s^2 (RMS over the running time)")
    if "energy" in j:
        e = j["energy"]
        lines.append(f"energy: W {e['W']:+.2f} J; store {e['initial_J']:g} J -> {e['storage_final_J']:.2f} J, min "
                     f"{e['storage_min_J']:.2f}, max {e['storage_max_J']:.2f} (window {_bound(e['min_J'], '-inf')}.."
                     f"{_bound(e['max_J'], 'inf')} J)"
                     + ("; LEFT the window (below min_J first at "
                        f"{e['first_below_min_at_s']:.1f} s)" if e["left_window"] else ""))
    return "\n".join(lines) + "\n"


def _bound(v, none: str) -> str:
    return none if v is None else f"{v:g}"
