"""``railsusp optimize``: constrained co-design at zero net energy, with checkpoints."""

from __future__ import annotations

import sys

import numpy as np

from ..design import OptimizationError
from ..studies import (default_validation, ensemble_text, parse_ensemble, run_codesign, run_design_map, run_ensemble,
                       run_spectral_design, spectral_text, summary_text)
from ..track import resolve_track
from ._common import (actuator, emit, finite, json_parent, nonneg_int, parse_band, positive, positive_int, track_meta,
                      unit_interval, vehicle, vehicle_parent)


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
    m = o.add_argument_group("design map (best design over an (eta, mu) grid, by continuation on one variable)")
    m.add_argument("--design-map", nargs="+", metavar="AXIS=LO:HI:N", default=None,
                   help="e.g. eta=0.05:0.5:50 mu=0:0.5:50 (ideal actuator: the map is y*(r), r = (1-mu)(1-eta)/(1+eta)); "
                        "electromechanical/eq17: mu=LO:HI:N only; writes design_map.csv/.json/.png into --out")
    m.add_argument("--check-points", type=nonneg_int, default=0,
                   help="solve this many random grid points again by independent optimisations and compare")
    m.add_argument("--seed", type=nonneg_int, default=0, help="seed of the --check-points choice")
    m.add_argument("--map-nodes", type=positive_int, default=17, help="initial continuation nodes (>= 2)")
    m.add_argument("--map-tol", type=positive, default=2e-5,
                   help="relative interpolation error every midpoint check must meet")
    e = o.add_argument_group("robust design over a track class (seeded synthetic realisations)")
    e.add_argument("--ensemble", default=None, metavar="PSD:realisations=N:length=L[:rms=MM:band=LMIN:LMAX]",
                   help="optimise over N realisations at once (e.g. german-low:realisations=16:length=2500; "
                        "default rms 1 mm, band 3:80 m); replaces --tracks; writes ensemble.json, robustness.csv")
    e.add_argument("--ensemble-constraint", default="all", metavar="all|quantile:Q",
                   help="W <= 0 on every realisation (all), or on the Gaussian Q-quantile of W/(E+ + |E-|)")
    e.add_argument("--validate-realisations", type=positive_int, default=64,
                   help="fresh realisations (never used in the optimisation) the designs are checked on")
    f = o.add_argument_group("spectral mode (expected ride and work ratio of a track PSD, no simulation)")
    f.add_argument("--domain", default="time", choices=["time", "spectral"],
                   help="spectral: optimise the expected y_ca at E[W] <= 0 for --psd, then check the design on "
                        "--check-realisations seeded tracks of that class")
    f.add_argument("--psd", default="german-low", help="german-low|german-high|fra-1..fra-6 (spectral mode)")
    f.add_argument("--rms", type=positive, default=1.0, help="track RMS in the band, mm (spectral mode)")
    f.add_argument("--band", type=parse_band, default=(3.0, 80.0), help="wavelength band LMIN:LMAX, m (spectral mode)")
    f.add_argument("--points", type=positive_int, default=600, help="frequency points (spectral mode)")
    f.add_argument("--energy-margin", type=finite, default=0.0,
                   help="require E[W] / (E+ + |E-|) <= -M, 0 <= M < 1 (spectral mode; default 0: E[W] <= 0): margin "
                        "for the scatter of sampled realisations around the expected ratio")
    f.add_argument("--check-realisations", type=positive_int, default=16,
                   help="time-domain check of the spectral design on this many realisations")
    f.add_argument("--check-length", type=positive, default=2500.0, help="length of each realisation, m")
    o.set_defaults(func=run)


def _study(args, label: str, call, text) -> int:
    """Run ``call(progress)`` with progress lines on stderr (unless --quiet); Ctrl-C exits 130, a numerical
    failure 3 with a one-line message; the result is printed by ``text`` (or as JSON)."""
    def progress(msg):
        if not args.quiet:
            print(f"  {msg}", file=sys.stderr, flush=True)

    try:
        res = call(progress)
    except KeyboardInterrupt:
        print(f"railsusp: {label} interrupted (nothing written)", file=sys.stderr)
        return 130
    except (OptimizationError, RuntimeError, FloatingPointError) as exc:
        print(f"railsusp: error: {exc}", file=sys.stderr)
        return 3
    emit(res, args.json, text(res))
    return 0


def _map_text(res: dict) -> str:
    obj = np.asarray([[np.nan if v is None else v for v in row] for row in res["objective"]], dtype=float)
    lines = [f"design map ({res['actuator_model']}, {', '.join(res['tracks'])}): {obj.shape[0]} x {obj.shape[1]} "
             f"(eta, mu) points from {res['solves']} SLSQP solves along {res['axis']} in {res['map_seconds']:.1f} s",
             f"best objective {np.nanmin(obj):.4f} .. {np.nanmax(obj):.4f}; measured interpolation error <= "
             f"{res['interpolation_error_bound']:.2e} (relative); {res['directly_solved_points']} points solved "
             f"directly, {res['infeasible_points']} infeasible"]
    if res["independent_checks"]:
        failed = sum(c["relative_difference"] is None for c in res["independent_checks"])
        worst = res["independent_checks_max_relative_difference"]
        lines.append(f"independent optimize at {len(res['independent_checks'])} random grid points: max relative "
                     f"difference " + ("-" if worst is None else f"{worst:.2e}")
                     + (f", {failed} without a converged optimum" if failed else "")
                     + f" ({res['seconds'] - res['map_seconds']:.1f} s)")
    if res.get("note"):
        lines.append(f"note: {res['note']}")
    return "\n".join(lines) + "\n"


def _design_map(args, p, tracks) -> int:
    if args.resume:
        raise ValueError("--design-map: --resume is not supported (a map takes seconds; run it again)")
    if args.budget != 0.0:
        raise ValueError(f"--design-map needs --budget 0 (got {args.budget:g} J): only W <= 0 reduces to A+/A- <= r")
    if args.method != "SLSQP":
        raise ValueError("--design-map: the continuation uses SLSQP (drop --method)")
    return _study(args, "design map", lambda progress: run_design_map(
        tracks, p, actuator_model=args.actuator, eta=args.eta, mu=args.mu, vary=args.vary, bounds=args.bounds,
        objective=args.objective, actuator=actuator(args), axes=args.design_map, out=args.out, force=args.force,
        check_points=args.check_points, seed=args.seed, nodes=args.map_nodes, tol=args.map_tol, progress=progress),
        _map_text)


def _ensemble(args, p) -> int:
    if args.actuator != "ideal":
        raise ValueError("--ensemble: the ideal actuator only (eq 14 with --eta, --mu)")
    if args.budget != 0.0:
        raise ValueError(f"--ensemble needs --budget 0 (got {args.budget:g} J)")
    if args.design_map is not None:
        raise ValueError("--ensemble and --design-map: one at a time")
    tc = parse_ensemble(args.ensemble)
    return _study(args, "ensemble design", lambda progress: run_ensemble(
        tc, p, eta=args.eta, mu=args.mu, vary=args.vary, bounds=args.bounds, objective=args.objective,
        constraint=args.ensemble_constraint, validation=args.validate_realisations, out=args.out, force=args.force,
        progress=progress, maxiter=args.maxiter), ensemble_text)


def _spectral(args, p) -> int:
    if args.actuator != "ideal":
        raise ValueError("--domain spectral: the ideal actuator only (eq 14 with --eta, --mu)")
    if args.budget != 0.0:
        raise ValueError(f"--domain spectral needs --budget 0 (got {args.budget:g} J)")
    return _study(args, "spectral design", lambda progress: run_spectral_design(
        args.psd, p, rms_mm=args.rms, band_m=args.band, eta=args.eta, mu=args.mu, vary=args.vary, bounds=args.bounds,
        objective=args.objective, points=args.points, check=args.check_realisations, length_m=args.check_length,
        out=args.out, force=args.force, progress=progress, maxiter=args.maxiter, energy_margin=args.energy_margin),
        spectral_text)


def run(args) -> int:
    p = vehicle(args)
    if args.domain == "spectral":
        if args.ensemble is not None or args.design_map is not None:
            raise ValueError("--domain spectral: without --ensemble or --design-map")
        return _spectral(args, p)
    if args.energy_margin != 0.0:
        raise ValueError("--energy-margin: spectral mode only (--domain spectral); in the time domain use --budget "
                         "or --ensemble-constraint")
    if args.ensemble is not None:
        return _ensemble(args, p)
    names = [n.strip() for n in args.tracks.split(",") if n.strip()]
    if not names:
        raise ValueError("--tracks: give at least one track (bundled name or CSV path)")
    tracks = [resolve_track(n) for n in names]
    if args.design_map is not None:  # a map has no validation tracks
        return _design_map(args, p, tracks)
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
