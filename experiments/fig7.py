"""Fig 7: eq (14) estimate with eta against the full actuator model; equivalent eta per track; sizing."""

import jax.numpy as jnp
import numpy as np

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO
from railsusp_jax.metrics import (RAD_S_TO_RPM, actuator_duty, actuator_signals, electrical_energy_history,
                                  energy_history, equivalent_eta, mechanical_works)
from railsusp_jax.model import ActuatorParams
from railsusp_jax.studies import bundled_padded, em_result, lqr_result, md_table, save_figure, save_json, write_csv

NAME = "fig7"
TITLE = "Fig 7 and Section IV sizing - full actuator model against the eta estimate (K_o, mu = 0)"
PAPER_ETA = {"section1": 0.28, "section2": 0.315, "section3": 0.33}
PAPER_SIZING = {"screw_pitch": 7.71e-4, "rated_torque": 0.93, "max_torque": 3.58, "c_eq_threshold": 7.65e4}


def run(out_dir, quick=False, progress=print):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = rs.VehicleParams()
    act = ActuatorParams()
    fig, axes = plt.subplots(1, 3, figsize=(16, 4.3))
    data, rows, size_rows, eq16_rows = {}, [], [], []
    for ax, name in zip(axes, PAPER_ETA):
        progress(name)
        t = bundled_padded(name)
        res = em_result(p, act, t, jnp.asarray(K_O_RHO), substeps=4)
        duty = actuator_duty(res, act)
        We_t = res.valid(np.asarray(electrical_energy_history(res, 0.0)))
        w = mechanical_works(res)
        W_el = float(We_t[-1])
        eta_eq = float(equivalent_eta(W_el, w.plus, w.minus, 0.0))
        h = res.valid(np.asarray(energy_history(res, eta_eq, 0.0)))
        h35 = res.valid(np.asarray(energy_history(res, 0.35, 0.0)))
        tt = res.valid(np.asarray(res.t))
        ax.plot(tt, We_t, "k-", label="full model: integral of v_a i_a")
        ax.plot(tt, h, "r--", label=f"eq (14), equivalent eta = {100 * eta_eq:.1f} %")
        ax.plot(tt, h35, "b:", label="eq (14), eta = 35 %")
        ax.set_xlabel("time (s)")
        ax.set_ylabel("energy W (J)")
        ax.set_title(f"{name} (synthetic stand-in)")
        ax.legend(fontsize=7)
        # sizing from the ideal-actuator run of Section III (as the paper does)
        ri = lqr_result(p, t, jnp.asarray(K_O_RHO))
        Ui, zdi = (ri.valid(a) for a in actuator_signals(ri))
        n_lim = float(jnp.max(jnp.abs(zdi))) / (3000.0 / RAD_S_TO_RPM)
        size = {"screw_pitch_3000rpm": n_lim, "rated_torque_Nm": n_lim * float(jnp.sqrt(jnp.mean(Ui**2))),
                "max_torque_Nm": n_lim * float(jnp.max(jnp.abs(Ui))),
                "full_model_rms_torque_Nm": float(duty.rms_torque),
                "full_model_peak_torque_Nm": float(duty.peak_torque),
                "full_model_peak_speed_rpm": float(duty.peak_motor_speed) * RAD_S_TO_RPM,
                "full_model_zdot_over_n_rpm": float(duty.peak_zdot) / act.screw_pitch * RAD_S_TO_RPM,
                "full_model_peak_force_N": float(duty.peak_force),
                "screw_deflection_at_peak_force_mm": 1e3 * float(duty.peak_force) / act.screw_stiffness}
        eq16_rows.append([name, size["full_model_zdot_over_n_rpm"], size["full_model_peak_speed_rpm"],
                          size["full_model_peak_speed_rpm"] / size["full_model_zdot_over_n_rpm"],
                          size["full_model_peak_force_N"], size["screw_deflection_at_peak_force_mm"]])
        data[name] = {"W_elec_J": W_el, "eta_equivalent": eta_eq, "paper_eta": PAPER_ETA[name], "sizing": size}
        rows.append([name, f"{W_el:.2f}", f"{100 * eta_eq:.1f}", f"{100 * PAPER_ETA[name]:.1f}",
                     f"{eta_eq / PAPER_ETA[name]:.3f}"])
        size_rows.append([name, f"{n_lim:.3g}", f"{size['rated_torque_Nm']:.3g}", f"{size['max_torque_Nm']:.3g}",
                          f"{size['full_model_peak_speed_rpm']:.0f}"])
        k = max(1, len(tt) // 4000)
        write_csv(out_dir / f"fig7_{name}.csv", ["t_s", "W_full_J", "W_eq14_eta_eq_J"],
                  [[float(a), float(b), float(c)] for a, b, c in zip(tt[::k], We_t[::k], h[::k])])
    fig.suptitle("Fig 7 reproduction: energy of the full DC-motor/ball-screw model vs the eq (14) eta estimate")
    save_figure(fig, out_dir / "fig7.png")
    plt.close(fig)
    size_rows.append(["paper", f"{PAPER_SIZING['screw_pitch']:.3g}", f"{PAPER_SIZING['rated_torque']}",
                      f"{PAPER_SIZING['max_torque']}", "3000 (design limit)"])
    j_ref = act.motor_inertia / act.screw_pitch**2
    f_res = float(np.sqrt(act.screw_stiffness / (j_ref + act.screw_mass)) / (2 * np.pi))
    data["eq16"] = {"reflected_inertia_kg": j_ref, "screw_resonance_Hz": f_res}
    save_json(out_dir / "fig7.json", data)
    md = (md_table(["track", "W_elec (J)", "equivalent eta (%)", "paper (%)", "ratio"], rows)
          + "\n\nSizing from the ideal-actuator runs (screw pitch for a 3000 rpm peak motor speed, torque = n f by "
          "eq 16), and the full model's peak motor speed with Table VI's n = 7.96e-4:\n\n"
          + md_table(["track", "screw pitch (m/rad)", "rated torque (N m)", "max torque (N m)",
                      "full-model peak speed (rpm)"], size_rows)
          + "\n\n**Motor speed, eq (16) against the full model** (Table VI actuator, K_o). Eq (16) takes the motor "
            "speed as zdot / n, a rigid screw; the full model of eq (15) has the motor's reflected inertia "
            f"J_m / n^2 = {j_ref:.0f} kg on the screw spring k_sc = {act.screw_stiffness:.3g} N/m (and m_sc = "
            f"{act.screw_mass:g} kg), a resonance at {f_res:.2f} Hz inside the body-mode band. Motor and "
            "suspension decouple around it and the motor speed overshoots zdot / n; this is why the paper's "
            "design exceeds the 3000 rpm limit in the co-design although its sizing by eq (16) meets it:\n\n"
          + md_table(["track", "peak zdot / n (rpm)", "full-model peak speed (rpm)", "ratio", "peak force (N)",
                      "screw deflection at peak force (mm)"], eq16_rows)
          + f"\n\nc_eq of Table VI: {act.c_eq:.4g} N s/m (paper: 7.73e4; self-powering threshold 7.65e4, see Fig 6)."
          "\n\n![fig7](fig7/fig7.png)")
    return {"markdown": md, "data": data,
            "summary": {"eta_equivalent": {k: data[k]["eta_equivalent"] for k in PAPER_ETA},
                        "paper_eta": dict(PAPER_ETA)}}
