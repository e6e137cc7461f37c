"""Fig 6: actuator energy against c_eq (eq 17) on the three tracks, and the c_eq at which W = 0."""

import jax
import jax.numpy as jnp
import numpy as np

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO, OutputWeights, close_loop, lqr_design
from railsusp_jax.metrics import c_eq_at_zero_energy, electrical_from_works, eq17_energy
from railsusp_jax.model import ActuatorParams
from railsusp_jax.studies import bundled_padded, em_study, lqr_result, md_table, save_figure, save_json, write_csv

NAME = "fig6"
TITLE = "Fig 6 - energy against c_eq (eq 17, K_o, mu = 0) and the self-powering threshold"
PAPER_THRESHOLD = 7.65e4


@jax.jit
def _eq17_curve(cs, sim):
    return jax.vmap(lambda c: eq17_energy(sim, c, 0.0).W)(cs)


_design = jax.jit(lqr_design)
_em_A = jax.jit(lambda p, sol, act: close_loop(p, sol, act).A)


def _max_real_eig(p, sol, act):
    """Largest real part of the 46-state electromechanical loop's eigenvalues (host side)."""
    return float(np.max(np.linalg.eigvals(np.asarray(_em_A(p, sol, act))).real))


def _unstable_note(data) -> str:
    bad = [c for d in data.values() for c, w, _ in d["full_model"] if w is None]
    if not bad:
        return ""
    return ("Not drawn: the loop with Table VI's PI gains is unstable at c_eq = "
            + ", ".join(f"{c:.3g}" for c in bad) + " N s/m (a larger screw pitch n lowers c_eq below the "
            "stability edge). ")


def run(out_dir, quick=False, progress=print):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = rs.VehicleParams()
    sol = _design(p, OutputWeights.of(K_O_RHO))
    c_grid = np.geomspace(2e4, 3e5, 15 if quick else 60)
    fig, ax = plt.subplots(figsize=(10, 4.8))
    zoom = ax.inset_axes([0.6, 0.5, 0.36, 0.42])  # the thresholds lie within 5 % of each other
    data, rows = {}, []
    base = ActuatorParams()
    styles = (("C0", ":", "o"), ("C1", "--", "s"), ("C2", "-.", "D"))
    for name, (color, ls, marker) in zip(("section1", "section2", "section3"), styles):
        progress(name)
        t = bundled_padded(name)
        res = lqr_result(p, t, jnp.asarray(K_O_RHO))
        Wc = np.asarray(_eq17_curve(jnp.asarray(c_grid), res))
        c0 = c_eq_at_zero_energy(res, mu=0.0)
        ax.semilogx(c_grid, Wc, color=color, label=f"{name}: eq (17)")
        ax.plot([c0], [0.0], marker=marker, color=color, ms=7, mfc="none", mew=1.5, ls="none",
                label=f"{name}: threshold {c0:.4g}")
        fine = np.linspace(6.8e4, 8.8e4, 41)
        zoom.plot(fine / 1e4, np.asarray(_eq17_curve(jnp.asarray(fine), res)), color=color)
        zoom.axvline(c0 / 1e4, color=color, ls=ls, lw=1.2)
        zoom.plot([c0 / 1e4], [0.0], marker=marker, color=color, ms=6, mfc="none", mew=1.5)
        # full electromechanical model at a few c_eq, set through the screw pitch n = k_t / sqrt(c_eq r_arm)
        # (motor k_t, k_e, r_arm as Table VI; ActuatorParams.with_c_eq)
        full = []
        if name == "section1" and not quick:
            for c in (np.geomspace(4e4, 2e5, 3) if quick else np.geomspace(3e4, 2.5e5, 6)):
                act = base.with_c_eq(float(c))
                if _max_real_eig(p, sol, act) < 0:
                    s = em_study(p, act, t, jnp.asarray(K_O_RHO), substeps=4)
                    full.append((float(c), float(electrical_from_works(s["P_plus"], s["P_minus"], 0.0).W), "n"))
                else:
                    full.append((float(c), None, "unstable with n varied"))
            pts = [(c, w) for c, w, _ in full if w is not None]
            if pts:
                ax.plot(*zip(*pts), "k^", label="section1: full actuator model (c_eq set through n)")
        data[name] = {"c_eq": c_grid.tolist(), "W_eq17_J": Wc.tolist(), "c_eq_at_W0": c0, "full_model": full}
        rows.append([name, f"{c0:.4g}", f"{PAPER_THRESHOLD:.3g}" if name == "section1" else "-"])
        write_csv(out_dir / f"fig6_{name}.csv", ["c_eq_Ns_per_m", "W_J"], [[float(a), float(b)] for a, b in
                                                                          zip(c_grid, Wc)])
    ax.axhline(0, color="k", lw=0.8)
    ax.axvline(base.c_eq, color="grey", ls="--", label=f"Table VI c_eq = {base.c_eq:.4g}")
    zoom.axhline(0, color="k", lw=0.6)
    zoom.axvline(base.c_eq / 1e4, color="grey", ls="--")
    zoom.set_xlim(6.8, 8.8)
    zoom.set_ylim(-80, 80)
    zoom.set_xlabel("c_eq (1e4 N s/m)", fontsize=7)
    zoom.set_ylabel("W (J)", fontsize=7)
    zoom.tick_params(labelsize=6)
    zoom.set_title("zoom on the thresholds", fontsize=7)
    ax.set_xlabel("c_eq (N s/m)")
    ax.set_ylabel("energy W (J)")
    ax.set_title("Fig 6 reproduction (synthetic stand-in tracks), K_o, mu = 0")
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.02, 1.0))
    save_figure(fig, out_dir / "fig6.png")
    plt.close(fig)
    save_json(out_dir / "fig6.json", data)
    md = ("c_eq at which the eq (17) energy is zero (Newton on jax.grad of W(c_eq)); larger c_eq harvests more. "
          + ("The full DC-motor/ball-screw check (c_eq set through the screw pitch n) runs in full mode only. "
             if quick else
             "Triangles: the full DC-motor/ball-screw model on section1, with c_eq set through the screw pitch "
             "n = k_t / sqrt(c_eq r_arm) (k_t, r_arm of Table VI). They do not follow the eq (17) curve "
             "monotonically: moving n changes more than c_eq - the reflected motor inertia J_m / n^2 and the "
             "force loop's dynamics with the fixed PI gains change with it, so the full model's energy is not a "
             "function of c_eq alone (eq 17 assumes an ideal force source behind the winding). "
             + _unstable_note(data)) + "\n\n"
          + md_table(["track", "c_eq at W = 0 (N s/m)", "paper threshold"], rows) + "\n\n![fig6](fig6/fig6.png)")
    return {"markdown": md, "data": data, "summary": {"c_eq_at_W0": {k: v["c_eq_at_W0"] for k, v in data.items()}}}
