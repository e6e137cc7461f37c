"""``railsusp modes``: eigenvalues, damping, dominant body and the linear critical speed."""

from __future__ import annotations

from ..metrics import modes_report
from ._common import emit, json_parent, vehicle, vehicle_parent


def add_parser(sub):
    m = sub.add_parser("modes", help="eigenvalues, damping, dominant body and critical speed",
                       parents=[vehicle_parent(), json_parent()])
    m.set_defaults(func=run)


def run(args) -> int:
    rep = modes_report(vehicle(args))
    lines = [f"V = {rep['speed_m_s']:g} m/s, max Re(lambda) = {rep['max_real_part']:.4f} 1/s "
             f"({'stable' if rep['stable'] else 'UNSTABLE'}); linear critical speed: "
             + (f"{rep['critical_speed_m_s']:.2f} m/s ({rep['critical_speed_m_s'] * 3.6:.1f} km/h)\n"
                if rep["critical_speed_m_s"] else "none below 500 m/s\n"),
             f"{'f (Hz)':>9} {'f_d (Hz)':>9} {'zeta':>7}  dominant\n"]
    for m in rep["modes"]:
        if m["im"] >= 0:
            lines.append(f"{m['frequency_hz']:9.3f} {m['damped_frequency_hz']:9.3f} {m['damping_ratio']:7.3f}  "
                         f"{m['dominant_body']} ({m['dominant_dof']}, {100 * m['dominant_share']:.0f} %)\n")
    emit(rep, args.json, "".join(lines))
    return 0
