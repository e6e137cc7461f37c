"""``railsusp journey ROUTE``: a route of segments at their own speeds, with stops, and the store over it (#28)."""

from __future__ import annotations

from ..control import CONTROLLERS
from ..studies._journey import journey_figure, simulate_journey
from ..track import load_route
from ._common import INPUTS_KEY, check_plot, emit, energy_parent, inputs_echo, json_parent, vehicle, vehicle_parent, weights_parent


def add_parser(sub):
    jp = sub.add_parser("journey", help="ride and energy over a route (segments at their own speeds, stops, a store)",
                        parents=[vehicle_parent(), weights_parent(), energy_parent(), json_parent()])
    jp.add_argument("route", help="a route TOML file ([[segment]] track, speed, start_m, end_m, dwell_s; [store]) or "
                                  "a bundled route's name (paddington_bristol: a 20.5 km stand-in of synthetic sections)")
    jp.add_argument("--controller", default="lqr", choices=["passive", "lqr"],
                    help="the passive vehicle or the LQR loop (the --rho weights at every segment's speed)")
    jp.add_argument("--plot", default=None, metavar="FILE.png", help="the store and the speed over the journey")
    jp.add_argument("--force", action="store_true", help="replace an existing --plot file")
    jp.set_defaults(func=run)


def run(args) -> int:
    if args.speed is not None:
        raise ValueError("--speed: a journey's speeds are its segments' (speed = ... in each [[segment]] of the route)")
    check_plot(args)
    p = vehicle(args)
    route = load_route(args.route)
    lqr = args.controller == "lqr"
    res = simulate_journey(route, p, controller=CONTROLLERS[args.controller](), rho=args.rho, eta=args.eta, mu=args.mu)
    res[INPUTS_KEY] = inputs_echo(args, p=p, act="ideal" if lqr else "passive", rho=args.rho if lqr else False,
                                  tracks=[s.track for s in route.segments], eta=args.eta if lqr else None,
                                  mu=args.mu if lqr else None, route=str(args.route))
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
