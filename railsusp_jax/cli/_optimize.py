"""``railsusp optimize``: constrained co-design at zero net energy, with checkpoints."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from ..design import (SLSQP, AugmentedLagrangian, CoDesignProblem, DesignSpace, ElectromechanicalActuator,
                      Eq17Actuator, IdealActuator, JourneyProblem, Limits, OptimizationError, ScheduleSpace,
                      SpectralProblem, Store, TrustConstr)
from ..design._journey import JOURNEY_FTOL
from ..model import ActuatorParams, dump_config
from ..studies import (run_codesign, run_design_map, run_ensemble, run_journey_design, run_robust_journeys,
                       run_spectral_design)
from ..studies._robust_journey import curve_table, default_knots
from ..studies._ensemble import TrackClass
from ..track import BUNDLED, PSD_NAMES, load_route, resolve_track
from .._fileio import atomic_write_text
from ._common import (INPUTS_KEY, SPECTRAL_BAND_M, actuator, emit, finite, gain_echo, inputs_echo, json_parent, psd_source,
                      nonneg, nonneg_int, parse_band, positive, positive_int, tool_echo, track_meta, unit_interval, vehicle,
                      vehicle_parent, weights)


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
    o.add_argument("--lateral-acceleration", type=nonneg, default=1.0, metavar="M_S2",
                   help="steady lateral acceleration in curves on car body and bogies, m/s^2 (default 1.0: 153 mm "
                        "cant deficiency): the settled secondary stroke plus the peak dynamic stroke must stay "
                        "within 60 mm; 0 drops the curving constraint (docs/conventions.md)")
    o.add_argument("--method", default="SLSQP", choices=["SLSQP", "trust-constr", "auglag"])
    o.add_argument("--maxiter", type=positive_int, default=200)
    o.add_argument("--validate", default=None,
                   help="tracks not used in the optimisation to check the optimum on (default: the other bundled "
                        "tracks where --tracks are bundled, none for your own files; 'none' to skip)")
    o.add_argument("--out", help="folder for optimize.json, checkpoint.json, history.csv, convergence.png")
    o.add_argument("--resume", action="store_true", help="continue from OUT/checkpoint.json (in place)")
    o.add_argument("--quiet", action="store_true", help="no per-iteration progress on stderr")
    o.add_argument("--force", action="store_true",
                   help="replace a finished (or unfinished) run in --out, only once the new run finishes (and an "
                        "existing --write-config file)")
    o.add_argument("--write-config", metavar="FILE.toml", default=None,
                   help="write the optimum as a TOML config ([vehicle], [actuator], [controller] rho1..rho4, every "
                        "float exact) that --config reads back: `simulate --config FILE.toml --controller lqr` on "
                        "the same track reproduces its ride and exact W (not with --design-map)")
    r = o.add_argument_group("journey (a route at its own speeds: the LQR weights scheduled in speed)")
    r.add_argument("--route", default=None, metavar="ROUTE.toml|NAME",
                   help="design for a route (a route file or a bundled route: paddington_bristol, stress_route, "
                        "branch_line): "
                        "K_o at every speed, K_o's family, the best single design and the scheduled design, each "
                        "checked by simulating the journey; the journey's net W <= --budget (ideal actuator)")
    r.add_argument("--schedule", default=None, metavar="V1,V2,...",
                   help="speed knots of the schedule in m/s (log-weights piecewise linear between them; default: "
                        "the route's lowest, middle and highest speed)")
    r.add_argument("--worst-segment", action="store_true",
                   help="minimise the worst segment's y_ca instead of the journey's (RMS over the running time)")
    r.add_argument("--robust", default=None, metavar="Q1,Q2,...",
                   help="robust journeys: for each share Q (0.5..0.999) the schedule self-powered on a share Q of the "
                        "route's journeys with confidence 0.95 (normal tolerance bound over --journeys training "
                        "journeys: each segment's track a synthetic realisation of its class, every speed x a "
                        "--speed-scatter level), checked on --fresh journeys beside K_o's family and the best "
                        "single design at the same bound (e.g. 0.9,0.95,0.99; knots: --schedule, default the "
                        "lowest and highest speed)")
    r.add_argument("--journeys", type=int, default=None, metavar="N",
                   help="training journeys of --robust (>= 20; default 24)")
    r.add_argument("--fresh", type=int, default=None, metavar="N", help="fresh journeys of --robust (default 64)")
    r.add_argument("--speed-scatter", type=float, default=None, metavar="S",
                   help="--robust: journeys run at 1 +- S of the route's speeds (0..0.49; default 0.1) ...")
    r.add_argument("--speed-levels", type=int, default=None, metavar="L",
                   help="... in L levels evenly spread (default 3: -S, 0, +S; one compiled program per level)")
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
    e.add_argument("--ensemble", default=None,
                   metavar="PSD:realisations=N:length=L[:rms=MM:band=LMIN:LMAX] | FILE.csv:realisations=N[:...]",
                   help="optimise over N realisations at once (e.g. german-low:realisations=16:length=2500; "
                        "default rms 1 mm, band 3:70 m); or over N realisations with the Welch PSD of a track FILE "
                        "(its own RMS in the band and its length unless given) and the file itself (W <= 0 on it); "
                        "replaces --tracks; writes ensemble.json, robustness.csv, per_realisation.csv")
    e.add_argument("--ensemble-constraint", default="all", metavar="all|quantile:Q[:beta=B][:method=M]|gaussian:Q",
                   help="W <= 0 on every realisation (all); on a share >= Q of the class with confidence 1 - B "
                        "(quantile:Q, default B 0.05), by the normal tolerance bound mean + k sd of W/(E+ + |E-|) "
                        "<= 0 (method=normal, the default; at least 20 realisations; the normality is checked and "
                        "reported) or distribution-free, W/(E+ + |E-|) <= 0 on all but r training realisations, r "
                        "from the binomial bound (method=scenario; at least 59 realisations for 0.95, 299 for "
                        "0.99); or mean + z_Q sd of W/(E+ + |E-|) <= 0 (gaussian:Q, no guarantee)")
    e.add_argument("--validate-realisations", type=positive_int, default=64,
                   help="fresh realisations (never used in the optimisation) the designs are checked on")
    f = o.add_argument_group("spectral mode (expected ride and work ratio of a track PSD, no simulation)")
    f.add_argument("--domain", default="time", choices=["time", "spectral"],
                   help="spectral: optimise the expected y_ca at E[W] <= 0 for --psd, then check the design on "
                        "--check-realisations seeded tracks of that class")
    f.add_argument("--psd", default="german-low",
                   help="german-low|german-high|fra-1..fra-6 or a track FILE (its Welch PSD; spectral mode)")
    f.add_argument("--rms", type=positive, default=None,
                   help="track RMS in the band, mm (spectral mode; default 1.0 for a standard PSD, a file's own level)")
    f.add_argument("--band", type=parse_band, default=SPECTRAL_BAND_M,
                   help="wavelength band LMIN:LMAX, m (spectral mode; default %(default)s, as `spectral`)")
    f.add_argument("--points", type=positive_int, default=600, help="frequency points (spectral mode)")
    f.add_argument("--energy-margin", type=finite, default=0.0,
                   help="require E[W] / (E+ + |E-|) <= -M, 0 <= M < 1 (spectral mode; default 0: E[W] <= 0): margin "
                        "for the scatter of sampled realisations around the expected ratio")
    f.add_argument("--check-realisations", type=positive_int, default=16,
                   help="time-domain check of the spectral design on this many realisations")
    f.add_argument("--check-length", type=positive, default=2500.0, help="length of each realisation, m")
    o.set_defaults(func=run)


def echo_of(args, p, tracks=(), **more) -> dict:
    """The ``inputs`` block of an optimisation: the vehicle, the actuator the design starts from (Table VI or
    --config [actuator]; the ideal/eq17 model's name), the start (or fixed) LQR weights and their gain, eta
    and mu, the tracks and the options."""
    act = (actuator(args) or ActuatorParams()) if args.actuator == "electromechanical" else args.actuator
    return inputs_echo(args, p=p, act=act, rho=weights(args), tracks=tracks,
                       eta=args.eta if args.actuator == "ideal" else None, mu=args.mu, **more)


def _study(args, label: str, call, text, inputs: dict | None = None, p=None) -> int:
    """Run ``call(progress, annotate)`` with progress lines on stderr (unless --quiet); Ctrl-C exits 130, a
    numerical failure 3 with a one-line message; ``annotate`` adds the ``inputs`` echo (and the optimum's gain)
    to the result before the study writes its files; the result is printed by ``text`` (or as JSON) and, with
    --write-config, the optimum's weights written for the vehicle ``p``."""
    def progress(msg):
        if not args.quiet:
            print(f"  {msg}", file=sys.stderr, flush=True)

    def annotate(res):  # before the study writes its files: they carry the echo too
        if inputs is not None:
            res[INPUTS_KEY] = inputs
        if p is not None and "design" in res:  # ensemble, spectral (one optimum; a design map passes no p)
            res["optimum_K"] = gain_echo(p, [res["design"][k] for k in ("rho1", "rho2", "rho3", "rho4")])

    try:
        res = call(progress, annotate)
    except KeyboardInterrupt:
        print(f"railsusp: {label} interrupted (nothing written)", file=sys.stderr)
        return 130
    except (OptimizationError, RuntimeError, FloatingPointError) as exc:
        print(f"railsusp: error: {exc}{_advice(exc, args)}", file=sys.stderr)
        return 3
    if p is not None and "design" in res and getattr(args, "write_config", None) is not None:
        write_config(args, p, actuator(args) or ActuatorParams(),
                     [res["design"][k] for k in ("rho1", "rho2", "rho3", "rho4")], res)
    emit(res, args.json, text(res))
    return 0


def _map_text(res: dict) -> str:
    obj = np.asarray([[np.nan if v is None else v for v in row] for row in res["objective"]], dtype=float)
    lines = [f"design map ({res['actuator_model']}, {', '.join(res['tracks'])}): {obj.shape[0]} x {obj.shape[1]} "
             f"(eta, mu) points from {res['solves']} SLSQP solves along {res['axis']} in {res['map_seconds']:.1f} s",
             f"best objective {np.nanmin(obj):.4f} .. {np.nanmax(obj):.4f}; measured interpolation error <= "
             f"{res['interpolation_error_bound']:.2e} (relative); {res['directly_solved_points']} points solved "
             f"directly, {res['infeasible_points']} infeasible"]
    cv, facts = res.get("curving"), res.get("point_facts")
    if cv and facts:
        nb = sum(bool(v) for row in facts["at_bound"] for v in row)
        worst = cv["max_curving_stroke_mm"]
        lines.append(f"curving (steady {cv['lateral_acceleration_m_s2']:g} m/s^2"
                     + ("" if cv["constrained"] else ", not constrained") + "): largest settled + peak dynamic "
                     f"stroke " + ("-" if worst is None else f"{worst:.2f}") + f" mm (limit "
                     f"{cv['stroke_limit_mm']:g} mm); {nb} points with a design variable at its bound")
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


def parse_axis(spec: str) -> tuple[str, np.ndarray]:
    """'eta=0.05:0.5:50' -> ('eta', 50 values from 0.05 to 0.5 inclusive); 'mu=0.1' -> one value."""
    name, sep, rng = spec.partition("=")
    name = name.strip()
    if not sep or name not in ("eta", "mu"):
        raise ValueError(f"--design-map: {spec!r} is not eta=LO:HI:N or mu=LO:HI:N")
    parts = rng.split(":")
    try:
        if len(parts) == 1:
            vals = np.array([float(parts[0])])
        elif len(parts) == 3:
            lo, hi, n = float(parts[0]), float(parts[1]), int(parts[2])
            if n < 1 or n > 1000:
                raise ValueError
            if not lo <= hi:
                raise ValueError
            vals = np.linspace(lo, hi, n)
        else:
            raise ValueError
    except ValueError:
        raise ValueError(f"--design-map: {spec!r}: expected {name}=LO:HI:N with LO <= HI and 1 <= N <= 1000, "
                         f"or {name}=VALUE") from None
    if not np.all(np.isfinite(vals)) or vals.min() < 0 or vals.max() >= 1:
        raise ValueError(f"--design-map: {name} values must lie in [0, 1), got {spec!r}")
    return name, vals


def parse_ensemble(spec: str) -> TrackClass:
    """'german-low:realisations=16:length=2500[:rms=1:band=3:70]' -> TrackClass (checked by its rules: the
    plausibility rules of track data, a length beyond the fade-in); 'FILE.csv:realisations=N[:length=L...]'
    -> the class of a measured file (its Welch PSD, its own RMS and length unless given; the file is
    constrained too)."""
    tokens = [t.strip() for t in spec.split(":")]
    psd, items = tokens[0], []
    for t in tokens[1:]:
        if "=" in t or not items:
            items.append(t)
        else:  # band=3:70 - the upper wavelength follows its own colon
            items[-1] += ":" + t
    measured = psd not in PSD_NAMES and (Path(psd).exists() or psd.lower().endswith(".csv"))
    if psd not in PSD_NAMES and not measured:
        raise ValueError(f"--ensemble: unknown PSD {psd!r}; expected one of {', '.join(PSD_NAMES)} or a track "
                         "FILE.csv")
    kw = {}
    for it in items:
        key, _, val = it.partition("=")
        try:
            if key == "realisations":
                kw["realisations"] = int(val)
                if not 2 <= kw["realisations"] <= 1024:
                    raise ValueError
            elif key == "length":
                kw["length_m"] = float(val)
                if not 0 < kw["length_m"] <= 1e6:
                    raise ValueError
            elif key == "rms":
                kw["rms_mm"] = float(val)
                if not 0 < kw["rms_mm"] < np.inf:
                    raise ValueError
            elif key == "band":
                lo, hi = (float(v) for v in val.split(":"))
                if not 0.5 <= lo < hi <= 1e4:
                    raise ValueError
                kw["band_m"] = (lo, hi)
            else:
                raise ValueError(f"--ensemble: unknown key {key!r}; expected realisations, length, rms, band")
        except ValueError as e:
            if str(e).startswith("--ensemble"):
                raise
            raise ValueError(f"--ensemble: {it!r}: expected realisations=2..1024, length=(0, 1e6] (m), "
                             "rms=(0, 50] (mm), band=LMIN:LMAX with 0.5 <= LMIN < LMAX <= 1e4 (m)") from None
    if measured:
        if "realisations" not in kw:
            raise ValueError("--ensemble: give FILE.csv:realisations=N (optionally :length=L:rms=MM:band=LMIN:LMAX)")
        track = resolve_track(psd)  # the strict loader: a one-line error naming the file and line
        try:
            return TrackClass.from_track(track, kw["realisations"], kw.get("length_m"), kw.get("rms_mm"),
                                         kw.get("band_m", SPECTRAL_BAND_M))
        except ValueError as e:
            raise ValueError(f"--ensemble: {spec!r}: {e}") from None
    if "realisations" not in kw or "length_m" not in kw:
        raise ValueError("--ensemble: give PSD:realisations=N:length=L (optionally :rms=MM:band=LMIN:LMAX)")
    try:
        return TrackClass(psd, **kw)
    except ValueError as e:
        raise ValueError(f"--ensemble: {spec!r}: {e}") from None


def summary_text(res: dict) -> str:
    d = res["design"]
    warn = "" if res["solver"]["success"] else (f"WARNING: the solver stopped without convergence "
                                                 f"({res['solver']['message']}); the point is feasible\n")
    lines = [f"{warn}optimum ({res['solver']['method']}, {res['solver']['iterations']} iterations, "
             f"{res['solver']['seconds']:.1f} s): objective {res['objective']:.4f}",
             *baseline_lines(res),
             "design: " + ", ".join(f"{k} = {v:.5g}" for k, v in d.items()),
             "active constraints: " + (", ".join(res["active"]) or "none")
             + (f"; at bounds: {', '.join(res['at_bounds'])}" if res["at_bounds"] else ""),
             f"KKT residual {res['kkt_residual']:.2e}"]
    for name, t in res["per_track"].items():
        lines.append(f"  {name}: y_ca {t['ride']['yca']:.2f} mm/s^2 ({t['improvement_over_passive_pct']['yca']:.1f} % "
                     f"below passive), W {t['W_J']:+.3f} J")
    for name, t in res.get("robustness", {}).items():
        lines.append(f"  unseen {name}: y_ca {t['ride']['yca']:.2f} mm/s^2, W {t['W_J']:+.3f} J "
                     f"(paper design {t['paper_design']['W_J']:+.3f} J)")
    if res.get("note"):
        lines.append(f"note: {res['note']}")
    return "\n".join(lines) + "\n"


def _versus(res: dict, key: str, what: str) -> str:
    b, imp = res["baselines"][key], res[f"improvement_vs_{key}_percent"]
    if b["objective_mm_s2"] is None:
        return f"  vs {what}: none found ({b['message']})"
    W = list(b["W_J"].values())
    w = f"W {W[0]:+.3f} J" if len(W) == 1 else f"max W {max(W):+.3f} J over {len(W)} tracks"
    state = "meets the constraints" if b["feasible"] else f"violates them by {b['max_violation']:.3g}"
    return (f"  vs {what} (rho4 {b['rho4']:.4g} N^-2, {w}, {state}): {b['objective_mm_s2']:.4f}; the optimum is "
            f"{abs(imp):.2f} % {'lower' if imp >= 0 else 'higher'}")


def baseline_lines(res: dict) -> list:
    """The optimum against K_o's family held to the same constraints (the fair baseline) and K_o as it is."""
    if "baselines" not in res:
        return []
    return [_versus(res, "paper_family", "K_o's family held to the same constraints"),
            _versus(res, "paper_K_o", "the paper's K_o as it is")]


def ensemble_text(res: dict) -> str:
    v = res["validation"]
    e, s = v["ensemble"], v["single_realisation"]
    tc = res["track_class"]
    return (f"ensemble design over {tc['realisations']} realisations of {tc['psd']} ({tc['length_m']:g} m, "
            f"{res['energy_constraint']}): objective {res['objective']:.4f} ({res['solver']['iterations']} iterations, "
            f"{res['solver']['seconds']:.1f} s)\n"
            "design: " + ", ".join(f"{k} = {x:.5g}" for k, x in res["design"].items()) + "\n"
            f"on {e['realisations']} fresh realisations: ensemble self-powered on {e['self_powered']} "
            f"({100 * e['self_powered_share']:.1f} %, worst W {e['worst_W_J']:+.2f} J), single-realisation optimum on "
            f"{s['self_powered']} ({100 * s['self_powered_share']:.1f} %, worst W {s['worst_W_J']:+.2f} J); ride cost "
            f"{e['ride_cost_over_single_pct']:+.2f} % over the single-realisation optimum\n"
            + "".join(line + "\n" for line in baseline_lines(res)) + _file_text(res)
            + _chance_text(res) + f"note: {res['note']}\n")


def _file_text(res: dict) -> str:
    """The measured file's line of an ensemble from a file: W and ride of the ensemble design and K_o on it."""
    f = res.get("measured_file")
    if not f:
        return ""
    e, k = f["ensemble"], f["paper_K_o"]
    return (f"on the measured file {res['track_class']['measured_file']['path']}: ensemble W {e['W_J']:+.2f} J "
            f"({'self-powered' if e['self_powered'] else 'SPENDS'}), y_ca {e['yca_mm_s2']:.4f} mm/s^2; K_o W "
            f"{k['W_J']:+.2f} J, y_ca {k['yca_mm_s2']:.4f} mm/s^2\n")


def _chance_text(res: dict) -> str:
    """The chance constraint's lines: method and training count, the share check, K_o's family member."""
    c, e = res.get("chance_constraint", {}), res["validation"]["ensemble"]
    lines = []
    if "allowed_violations" in c:
        lines.append(f"chance constraint: Q {c['Q']:g} at confidence {c['confidence']:g} from {c['realisations']} "
                     f"training realisations (may spend on {c['allowed_violations']}, spends on "
                     f"{c['training_violations']}; rank correlation with K_o {c['rank_correlation_with_K_o']:.3f})")
    if "tolerance_factor" in c:
        lines.append(f"chance constraint: Q {c['Q']:g} at confidence {c['confidence']:g} from {c['realisations']} "
                     f"training realisations (normal tolerance bound mean + {c['tolerance_factor']:.3f} sd <= 0; "
                     f"Shapiro-Wilk p {c['shapiro_wilk_p']:.3f}; spends on {c['training_violations']}, binomial p "
                     f"{c['violations_binomial_p']:.3f}; rank correlation with K_o {c['rank_correlation_with_K_o']:.3f})")
        if not c["assumption_holds"]:
            lines.append(f"advice: more training realisations spend than Q {c['Q']:g} allows (binomial p "
                         f"{c['violations_binomial_p']:.3g} < beta {c['beta']:g}): W is not normal enough over "
                         "this class; use --ensemble-constraint quantile:Q:method=scenario")
    if "meets_target" in e:
        lines.append(f"share check: {e['self_powered']}/{e['realisations']} fresh, one-sided 99 % lower bound "
                     f"{e['clopper_pearson_lower_99']:.3f}; Q {e['target_share']:g} needs >= {e['count_needed_at_1pct']}"
                     f": {'met' if e['meets_target'] else 'NOT met'}")
    fam = res.get("paper_family_at_delivered_share")
    if fam:
        lines.append(f"K_o's family at the same fresh share (rho4 = {fam['rho4']:.4g}, tuned on the fresh set): "
                     f"y_ca {fam['mean_yca_mm_s2']:.4f} mm/s^2; ensemble {fam['ensemble_ride_vs_member_pct']:+.2f} %"
                     + ("" if fam["meets_other_constraints"] else
                        f" (that member misses the other constraints by {fam['other_constraints_max_violation']:.3g}: "
                        "not a buildable comparison)"))
    return "".join(s + "\n" for s in lines)


def spectral_text(res: dict) -> str:
    c = res["time_domain_check"]
    s = c["spectral"]
    w = res["warm_start"]
    return (f"spectral optimum ({res['psd']}, RMS {res['rms_mm']:g} mm, band {res['band_m'][0]:g}-{res['band_m'][1]:g} m): "
            f"expected y_ca {res['objective']:.4f} mm/s^2 at "
            + (f"E[W] / (E+ + |E-|) <= -{res['energy_margin']:g}" if res.get("energy_margin") else "E[W] <= 0")
            + f" ({res['iterations']} iterations, "
            f"{res['seconds']:.2f} s)\n"
            "design: " + ", ".join(f"{k} = {x:.5g}" for k, x in res["design"].items()) + "\n"
            f"time domain, {c['realisations']} realisations of {c['length_m']:g} m: mean y_ca {s['mean_yca_mm_s2']:.3f} "
            f"({100 * c['yca_relative_difference']:+.2f} % vs expected), self-powered on {s['self_powered']}/"
            f"{s['realisations']}, mean W/(E+ + |E-|) {s['W_ratio_mean']:+.4f} (sd {s['W_ratio_std']:.4f}), worst W "
            f"{s['worst_W_J']:+.2f} J\n"
            f"as a warm start on {w['track']}: {w['from_spectral']['iterations']} iterations "
            f"({w['from_spectral']['seconds']:.1f} s) vs {w['from_paper_K_o']['iterations']} from K_o "
            f"({w['from_paper_K_o']['seconds']:.1f} s), objective {w['from_spectral']['objective']:.5f} vs "
            f"{w['from_paper_K_o']['objective']:.5f}\nnote: {res['note']}\n")
ACTUATORS = {"ideal": lambda args: IdealActuator(eta=args.eta), "eq17": lambda args: Eq17Actuator(),
             "electromechanical": lambda args: ElectromechanicalActuator()}
SOLVERS = {"SLSQP": SLSQP, "trust-constr": TrustConstr}


def solver_of(args):
    """The solver object of --method (--maxiter for the scipy ones)."""
    if args.method == "auglag":
        return AugmentedLagrangian()
    return SOLVERS[args.method](maxiter=args.maxiter, strict=False)


def space_of(args) -> DesignSpace:
    """The design space of --vary and --bounds, from --config's [actuator] and [controller] (start and fixed values)."""
    return DesignSpace.from_spec(args.vary, actuator(args), args.bounds, rho=weights(args))


def problem_of(args, p, tracks, **kw) -> CoDesignProblem:
    """The co-design problem the options describe."""
    return CoDesignProblem(tuple(tracks), p, space_of(args), ACTUATORS[args.actuator](args), Store(mu=args.mu),
                           objective=args.objective, limits=limits_of(args), **kw)


def _advice(exc, args) -> str:
    """The command line's advice on an infeasible optimisation (the library names constraints, not options)."""
    a = getattr(args, "lateral_acceleration", 0.0)
    if "infeasible" in str(exc) and a > 0:
        return (f" (the curving constraint is on, at --lateral-acceleration {a:g} m/s^2 = {a / 9.81 * 1500:.0f} mm "
                "cant deficiency: set the line's largest D as a = 9.81 D / 1500 mm, free more variables (--vary), "
                "or --lateral-acceleration 0 to see the design without it)")
    return ""


def limits_of(args) -> Limits:
    """The constraint limits the options set (the curving case's lateral acceleration)."""
    return Limits(lateral_acceleration_m_s2=args.lateral_acceleration)


def _design_map(args, p, tracks) -> int:
    if args.resume:
        raise ValueError("--design-map: --resume is not supported (a map takes seconds; run it again)")
    if args.budget != 0.0:
        raise ValueError(f"--design-map needs --budget 0 (got {args.budget:g} J): only W <= 0 reduces to A+/A- <= r")
    if args.method != "SLSQP":
        raise ValueError("--design-map: the continuation uses SLSQP (drop --method)")
    grid = {"eta": np.array([args.eta]), "mu": np.array([args.mu])}
    for spec in args.design_map:
        name, vals = parse_axis(spec)
        grid[name] = vals
    if args.actuator != "ideal" and any(s.strip().startswith("eta") for s in args.design_map):
        raise ValueError(f"--design-map: the {args.actuator} actuator's energy W = E+ - (1 - mu) E- does not "
                         "depend on eta; give mu=LO:HI:N only")
    problem = problem_of(args, p, tracks)
    return _study(args, "design map", lambda progress, annotate: run_design_map(
        problem, grid["eta"], grid["mu"], out=args.out, force=args.force, check_points=args.check_points,
        seed=args.seed, nodes=args.map_nodes, tol=args.map_tol, progress=progress, annotate=annotate), _map_text,
        echo_of(args, p, tracks))


def _ensemble(args, p) -> int:
    if args.resume:
        raise ValueError("--ensemble: --resume is not supported (an ensemble design is not checkpointed)")
    if args.actuator != "ideal":
        raise ValueError("--ensemble: the ideal actuator only (eq 14 with --eta, --mu)")
    if args.budget != 0.0:
        raise ValueError(f"--ensemble needs --budget 0 (got {args.budget:g} J)")
    if args.design_map is not None:
        raise ValueError("--ensemble and --design-map: one at a time")
    tc = parse_ensemble(args.ensemble)
    return _study(args, "ensemble design", lambda progress, annotate: run_ensemble(
        tc, p, space=DesignSpace.from_spec(args.vary, None, args.bounds, rho=weights(args)),
        actuator=IdealActuator(eta=args.eta),
        store=Store(mu=args.mu), objective=args.objective, limits=limits_of(args), constraint=args.ensemble_constraint,
        validation=args.validate_realisations, solver=SLSQP(maxiter=args.maxiter), out=args.out, force=args.force,
        progress=progress, annotate=annotate), ensemble_text,
        echo_of(args, p, tracks=() if tc.source is None else (tc.source,), track_class=tc.to_dict()), p)


def _spectral(args, p) -> int:
    if args.resume:
        raise ValueError("--domain spectral: --resume is not supported (a spectral design is not checkpointed)")
    if args.actuator != "ideal":
        raise ValueError("--domain spectral: the ideal actuator only (eq 14 with --eta, --mu)")
    if args.budget != 0.0:
        raise ValueError(f"--domain spectral bounds the expected energy ratio: --budget must be 0 (got {args.budget:g} J)")
    space = DesignSpace.from_spec(args.vary, None, args.bounds, rho=weights(args))
    psd, files = psd_source(args.psd)
    problem = SpectralProblem(psd, args.band, args.rms, p, space,
                              IdealActuator(eta=args.eta), Store(mu=args.mu), objective=args.objective,
                              limits=limits_of(args),
                              points=args.points, energy_margin=args.energy_margin)
    return _study(args, "spectral design", lambda progress, annotate: run_spectral_design(
        problem, check=args.check_realisations, length_m=args.check_length, solver=SLSQP(maxiter=args.maxiter),
        out=args.out, force=args.force, progress=progress, annotate=annotate), spectral_text,
        echo_of(args, p, tracks=files), p)


def parse_knots(spec: str | None, route) -> tuple:
    """--schedule V1,V2,...: increasing speeds (m/s); None: the route's lowest, middle and highest speed."""
    if spec is None:
        v = sorted({s.speed for s in route.segments})
        return tuple(sorted({v[0], round(0.5 * (v[0] + v[-1]), 1), v[-1]}))
    try:
        knots = tuple(float(x) for x in spec.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"--schedule: comma-separated speeds in m/s, got {spec!r}") from None
    if not knots or any(not (1.0 <= k <= 100.0) for k in knots) or any(b <= a for a, b in zip(knots, knots[1:])):
        raise ValueError(f"--schedule: increasing speeds in 1..100 m/s, got {spec!r}")
    return knots


def _route(args, p) -> int:
    if args.actuator != "ideal":
        raise ValueError("--route: the ideal actuator only (eq 14 with --eta, --mu: the journey check simulates it)")
    for opt, given in (("--resume", args.resume), ("--ensemble", args.ensemble is not None),
                       ("--design-map", args.design_map is not None), ("--domain spectral", args.domain == "spectral"),
                       ("--write-config", args.write_config is not None), ("--validate", args.validate is not None)):
        if given:
            raise ValueError(f"--route and {opt}: one at a time")
    route = load_route(args.route)
    if args.robust is not None:
        return _robust(args, p, route)
    knots = parse_knots(args.schedule, route)
    base = DesignSpace.from_spec(args.vary, None, args.bounds, rho=weights(args))
    problem = JourneyProblem(route, p, ScheduleSpace(base, knots), IdealActuator(eta=args.eta), Store(mu=args.mu),
                             budget=args.budget, worst_segment=args.worst_segment, limits=limits_of(args))

    return _study(args, "journey design", lambda progress, annotate: run_journey_design(
        problem, route, solver=SLSQP(maxiter=args.maxiter, tol=JOURNEY_FTOL, strict=False), out=args.out, force=args.force,
        progress=progress, callbacks=[_iteration_line(args)], annotate=annotate), journey_design_text,
        echo_of(args, p, [s.track for s in route.segments], route=str(args.route), knots_m_s=list(knots)))


def _iteration_line(args):
    """The solver callback printing one line per iteration on stderr (unless --quiet)."""
    def iteration(e):
        if not args.quiet:
            print(f"  iter {e['iteration']:3d}: objective {e['objective']:.6f}, max violation "
                  f"{e['max_violation']:.2e} ({e['seconds']:.1f} s)", file=sys.stderr, flush=True)

    return iteration


#: --robust's options and their defaults
ROBUST_DEFAULTS = {"journeys": 24, "fresh": 64, "speed_scatter": 0.1, "speed_levels": 3}


def parse_shares(spec: str) -> tuple:
    """--robust Q1,Q2,...: increasing shares in 0.5..0.999."""
    try:
        qs = tuple(float(x) for x in spec.split(",") if x.strip())
    except ValueError:
        raise ValueError(f"--robust: comma-separated shares, e.g. 0.9,0.95,0.99, got {spec!r}") from None
    if not qs or any(not (0.5 <= q <= 0.999) for q in qs) or any(b <= a for a, b in zip(qs, qs[1:])):
        raise ValueError(f"--robust: increasing shares in 0.5..0.999, got {spec!r}")
    return qs


def _robust(args, p, route) -> int:
    qs = parse_shares(args.robust)
    given = {k: getattr(args, k) for k in ROBUST_DEFAULTS}
    args.journeys, args.fresh, args.speed_scatter, args.speed_levels = (
        ROBUST_DEFAULTS[k] if v is None else v for k, v in given.items())
    if args.journeys < 20:
        raise ValueError(f"--journeys: at least 20 training journeys (the normal tolerance bound), got {args.journeys}")
    if args.fresh < 1:
        raise ValueError(f"--fresh: at least 1 fresh journey, got {args.fresh}")
    if not (0.0 <= args.speed_scatter < 0.5):
        raise ValueError(f"--speed-scatter: 0 <= S < 0.5 (a share of the route's speeds), got {args.speed_scatter:g}")
    if not (1 <= args.speed_levels <= 9):
        raise ValueError(f"--speed-levels: 1..9 (each level compiles its own program), got {args.speed_levels}")
    if args.worst_segment:
        raise ValueError("--robust and --worst-segment: one at a time (the robust objective is the mean journey y_ca)")
    knots = parse_knots(args.schedule, route) if args.schedule is not None else default_knots(route)
    base = DesignSpace.from_spec(args.vary, None, args.bounds, rho=weights(args))
    return _study(args, "robust journey design", lambda progress, annotate: run_robust_journeys(
        route, p, knots_m_s=knots, qs=qs, training=args.journeys, fresh=args.fresh, scatter=args.speed_scatter,
        levels=args.speed_levels, actuator=IdealActuator(eta=args.eta), store=Store(mu=args.mu),
        limits=limits_of(args), space=base, solver=SLSQP(maxiter=args.maxiter, tol=JOURNEY_FTOL, strict=False),
        progress=progress, callbacks=[_iteration_line(args)], out=args.out, force=args.force, annotate=annotate),
        robust_text,
        echo_of(args, p, [s.track for s in route.segments], route=str(args.route), knots_m_s=list(knots)))


def robust_text(res: dict) -> str:
    """The reliability-versus-ride curve as a table, with the scheduled design's gains."""
    j = res["journeys"]
    head = (f"robust journeys: {res['route']}, {j['training']} training and {j['fresh']} fresh journeys (synthetic "
            f"realisations of each segment's class; speeds x {', '.join(f'{f:g}' for f in j['speed_factors'])}), "
            f"confidence {1 - res['beta']:g}")
    gains = [f"Q {r['Q']:g}: scheduled vs family {_pct(r['ride_vs_family_pct'])}, vs single "
             f"{_pct(r['ride_vs_single_pct'])}, vs the family member tuned on the fresh journeys "
             f"{_pct(r['ride_vs_family_at_fresh_count_pct'])} (mean fresh y_ca; + is better)" for r in res["curve"]]
    return "\n".join([head, curve_table(res), *gains]) + "\n"


def _pct(v) -> str:
    return "-" if v is None else f"{v:+.2f} %"


def journey_design_text(res: dict) -> str:
    """The four designs of a journey as a table, with the scheduled design's gain over each."""
    names = {"K_o": "K_o at every speed", "family": "K_o's family (rho4)", "single": "best single design",
             "scheduled": f"scheduled ({', '.join(f'{v:g}' for v in res['knots_m_s'])} m/s)"}
    lines = [f"journey design: {res['route']}, eta {res['eta']:g}, mu {res['mu']:g}, W <= {res['budget_J']:g} J over "
             f"the journey; objective: {res['objective']}",
             f"{'design':34s} {'y_ca (mm/s^2)':>14s} {'W (J)':>9s} {'store min..max (J)':>20s} {'feasible':>9s}"]
    for k, d in res["designs"].items():
        if d.get("schedule") is None:
            lines.append(f"{names[k]:34s} {d['message']}")
            continue
        sim = d["simulated"]
        lines.append(f"{names[k]:34s} {d['ride']['yca']:14.3f} {d['W_J']:+9.2f} "
                     f"{sim['storage_min_J']:9.1f}..{sim['storage_max_J']:<9.1f} {'yes' if d['feasible'] else 'NO':>9s}"
                     + ("" if sim["agrees"] else "  (simulation DISAGREES)"))
    g = res["improvement_percent"]
    lines.append("scheduled vs " + ", ".join(f"{k}: {v:+.2f} %" for k, v in g.items() if v is not None)
                 + " (ride; + is better)")
    st = res.get("stability")
    if st:
        lines.append(f"stability: max Re(lambda) {st['max_real_part_1_s']:.4f} 1/s over {len(st['speeds_m_s'])} speeds "
                     f"{min(st['speeds_m_s']):g}..{max(st['speeds_m_s']):g} m/s ({'stable' if st['stable'] else 'UNSTABLE'})")
    return "\n".join(lines) + "\n"


def _validation(args, tracks) -> list:
    """The --validate tracks; by default the other bundled tracks where every --tracks is bundled, none for
    a user's files (bundled stand-ins only when asked: --validate section2,section3)."""
    if args.validate is None:
        own = {t.name for t in tracks}
        vnames = [n for n in BUNDLED if n not in own] if all(t.bundled for t in tracks) else []
    elif args.validate.strip().lower() == "none":
        vnames = []
    else:
        vnames = [n.strip() for n in args.validate.split(",") if n.strip()]
    return [resolve_track(n) for n in vnames]


def _check_write_config(args) -> None:
    """Refuse --write-config before the run where it cannot be written: a design map (many optima), an
    existing file without --force, a folder."""
    path = args.write_config
    if path is None:
        return
    if args.design_map is not None:
        raise ValueError("--write-config: a design map has an optimum per grid point, not one design")
    if Path(path).is_dir():
        raise ValueError(f"--write-config: {path} is a folder (give a file name)")
    if Path(path).exists() and not args.force:
        raise ValueError(f"--write-config: {path} exists; --force overwrites it")


def write_config(args, p, act: ActuatorParams, rho, res: dict) -> None:
    """The optimum as TOML (:func:`railsusp_jax.model.dump_config`), written atomically; its path goes into
    the result (``config_written``)."""
    track = args.tracks.split(",")[0].strip() if "per_track" in res else "TRACK"  # ensemble, spectral: a class
    em = args.actuator == "electromechanical"
    cmd = (f"railsusp simulate --config {args.write_config} --track {track} --controller lqr"
           + (" --actuator electromechanical" if em else f" --eta {args.eta!r}") + f" --mu {args.mu!r}")
    text = dump_config(p, act, [float(r) for r in rho], comments=(
        f"optimum of railsusp optimize ({args.actuator} actuator, --vary {args.vary}, objective "
        f"{res['objective']!r}), railsusp_jax {tool_echo()['version']}", f"reproduce it: {cmd}"))
    atomic_write_text(args.write_config, text)
    res["config_written"] = str(args.write_config)
    if not args.quiet:
        print(f"railsusp: wrote {args.write_config}", file=sys.stderr, flush=True)


def run(args) -> int:
    _check_write_config(args)
    p = vehicle(args)
    if args.robust is None:
        for k in ROBUST_DEFAULTS:
            if getattr(args, k) is not None:
                raise ValueError(f"--{k.replace('_', '-')}: with --route ROUTE --robust Q1,Q2,... only")
    if args.route is not None:
        return _route(args, p)
    for opt, given in (("--schedule", args.schedule is not None), ("--worst-segment", args.worst_segment),
                       ("--robust", args.robust is not None)):
        if given:
            raise ValueError(f"{opt}: with --route only (a journey's speed schedule)")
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
    validate = _validation(args, tracks)
    if args.resume and args.out is None:
        raise ValueError("--resume needs --out (the folder holding checkpoint.json)")
    problem = problem_of(args, p, tracks, budget=args.budget)

    def progress(e):
        if not args.quiet:
            print(f"  iter {e['iteration']:3d}: objective {e['objective']:.6f}, max violation "
                  f"{e['max_violation']:.2e} ({e['seconds']:.1f} s)", file=sys.stderr, flush=True)

    def annotate(res):  # before run_codesign writes optimize.json: the file carries the echo too
        for t in tracks:
            res["per_track"][t.name]["track"] = track_meta(t)
        res[INPUTS_KEY] = echo_of(args, p, [*tracks, *validate])
        x = np.asarray(res["x"], dtype=float)
        res["optimum_K"] = gain_echo(p, np.asarray(problem.space.rho_of(x)))  # the optimum's u = -K x (inputs.K: start)

    try:
        res = run_codesign(problem, solver_of(args), validate=validate, out=args.out, resume=args.resume,
                           force=args.force, callbacks=[progress], annotate=annotate)
    except KeyboardInterrupt:
        if args.out and args.force:  # the forced run was staged: the folder is as it was
            where = f"; {args.out} is left as it was (--force replaces it only when the run finishes)"
        else:
            where = f"; resume with --resume --out {args.out}" if args.out else " (no --out: nothing saved)"
        print(f"railsusp: optimize interrupted{where}", file=sys.stderr)
        return 130
    except (OptimizationError, RuntimeError, FloatingPointError) as exc:
        print(f"railsusp: error: {exc}{_advice(exc, args)}", file=sys.stderr)
        return 3
    x = np.asarray(res["x"], dtype=float)
    if args.write_config is not None:
        write_config(args, p, problem.space.actuator_of(x), np.asarray(problem.space.rho_of(x)), res)
    emit(res, args.json, summary_text(res))
    return 0


