"""Benchmark suite (not part of the tests): times and ratios against scipy/numpy baselines, same run.

    .venv/bin/python benchmarks/run.py [--out benchmarks/results.json] [--repeat 5]

Reported (section1, 10,001 samples, 34-state LQR closed loop unless noted):
- one simulation (after compile) vs scipy.signal.lsim and vs a plain numpy FOH loop (same Phi, Gamma);
- value_and_grad of (y_ca, W) w.r.t. rho vs the forward run (Riccati solve + simulation);
- an eta x mu grid of 2,500 points from one trajectory;
- 64 LQR designs: vmap batch vs a loop of single jitted runs (per design);
- the 46-state electromechanical loop (4 substeps);
- compile times.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import scipy.signal

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO, close_loop, lqr_design
from railsusp_jax.metrics import actuator_signals, energy, energy_grid, mechanical_works, ride, trapezoid
from railsusp_jax.model import ActuatorParams, eq14_power_parts
from railsusp_jax.simulate import foh_discretize, simulate, wheelset_inputs
from railsusp_jax.studies import em_result, save_json


def full_power_W(sim, eta, mu):
    """Eq (14) W integrated from the full power signal (the baseline the works identity replaces)."""
    U, zd = actuator_signals(sim)
    pos, neg = eq14_power_parts(U * zd, eta, mu)
    return jnp.sum(trapezoid(pos, sim.dt, sim.mask)) + jnp.sum(trapezoid(neg, sim.dt, sim.mask))


def best(f, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(f())
        ts.append(time.perf_counter() - t0)
    return min(ts)


def timed_compile(f):
    t0 = time.perf_counter()
    jax.block_until_ready(f())
    return time.perf_counter() - t0


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(Path(__file__).resolve().parent / "results.json"))
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args(argv)
    R = args.repeat
    p = rs.VehicleParams()
    track = rs.bundled_track("section1")
    rho0 = jnp.asarray(K_O_RHO)
    sysm = close_loop(p, lqr_design(p, rho0))
    w, dt = wheelset_inputs(track, sysm)
    out = {"machine": {"devices": [str(d) for d in jax.devices()], "note": "bundled synthetic track section1"}}

    # 1. one simulation
    sim = jax.jit(lambda s: simulate(s, track).y)
    out["compile_simulation_s"] = timed_compile(lambda: sim(sysm))
    t_jax = best(lambda: sim(sysm), R)
    A, E, C, D = (np.asarray(v) for v in (sysm.A, sysm.E, sysm.C, sysm.D))
    wn = np.asarray(w)
    tt = float(dt) * np.arange(wn.shape[0])
    lti = scipy.signal.StateSpace(A, E, C, D)
    t_lsim = best(lambda: scipy.signal.lsim(lti, wn, tt)[1], max(1, R // 2))
    Phi, G0, G1 = (np.asarray(v) for v in foh_discretize(sysm.A, sysm.E, dt))

    def numpy_foh():
        x = np.zeros(A.shape[0])
        X = np.empty((wn.shape[0], A.shape[0]))
        X[0] = x
        drive = wn[:-1] @ (G0 - G1).T + wn[1:] @ G1.T
        for k in range(wn.shape[0] - 1):
            x = Phi @ x + drive[k]
            X[k + 1] = x
        return X @ C.T + wn @ D.T

    t_np = best(numpy_foh, max(1, R // 2))
    out["simulation"] = {"jax_foh_s": t_jax, "scipy_lsim_s": t_lsim, "numpy_foh_loop_s": t_np,
                         "speedup_vs_lsim": t_lsim / t_jax, "speedup_vs_numpy_loop": t_np / t_jax}

    # 2. value_and_grad vs forward
    def objective(rho):
        res = simulate(close_loop(p, lqr_design(p, rho)), track)
        return ride(res).yca + 1e-3 * energy(res, 0.35, 0.0).W

    fwd = jax.jit(objective)
    vg = jax.jit(jax.value_and_grad(objective))
    out["compile_forward_s"] = timed_compile(lambda: fwd(rho0))
    out["compile_value_and_grad_s"] = timed_compile(lambda: vg(rho0))
    t_f, t_vg = best(lambda: fwd(rho0), R), best(lambda: vg(rho0), R)
    out["gradient"] = {"forward_s": t_f, "value_and_grad_s": t_vg, "ratio": t_vg / t_f}

    # 3. eta x mu grid
    res = simulate(sysm, track)
    etas, mus = jnp.linspace(0.05, 0.5, 50), jnp.linspace(0.0, 0.5, 50)

    @jax.jit
    def grid(res, etas, mus):  # vmap of the full-power W over both axes
        return jax.vmap(lambda e: jax.vmap(lambda m: full_power_W(res, e, m))(mus))(etas)

    grid(res, etas, mus).block_until_ready()

    @jax.jit
    def grid_fast(res, etas, mus):  # the works once, then the exact identity on the grid
        return energy_grid(mechanical_works(res), etas, mus)

    grid_fast(res, etas, mus).block_until_ready()
    out["eta_mu_grid"] = {"points": 2500, "seconds": best(lambda: grid_fast(res, etas, mus), R),
                          "vmap_full_power_seconds": best(lambda: grid(res, etas, mus), R),
                          "max_abs_difference_J": float(jnp.max(jnp.abs(grid(res, etas, mus)
                                                                       - grid_fast(res, etas, mus))))}

    # 4. 64 designs: vmap batch vs loop
    rhos = jnp.stack([jnp.asarray(K_O_RHO) * jnp.array([1.0, 1.0, 1.0, s]) for s in np.geomspace(0.5, 2.0, 64)])
    single = jax.jit(objective)
    batch = jax.jit(jax.vmap(objective))
    single(rhos[0]).block_until_ready()
    out["compile_batch64_s"] = timed_compile(lambda: batch(rhos))
    t_loop = best(lambda: [single(r) for r in rhos][-1], max(1, R // 2))
    t_batch = best(lambda: batch(rhos), max(1, R // 2))
    out["batch64"] = {"loop_s": t_loop, "vmap_s": t_batch, "per_design_ratio_vmap_over_loop": t_batch / t_loop}

    # 5. electromechanical loop
    act = ActuatorParams()
    out["compile_electromechanical_s"] = timed_compile(lambda: em_result(p, act, track, rho0, substeps=4).y)
    out["electromechanical_s"] = best(lambda: em_result(p, act, track, rho0, substeps=4).y, R)

    save_json(args.out, out)
    s = out["simulation"]
    print(f"simulation: jax {1e3 * s['jax_foh_s']:.1f} ms, lsim {1e3 * s['scipy_lsim_s']:.1f} ms "
          f"({s['speedup_vs_lsim']:.1f}x), numpy FOH loop {1e3 * s['numpy_foh_loop_s']:.1f} ms "
          f"({s['speedup_vs_numpy_loop']:.1f}x)")
    g = out["gradient"]
    print(f"value_and_grad / forward: {g['ratio']:.2f} ({1e3 * g['value_and_grad_s']:.1f} / {1e3 * g['forward_s']:.1f} ms)")
    g2 = out["eta_mu_grid"]
    print(f"eta x mu grid (2500 points, one trajectory): {1e3 * g2['seconds']:.2f} ms via the works identity, "
          f"{1e3 * g2['vmap_full_power_seconds']:.1f} ms vmapping the full power (max diff {g2['max_abs_difference_J']:.1e} J)")
    b = out["batch64"]
    print(f"64 designs: loop {b['loop_s']:.2f} s, vmap {b['vmap_s']:.2f} s, ratio {b['per_design_ratio_vmap_over_loop']:.2f}")
    print(f"electromechanical (46 states, 40k steps): {1e3 * out['electromechanical_s']:.1f} ms")
    print("compile (s): " + ", ".join(f"{k[8:]} {v:.1f}" for k, v in out.items() if k.startswith("compile_")))
    print(f"results: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
