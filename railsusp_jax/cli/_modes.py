"""``railsusp modes``: eigenvalues, damping, dominant body and the linear critical speed; with
``--controller lqr`` the modes of the LQR closed loop (ideal actuators, u = -K x)."""

from __future__ import annotations

from ..metrics import closed_loop_modes_report, modes_report
from ._common import INPUTS_KEY, emit, inputs_echo, json_parent, vehicle, vehicle_parent, weights, weights_parent


def add_parser(sub):
    m = sub.add_parser("modes", help="eigenvalues, damping, dominant body and critical speed (passive or LQR loop)",
                       parents=[vehicle_parent(), weights_parent(), json_parent()])
    m.add_argument("--controller", default="passive", choices=["passive", "lqr"],
                   help="passive: the vehicle with its C_sy dampers (and its linear critical speed); lqr: the "
                        "closed loop A - B K with ideal actuators, K from --rho (default K_o, or the --config "
                        "[controller] weights) designed at --speed (no critical speed: the gain is redesigned "
                        "at every speed)")
    m.set_defaults(func=run)


def _head(rep: dict) -> str:
    head = (f"V = {rep['speed_m_s']:g} m/s, {rep.get('controller', 'passive')}, max Re(lambda) = "
            f"{rep['max_real_part']:.4f} 1/s ({'stable' if rep['stable'] else 'UNSTABLE'})")
    if "critical_speed_m_s" not in rep:
        return head + "\n"
    return head + "; linear critical speed: " + (
        f"{rep['critical_speed_m_s']:.2f} m/s ({rep['critical_speed_m_s'] * 3.6:.1f} km/h)\n"
        if rep["critical_speed_m_s"] else "none below 500 m/s\n")


def run(args) -> int:
    lqr = args.controller == "lqr"
    if not lqr and args.rho is not None:
        raise ValueError("--rho: the passive vehicle has no gain (give --controller lqr)")
    p = vehicle(args)
    rep = closed_loop_modes_report(p, weights(args)) if lqr else {**modes_report(p), "controller": "passive"}
    lines = [_head(rep), f"{'f (Hz)':>9} {'f_d (Hz)':>9} {'zeta':>7}  dominant\n"]
    for m in rep["modes"]:
        if m["im"] >= 0:
            lines.append(f"{m['frequency_hz']:9.3f} {m['damped_frequency_hz']:9.3f} {m['damping_ratio']:7.3f}  "
                         f"{m['dominant_body']} ({m['dominant_dof']}, {100 * m['dominant_share']:.0f} %)\n")
    rep[INPUTS_KEY] = inputs_echo(args, p=p, act="ideal" if lqr else "passive", rho=weights(args) if lqr else False)
    emit(rep, args.json, "".join(lines))
    return 0
