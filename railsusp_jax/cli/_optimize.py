"""``railsusp optimize``: constrained co-design at zero net energy, with checkpoints."""

from __future__ import annotations

import sys

from ..design import OptimizationError
from ..studies import default_validation, run_codesign, summary_text
from ..track import resolve_track
from ._common import (actuator, emit, finite, json_parent, positive_int, track_meta, unit_interval, vehicle,
                      vehicle_parent)


def add_parser(sub):
    o = sub.add_parser("optimize", help="constrained co-design: best ride at W <= 0 over gains and actuator",
                       parents=[vehicle_parent(), json_parent()])
    o.add_argument("--tracks", default="section1", help="comma-separated bundled names or CSV paths")
    o.add_argument("--actuator", default="ideal", choices=["ideal", "eq17", "electromechanical"],
                   help="ideal (eq 14 with eta, mu), eq17 (ideal force, copper losses f^2/c_eq), electromechanical")
    o.add_argument("--eta", type=unit_interval, default=0.35, help="actuator loss coefficient eta (ideal actuator)")
    o.add_argument("--mu", type=unit_interval, default=0.0, help="storage loss coefficient mu")
    o.add_argument("--vary", default="rho",
                   help="free design variables: rho (rho1..rho4), rho13 (rho1 = rho3), rho1..rho4, k_t, n, r_arm, "
                        "pi_kp, pi_ki (PI gains; K_p, K_i also accepted), c_eq (moves n), pi (pi_kp,pi_ki), "
                        "actuator (k_t,n,r_arm)")
    o.add_argument("--bounds", default=None, help="NAME=LO:HI,... (raw units) overriding the default bounds")
    o.add_argument("--objective", default="yca", help="ride index or weighted sum, e.g. yca or yca:1,psic:0.5")
    o.add_argument("--budget", type=finite, default=0.0, help="energy budget: W <= BUDGET J on every track")
    o.add_argument("--method", default="SLSQP", choices=["SLSQP", "trust-constr", "auglag"])
    o.add_argument("--maxiter", type=positive_int, default=200)
    o.add_argument("--validate", default=None,
                   help="tracks not used in the optimisation to check the optimum on (default: the other bundled "
                        "tracks; 'none' to skip)")
    o.add_argument("--out", help="folder for optimize.json, checkpoint.json, history.csv, convergence.png")
    o.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.json")
    o.add_argument("--quiet", action="store_true", help="no per-iteration progress on stderr")
    o.add_argument("--force", action="store_true", help="overwrite a finished (or unfinished) run in --out")
    o.set_defaults(func=run)


def run(args) -> int:
    p = vehicle(args)
    names = [n.strip() for n in args.tracks.split(",") if n.strip()]
    if not names:
        raise ValueError("--tracks: give at least one track (bundled name or CSV path)")
    tracks = [resolve_track(n) for n in names]
    if args.validate is None:
        vnames = default_validation(names)
    elif args.validate.strip().lower() == "none":
        vnames = []
    else:
        vnames = [n.strip() for n in args.validate.split(",") if n.strip()]
    validate = [resolve_track(n) for n in vnames]

    def progress(e):
        if not args.quiet:
            print(f"  iter {e['iteration']:3d}: objective {e['objective']:.6f}, max violation "
                  f"{e['max_violation']:.2e} ({e['seconds']:.1f} s)", file=sys.stderr, flush=True)

    try:
        res = run_codesign(tracks, p, actuator_model=args.actuator, eta=args.eta, mu=args.mu, vary=args.vary,
                           bounds=args.bounds, objective=args.objective, budget=args.budget, method=args.method,
                           maxiter=args.maxiter, validate=validate, out=args.out, resume=args.resume,
                           progress=progress, actuator=actuator(args), force=args.force)
    except KeyboardInterrupt:
        where = f"; resume with --resume --out {args.out}" if args.out else " (no --out: nothing saved)"
        print(f"railsusp: optimize interrupted{where}", file=sys.stderr)
        return 130
    except (OptimizationError, RuntimeError, FloatingPointError) as exc:
        print(f"railsusp: error: {exc}", file=sys.stderr)
        return 3
    for t in tracks:
        res["per_track"][t.name]["track"] = track_meta(t)
    emit(res, args.json, summary_text(res))
    return 0
