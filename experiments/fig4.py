"""Fig 4: W over the eta-mu plane for K_o on section1, with its W = 0 contour (one trajectory: the grid
follows from its mechanical works A+, A- by eq (14), no new simulation)."""

import jax.numpy as jnp
import numpy as np

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO
from railsusp_jax.metrics import energy_grid, eta_at_zero_W, mechanical_works
from railsusp_jax.studies import bundled_padded, lqr_result, md_table, save_figure, save_json, write_csv

NAME = "fig4"
TITLE = "Fig 4 - energy W over the eta-mu plane (section1, K_o)"


def run(out_dir, quick=False, progress=print):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    p = rs.VehicleParams()
    track = bundled_padded("section1")
    res = lqr_result(p, track, jnp.asarray(K_O_RHO))
    works = mechanical_works(res)  # over the valid samples of the padded run
    n = 26 if quick else 91
    etas = jnp.linspace(0.05, 0.50, n)
    mus = jnp.linspace(0.0, 0.50, n)
    progress(f"{n} x {n} grid from one trajectory (its works A+, A-)")
    G = np.asarray(energy_grid(works, etas, mus))
    Ap, Am = works.plus, works.minus
    eta0_mu0 = float(eta_at_zero_W(Ap, Am, 0.0))
    # largest mu for which some eta >= 5 % still gives W <= 0
    mu_lim = float((Am * (1 - 0.05) - Ap * (1 + 0.05)) / (Am * (1 - 0.05)))
    fig, ax = plt.subplots(figsize=(6.5, 5))
    cs = ax.contourf(100 * np.asarray(mus), 100 * np.asarray(etas), G, levels=30, cmap="RdBu_r",
                     vmin=-np.max(np.abs(G)), vmax=np.max(np.abs(G)))
    fig.colorbar(cs, label="W (J)")
    ax.contour(100 * np.asarray(mus), 100 * np.asarray(etas), G, levels=[0.0], colors="k", linewidths=2)
    ax.plot([], [], "k-", label="W = 0 (self-powered below/left)")
    ax.set_xlabel("mu, storage loss (%)")
    ax.set_ylabel("eta, actuator loss (%)")
    ax.set_title("Fig 4 reproduction: W on section1 (synthetic stand-in), K_o")
    ax.legend(loc="upper right", fontsize=8)
    save_figure(fig, out_dir / "fig4.png")
    plt.close(fig)
    rows = [[float(e), float(m), float(G[i, j])] for i, e in enumerate(etas) for j, m in enumerate(mus)]
    write_csv(out_dir / "fig4_grid.csv", ["eta", "mu", "W_J"], rows)
    data = {"eta_at_W0_mu0": eta0_mu0, "mu_limit_at_eta_5pct": mu_lim, "grid_points": n * n}
    save_json(out_dir / "fig4.json", data)
    md = md_table(["quantity", "ours", "paper"], [
        ["eta limit at mu = 0 (W = 0)", f"{100 * eta0_mu0:.1f} %", "about 35 %"],
        ["mu limit at eta = 5 %", f"{100 * mu_lim:.1f} %", "about 50 %"],
    ]) + "\n\n![fig4](fig4/fig4.png)"
    return {"markdown": md, "data": data, "summary": data}
