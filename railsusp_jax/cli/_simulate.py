"""``railsusp simulate``: one case over a track (scenarios A/B/C of Section VI)."""

from __future__ import annotations

from ..control import CONTROLLERS, K_FRUGAL_RHO, SwitchingSettings
from ..model import ActuatorParams
from ..metrics import comfort_indices
from ..studies import case_json, run_case
from ..track import resolve_track
from ._export import export
from ._common import (INPUTS_KEY, actuator, emit, energy_parent, finite, inputs_echo, json_parent, positive,
                      positive_int, track_meta, vehicle, vehicle_parent, weights_parent)


def add_parser(sub):
    s = sub.add_parser("simulate", help="simulate the vehicle over a track and print ride indices",
                       parents=[vehicle_parent(), weights_parent(), energy_parent(), json_parent()])
    s.add_argument("--track", required=True, help="bundled name (section1..3) or CSV path")
    s.add_argument("--controller", default="passive", choices=["passive", "lqr", "switching", "guarded"],
                   help="passive (scenario C), lqr = K_o (B), switching = eq (18) K_o/frugal gain (A), "
                        "guarded = eq (18) plus an energy guard that keeps the store below E_th + margin (A')")
    s.add_argument("--E-ini", dest="E_ini", type=finite, default=-50.0, help="initial storage level (J)")
    s.add_argument("--E-th", dest="E_th", type=finite, default=-50.0, help="switching threshold (J)")
    s.add_argument("--hysteresis", type=positive, default=1.0, help="hysteresis band (J)")
    s.add_argument("--ramp-time", type=positive, default=0.5, help="lambda_s ramp time (s)")
    s.add_argument("--guard-margin", type=positive, default=2.0,
                   help="guarded: the store is held below E_th + margin (J)")
    s.add_argument("--guard-width", type=positive, default=1.0,
                   help="guarded: band below the ceiling over which the guard is blended in (J)")
    s.add_argument("--engine", default="auto", choices=["auto", "foh", "diffrax"])
    s.add_argument("--actuator", default="ideal", choices=["ideal", "electromechanical"],
                   help="ideal force (U = -Kx) or DC motor + ball screw with PI force loop (eq 15)")
    s.add_argument("--voltage-limit", type=positive, default=None, help="motor voltage limit (V), nonlinear option")
    s.add_argument("--current-limit", type=positive, default=None, help="motor current limit (A), nonlinear option")
    s.add_argument("--substeps", type=positive_int, default=None,
                   help="refine the 0.25 m track grid (default 1 ideal, 4 electromechanical)")
    s.add_argument("--out", default=None, help="folder for simulate.json, time_histories.csv and psd.csv (SI, the "
                   "unit ends each column name: docs/outputs.md)")
    s.add_argument("--force", action="store_true",
                   help="replace an earlier export in --out (only once the new one is written)")
    s.set_defaults(func=run)


def _text(out, args, track, p) -> str:
    r, d = out["ride"], out["deflection"]
    lines = [f"track {track.name} ({out['track']['length_km']:.2f} km, RMS {out['track']['rms_mm']:.2f} mm)"
             f"{' [synthetic stand-in]' if track.synthetic else ''}, controller {args.controller}, "
             f"V = {p.speed:g} m/s, engine {out['engine']}\n",
             f"  RMS y_c  {r['yc']:8.2f}  y_c1 {r['yc1']:8.2f}  y_c2 {r['yc2']:8.2f}  y_ca {r['yca']:8.2f}  mm/s^2\n",
             f"  RMS psi_c {r['psic']:7.2f}  theta_c {r['thetac']:7.2f}  mrad/s^2\n",
             f"  max deflection: secondary {d['secondary_max_mm']:.2f} mm, primary {d['primary_max_mm']:.3f} mm\n"]
    if "energy_electrical" in out:  # the actuator's energy first: the electrical one
        e = out["energy_electrical"]
        lines.append(f"  actuator W (electrical energy v_a i_a, mu {args.mu:g}): W {e['W']:.2f} J (E+ {e['E_plus']:.2f} J, "
                     f"E- {e['E_minus']:.2f} J)\n")
    if "energy" in out:
        e = out["energy"]
        what = ("eq (14) estimate from f_act, zdot (not the actuator's W)" if "energy_electrical" in out
                else "energy eq (14)")
        lines.append(f"  {what} (eta {args.eta:g}, mu {args.mu:g}): E+ {e['E_plus']:.2f} J, "
                     f"E- {e['E_minus']:.2f} J, W {e['W']:.2f} J\n")
    if "storage_J" in out:
        lines.append(f"  storage: final {out['final_storage_J']:.2f} J, max {out['max_storage_J']:.2f} J (E_th "
                     f"{args.E_th:g} J)" + (f", {out['switches']} switches ({out['switches_per_minute']:.1f}/min)"
                                            if "switches" in out else "") + "\n")
    if "guard" in out:
        g = out["guard"]
        lines.append(f"  guard: ceiling {g['ceiling_J']:.2f} J, active {100 * g['time_share_active']:.1f} % of the run, "
                     f"max rise above E_th {g['max_rise_above_E_th_J']:.2f} J\n")
    if "energy_electrical" in out:
        a = out["actuator"]
        lines.append(f"  equivalent eta {100 * a['equivalent_eta']:.1f} % (the eta at which eq (14) gives the "
                     f"actuator's W)\n")
        lines.append(f"  actuator: c_eq {a['c_eq']:.4g} N s/m, motor speed peak {a['peak_motor_speed_rpm']:.0f} rpm, "
                     f"torque rated (RMS) {a['rms_torque_Nm']:.3f} N m, peak {a['peak_torque_Nm']:.3f} N m, "
                     f"force tracking error {100 * a['force_tracking_error']:.2f} %\n")
        cl = out["closed_loop"]
        lines.append(f"  closed loop: {cl['states']} states, max Re {cl['max_real_part']:.4f}"
                     f" 1/s, actuator modes {cl['actuator_modes_hz']} Hz\n")
    return "".join(lines)


def run(args) -> int:
    if args.force and args.out is None:
        raise ValueError("--force: replaces an earlier export in --out; give --out DIR (or drop --force)")
    p = vehicle(args)
    track = resolve_track(args.track)
    sw = SwitchingSettings(E_ini=args.E_ini, E_th=args.E_th, hysteresis_J=args.hysteresis, ramp_time_s=args.ramp_time,
                           mu=args.mu, eta=args.eta, guard_margin_J=args.guard_margin, guard_width_J=args.guard_width)
    em = args.actuator == "electromechanical"
    if em and args.controller == "passive":
        raise ValueError("--actuator electromechanical needs --controller lqr, switching or guarded")
    if not em and (args.voltage_limit is not None or args.current_limit is not None):
        raise ValueError("--voltage-limit/--current-limit need --actuator electromechanical")
    act = (actuator(args) or ActuatorParams()) if em else None
    res = run_case(track, p, controller=CONTROLLERS[args.controller](), engine=args.engine, rho=args.rho,
                   eta=args.eta, mu=args.mu, act=act,
                   substeps=args.substeps,
                   voltage_limit=args.voltage_limit, current_limit=args.current_limit, switching=sw)
    out = case_json(res)
    out["track"] = track_meta(track)
    if not res.controller.switching and not em and res.sim is not None:
        out["comfort"] = comfort_indices(res.sim)
    gain = args.controller != "passive"
    out[INPUTS_KEY] = inputs_echo(args, p=p, act=act if em else ("ideal" if gain else "passive"),
                                  rho=args.rho if gain else False, tracks=[track],
                                  eta=args.eta if gain else None, mu=args.mu if gain else None,
                                  **({"weights_frugal": dict(zip(("rho1", "rho2", "rho3", "rho4"), K_FRUGAL_RHO))}
                                     if res.controller.switching else {}))
    if args.out is not None:
        export(args, res, out)
    emit(out, args.json, _text(out, args, track, p))
    return 0
