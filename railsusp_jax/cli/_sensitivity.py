"""``railsusp sensitivity``: exact gradients of ride and energy w.r.t. rho, eta, mu, speed."""

from __future__ import annotations

from ..studies import sensitivity
from ..track import resolve_track
from ._common import (INPUTS_KEY, emit, energy_parent, inputs_echo, json_parent, positive, track_meta, vehicle,
                      vehicle_parent, weights_parent)


def add_parser(sub):
    g = sub.add_parser("sensitivity", help="exact gradients of ride and energy w.r.t. rho, eta, mu, speed",
                       parents=[vehicle_parent(), weights_parent(), energy_parent(), json_parent()])
    g.add_argument("--track", required=True)
    g.add_argument("--controller", default="lqr", choices=["lqr"])
    g.add_argument("--smooth-width", type=positive, default=None,
                   help="softplus width (W) for the smoothed |.| of eq (14); default exact")
    g.set_defaults(func=run)


def run(args) -> int:
    p = vehicle(args)
    track = resolve_track(args.track)
    out = sensitivity(p, track, rho=args.rho, eta=args.eta, mu=args.mu, smooth_width=args.smooth_width)
    out["track"] = track_meta(track)
    lines = [f"d(output)/d(parameter) on {track.name}{' [synthetic stand-in]' if track.synthetic else ''}"
             f" (ride in mm/s^2 or mrad/s^2, energy in J)\n",
             f"{'':8}" + "".join(f"{k:>13}" for k in out["gradient"]["W"]) + "\n"]
    for o, g in out["gradient"].items():
        lines.append(f"{o:8}" + "".join(f"{v:13.4e}" for v in g.values()) + "\n")
    out[INPUTS_KEY] = inputs_echo(args, p=p, act="ideal", rho=args.rho, tracks=[track], eta=args.eta, mu=args.mu)
    emit(out, args.json, "".join(lines))
    return 0
