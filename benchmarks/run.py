"""Benchmarks (not part of the tests): the jobs users run, timed against the numpy/scipy way, same run.

    .venv/bin/python benchmarks/run.py [--out benchmarks/results.json] [--repeat 3] [--skip-codesign]

Every row is a ratio against ``benchmarks/numpy_reference.py`` (scipy CARE + numpy FOH loop +
scipy SLSQP with finite differences) measured in the same run on the same machine. CLI rows
run the installed ``railsusp`` in a fresh process: "cold" with an empty cache folder
(tracing and XLA compilation included), "warm" with the cache the cold run left.

Rows
1. sweep: ``railsusp sweep rho4=1e-11:1e-10:256 --track section1 --controller lqr --json`` vs the
   numpy loop over the same 256 designs; plus the in-process cost per design in a batch against
   the flop bound (flops of one design / the machine's measured dense matmul rate).
2. Riccati solve at 34 states (the vehicle with N) and 46 states vs ``scipy.linalg.solve_continuous_are``.
3. ``railsusp optimize --tracks section1 --eta 0.35 --mu 0 --vary rho`` vs scipy SLSQP with forward
   finite differences around the numpy model (start-up included on both sides); cost per SLSQP
   iteration vs one value_and_grad of the objective.
4. electromechanical co-design on the three tracks (rho13, rho4, k_t, n, r_arm), tangent track (the paper's
   setting, ``--lateral-acceleration 0``: at 1.0 m/s^2 no design is self-powered on all three): wall time, KKT.
5. ``railsusp simulate --track section1 --controller lqr --json`` and ``railsusp modes --json``: cold, warm.
6. ``railsusp optimize --tracks section1 --vary rho --design-map eta=0.05:0.5:50 mu=0:0.5:50``: cold and
   warm cache, against one optimisation per grid point (row 3's times x 2500: extrapolated, not run).
7. ``railsusp optimize --domain spectral --psd german-low --rms 1 --band 3:80``: the spectral optimisation's
   own time (``seconds``: compilation included) on a cold and a warm cache, and the whole command's.
8. the #26 case: a 28 t car body at 40 m/s (``--config``), 3 km of German-low track (band 3-70 m, RMS 1.5 mm,
   seed 2), eta 0.35, mu 0.1, ``optimize --vary rho``: cold and warm, iterations, result, the baselines.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import scipy.linalg

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO, care, close_loop, lqr_design, lqr_weights
from railsusp_jax.design import CoDesignProblem, IdealActuator, Store
from railsusp_jax.metrics import ride_indices
from railsusp_jax.model import active_plant
from railsusp_jax.simulate import FOH_BLOCK, simulate
from railsusp_jax.studies import save_json

HERE = Path(__file__).resolve().parent
SWEEP = ["sweep", "rho4=1e-11:1e-10:256", "--track", "section1", "--controller", "lqr", "--json"]
OPTIMIZE = ["optimize", "--tracks", "section1", "--eta", "0.35", "--mu", "0", "--vary", "rho", "--json"]
DESIGN_MAP = ["optimize", "--tracks", "section1", "--vary", "rho", "--design-map", "eta=0.05:0.5:50", "mu=0:0.5:50",
              "--json", "--quiet"]
EM_CODESIGN = ["optimize", "--tracks", "section1,section2,section3", "--actuator", "electromechanical", "--eta", "0.35",
               "--mu", "0.15", "--vary", "rho13,rho4,k_t,n,r_arm", "--validate", "none", "--json", "--lateral-acceleration", "0"]
SIMULATE = ["simulate", "--track", "section1", "--controller", "lqr", "--json"]
MODES = ["modes", "--json"]
SPECTRAL = ["optimize", "--domain", "spectral", "--psd", "german-low", "--rms", "1", "--band", "3:80", "--json", "--quiet"]


def best(f, repeat):
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(f())
        ts.append(time.perf_counter() - t0)
    return min(ts)


def cli(args, cache, repeat=1):
    """(best wall seconds, parsed JSON) of ``railsusp ARGS`` in a fresh process."""
    # the console script of this interpreter's environment (an unactivated venv is not on PATH; ``-m`` from a
    # checkout would import the source tree, which has no built track data)
    here = Path(sys.executable).with_name("railsusp")
    exe = str(here) if here.is_file() else (shutil.which("railsusp") or f"{sys.executable} -m railsusp_jax.cli")
    env = {**os.environ, "RAILSUSP_CACHE_DIR": str(cache)}
    ts, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        r = subprocess.run(exe.split() + list(args), capture_output=True, text=True, env=env)
        ts.append(time.perf_counter() - t0)
        if r.returncode != 0:
            raise RuntimeError(f"railsusp {' '.join(args)} failed: {r.stderr[-2000:]}")
        out = json.loads(r.stdout)
    return min(ts), out


def cold_runs(args, n: int, prefix: str):
    """``n`` runs of ``railsusp ARGS``, each with a fresh cache folder: ([wall seconds], [JSON outputs], the last
    folder, which the caller warms on and removes)."""
    walls, outs, cache = [], [], None
    for _ in range(n):
        if cache is not None:
            shutil.rmtree(cache, ignore_errors=True)
        cache = Path(tempfile.mkdtemp(prefix=prefix))
        t, o = cli(args, cache)
        walls.append(t)
        outs.append(o)
    return walls, outs, cache


def numpy_job(code: str) -> dict:
    """Run a numpy_reference job in a fresh process; it prints a JSON line with its timings."""
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=HERE)
    if r.returncode != 0:
        raise RuntimeError(r.stderr[-2000:])
    d = json.loads(r.stdout.strip().splitlines()[-1])
    d["process_s"] = time.perf_counter() - t0
    return d


NP_PRELUDE = """
import json, time
t_start = time.perf_counter()
import numpy as np, scipy.linalg, scipy.optimize
t_import = time.perf_counter() - t_start
import railsusp_jax as rs
from numpy_reference import NumpyModel, sweep_rho4, optimize_rho
t0 = time.perf_counter()
m = NumpyModel(rs.VehicleParams(), rs.bundled_track("section1"))
t_model = time.perf_counter() - t0  # plant assembly (here through the library; not counted below)
"""


def matmul_rate(n=2000, repeat=3) -> float:
    """Dense float64 matmul rate of this machine (flop/s), numpy/BLAS, all cores: the roofline used below."""
    a = np.random.default_rng(0).standard_normal((n, n))
    t = min(_timed(lambda: a @ a) for _ in range(repeat))
    return 2 * n**3 / t


def _timed(f):
    t0 = time.perf_counter()
    f()
    return time.perf_counter() - t0


def design_flops(n=34, m_in=4, p=15, N=10001, block=FOH_BLOCK, sign_iters=10, lyapunov=1) -> dict:
    """Flops of one LQR design of the sweep (counted, not measured).

    Riccati: sign iterations on the 2n Hamiltonian (LU 2/3 (2n)^3 + inverse 2 (2n)^3 each), the
    least-squares QR (2 (4n)(2n)^2), Newton refinement by ``lyapunov`` eigenvector Lyapunov solves
    (real eig with vectors ~26 n^3, complex inverse ~8 n^3, two applications of four complex
    products ~64 n^3 and two residuals ~8 n^3). FOH: expm of the (n + 2 m) block (~16 products),
    the blocked recurrence (powers, Markov parameters, block drives, N/block steps, outputs).
    ``sign_iters`` is the observed count for the vehicle (determinant scaling, tol 1e-13)."""
    n2 = 2 * n
    riccati = sign_iters * (2 / 3 + 2) * n2**3 + 2 * (2 * n2) * n2**2 + lyapunov * 106 * n**3
    nb = -(-N // block)
    e = n + 2 * m_in
    foh = (16 * 2 * e**3 + block * 2 * n**3 + block * 2 * p * n * n + 2 * block * p * n * 2 * m_in
           + nb * 2 * (block + 1) * m_in * n + nb * 2 * n * n + nb * 2 * (n + block * m_in) * block * p)
    return {"riccati": riccati, "foh": foh, "total": riccati + foh}


def riccati_rows(repeat) -> dict:
    p = rs.VehicleParams()
    plant = active_plant(p)
    A, B, Q, R, N = (np.asarray(v) for v in lqr_weights(plant, K_O_RHO))
    rows = {}
    # 46 states: the vehicle with the two electromechanical actuators' states appended (the
    # loop's A as plant, the actuator force demands as inputs, same weights on the ride rows)
    em = close_loop(p, lqr_design(p, K_O_RHO), rs.ActuatorParams())
    A46 = np.asarray(em.A)
    B46 = np.zeros((46, 2))
    B46[:34] = B
    Q46 = np.zeros((46, 46))
    Q46[:34, :34] = Q
    N46 = np.zeros((46, 2))
    N46[:34] = N
    for label, (a, b, q, r, nn) in {"34": (A, B, Q, R, N), "46": (A46, B46, Q46, R, N46)}.items():
        f = jax.jit(care)
        args = [jnp.asarray(v) for v in (a, b, q, r, nn)]
        X = f(*args).block_until_ready()
        t_ours = best(lambda: f(*args), repeat * 5)
        s = 1.0 / np.sqrt(r[0, 0])
        t_scipy = best(lambda: scipy.linalg.solve_continuous_are(a, b * s, q, r * s * s, s=nn * s), repeat * 5)
        Xs = scipy.linalg.solve_continuous_are(a, b * s, q, r * s * s, s=nn * s)

        def rel_res(X):
            XBN = X @ b + nn
            res = a.T @ X + X @ a - XBN @ np.linalg.solve(r, XBN.T) + q
            K = np.linalg.solve(r, XBN.T)
            return np.linalg.norm(res, 1) / max(np.linalg.norm(a.T @ X, 1), np.linalg.norm(q, 1),
                                                np.linalg.norm(K.T @ r @ K, 1))

        rows[label] = {"ours_s": t_ours, "scipy_s": t_scipy, "ratio_ours_over_scipy": t_ours / t_scipy,
                       "residual_ours": float(rel_res(np.asarray(X))), "residual_scipy": float(rel_res(Xs))}
    return rows


def batch_cost(repeat, chunk=16) -> dict:
    """In-process cost per design of the sweep's batched program (Riccati + FOH + metrics)."""
    p = rs.VehicleParams()
    track = rs.bundled_track("section1")
    plant = active_plant(p)
    rhos = jnp.stack([jnp.array([0.01, 0.4, 0.01, r]) for r in np.linspace(1e-11, 1e-10, chunk)])
    f = jax.jit(jax.vmap(lambda r: ride_indices(simulate(close_loop(plant, lqr_design(plant, r)), track))["yca"]))
    f(rhos).block_until_ready()
    return {"chunk": chunk, "per_design_s": best(lambda: f(rhos), repeat) / chunk}


def iteration_cost(repeat) -> dict:
    """One Jacobian of [objective, constraints] (what an SLSQP iteration evaluates) vs value_and_grad."""
    prob = CoDesignProblem((rs.bundled_track("section1"),), rs.VehicleParams(), "rho", IdealActuator(eta=0.35), Store(mu=0.0))
    x = np.asarray(prob.space.x0())
    vg = jax.jit(jax.value_and_grad(lambda z: prob.vector(z)[0]))
    vg(jnp.asarray(x))
    prob.compiled_jacobian(x)
    return {"jacobian_s": best(lambda: prob.compiled_jacobian(x), repeat * 3),
            "value_and_grad_s": best(lambda: vg(jnp.asarray(x)), repeat * 3)}


LIGHT_CAR = "[vehicle]\ncar_body_mass = 28000\nspeed = 40\n"


def light_car_row(repeat) -> dict:
    """Row 8: the #26 case, cold (a fresh cache folder) and warm (the cache the cold run left)."""
    tmp = Path(tempfile.mkdtemp(prefix="railsusp-bench-28t-"))
    try:
        (tmp / "v28.toml").write_text(LIGHT_CAR)
        track = tmp / "gl3k_s2.csv"
        subprocess.run([sys.executable, "-m", "railsusp_jax.cli", "track", "synth", "--psd", "german-low", "--length",
                        "3000", "--rms", "1.5", "--band", "3:70", "--seed", "2", "--out", str(track)], check=True,
                       capture_output=True, env={**os.environ, "RAILSUSP_CACHE_DIR": str(tmp / "synth-cache")})
        args = ["optimize", "--config", str(tmp / "v28.toml"), "--tracks", str(track), "--eta", "0.35", "--mu", "0.1",
                "--vary", "rho", "--validate", "none", "--json", "--quiet"]
        walls, _, cache = cold_runs(args, 1, "railsusp-bench-28t-cache-")
        warm, o = cli(args, cache, repeat)
        shutil.rmtree(cache, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    b = o["baselines"]
    return {"cli_cold_s": walls[0], "cli_warm_s": warm, "iterations": o["solver"]["iterations"],
            "success": o["solver"]["success"], "message": o["solver"]["message"], "kkt_residual": o["kkt_residual"],
            "objective": o["objective"], "paper_K_o_objective": b["paper_K_o"]["objective_mm_s2"],
            "paper_K_o_W_J": b["paper_K_o"]["W_J"], "paper_family_objective": b["paper_family"]["objective_mm_s2"],
            "paper_family_rho4": b["paper_family"]["rho4"],
            "improvement_vs_paper_family_percent": o["improvement_vs_paper_family_percent"],
            "improvement_vs_paper_K_o_percent": o["improvement_vs_paper_K_o_percent"]}


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", default=str(HERE / "results.json"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-codesign", action="store_true", help="skip the electromechanical co-design row")
    args = ap.parse_args(argv)
    R = args.repeat
    out = {"machine": {"cpu_count": os.cpu_count(), "devices": [str(d) for d in jax.devices()],
                       "matmul_flops_per_s": matmul_rate()},
           "note": "bundled synthetic stand-in tracks (section1..3)"}
    cache = Path(tempfile.mkdtemp(prefix="railsusp-bench-"))
    try:
        # cold-cache rows first (6, 7): the in-process rows below leave this parent holding memory, and this
        # VM then drops the page cache the child processes' libraries load from
        # 6. design map: 50 x 50 (eta, mu) by continuation vs one optimisation per grid point (extrapolated
        #    from row 3's per-point times: 2500 of them were not run)
        #    (cold twice, each with a fresh cache folder: this machine's timings drift between minutes)
        colds, maps, map_cache = cold_runs(DESIGN_MAP, 2, "railsusp-bench-map-")
        dm, map_cold = maps[-1], min(colds)
        map_warm, _ = cli(DESIGN_MAP, map_cache)
        # 7. spectral optimisation (its own time, compilation included) on a cold and a warm cache
        sp_walls, sps, sp_cache = cold_runs(SPECTRAL, 3, "railsusp-bench-spectral-")
        sp_colds, sp_cold = [o["seconds"] for o in sps], sps[-1]
        sp_warm_wall, sp_warm = cli(SPECTRAL, sp_cache)
        out["spectral"] = {"optimisation_cold_s": min(sp_colds), "optimisation_cold_runs_s": sp_colds,
                           "optimisation_warm_s": sp_warm["seconds"], "iterations": sp_cold["iterations"],
                           "command_cold_s": min(sp_walls), "command_warm_s": sp_warm_wall,
                           "objective": sp_cold["objective"]}
        shutil.rmtree(sp_cache, ignore_errors=True)
        # 1. sweep
        cold, sw = cli(SWEEP, cache)
        warm, _ = cli(SWEEP, cache, R)
        npj = numpy_job(NP_PRELUDE + """
t0 = time.perf_counter(); res = sweep_rho4(m, np.linspace(1e-11, 1e-10, 256)); t_loop = time.perf_counter() - t0
print(json.dumps({"loop_s": t_loop, "import_s": t_import, "model_s": t_model, "yca_first": res[0][0], "W_last": res[-1][1]}))
""")
        flops = design_flops()
        bc = batch_cost(R)
        bound = flops["total"] / out["machine"]["matmul_flops_per_s"]
        out["sweep256"] = {
            "cli_cold_s": cold, "cli_warm_s": warm, "numpy_loop_s": npj["loop_s"],
            "numpy_start_up_s": npj["import_s"], "ratio_cold_over_numpy": cold / (npj["loop_s"] + npj["import_s"]),
            "ratio_warm_over_numpy": warm / (npj["loop_s"] + npj["import_s"]),
            "same_result": abs(sw["rows"][0]["yca"] / npj["yca_first"] - 1) < 1e-9,
            "per_design_batch_s": bc["per_design_s"], "flops_per_design": flops,
            "flop_bound_per_design_s": bound, "per_design_over_bound": bc["per_design_s"] / bound}
        # 2. Riccati
        out["riccati"] = riccati_rows(R)
        # 3. optimize
        cli(OPTIMIZE, cache)
        warm, opt = cli(OPTIMIZE, cache, R)
        npo = numpy_job(NP_PRELUDE + """
t0 = time.perf_counter(); obj, rho, n = optimize_rho(m); t_opt = time.perf_counter() - t0
print(json.dumps({"optimize_s": t_opt, "import_s": t_import, "model_s": t_model, "objective": obj, "evaluations": n}))
""")
        it = iteration_cost(R)
        n_it = opt["solver"]["iterations"]
        out["optimize"] = {
            "cli_warm_s": warm, "objective": opt["objective"], "iterations": n_it, "solver_s": opt["solver"]["seconds"],
            "scipy_fd_s": npo["optimize_s"] + npo["import_s"], "scipy_fd_objective": npo["objective"],
            "scipy_fd_evaluations": npo["evaluations"], "speedup_vs_scipy_fd": (npo["optimize_s"] + npo["import_s"]) / warm,
            "jacobian_s": it["jacobian_s"], "value_and_grad_s": it["value_and_grad_s"],
            "per_iteration_s": opt["solver"]["seconds"] / max(n_it, 1),
            "per_iteration_over_value_and_grad": opt["solver"]["seconds"] / max(n_it, 1) / it["value_and_grad_s"]}
        # 6. design map (run first, above)
        n_pts = len(dm["eta"]) * len(dm["mu"])
        out["design_map"] = {
            "grid": [len(dm["eta"]), len(dm["mu"])], "cli_cold_s": map_cold, "cli_cold_runs_s": colds,
            "cli_warm_s": map_warm,
            "solves": dm["solves"], "interpolation_error_bound": dm["interpolation_error_bound"],
            "per_point_optimize_warm_s_x_points": warm * n_pts,
            "per_point_scipy_fd_s_x_points": (npo["optimize_s"] + npo["import_s"]) * n_pts,
            "speedup_vs_per_point_optimize_extrapolated": warm * n_pts / map_warm,
            "speedup_vs_per_point_scipy_fd_extrapolated": (npo["optimize_s"] + npo["import_s"]) * n_pts / map_warm}
        shutil.rmtree(map_cache, ignore_errors=True)
        # 8. the #26 case (its own cache folders)
        out["light_car_28t"] = light_car_row(R)
        # 4. electromechanical co-design
        if not args.skip_codesign:
            t_em, em = cli(EM_CODESIGN, cache)
            out["em_codesign"] = {"cli_s_incl_compile": t_em, "iterations": em["solver"]["iterations"],
                                  "kkt_residual": em["kkt_residual"], "objective": em["objective"],
                                  "feasible_every_track": all(t["W_J"] <= 1e-6 and t["peak_motor_speed_rpm"] <= 3000.001
                                                              for t in em["per_track"].values())}
        # 5. CLI start-up
        fresh = Path(tempfile.mkdtemp(prefix="railsusp-bench-cold-"))
        out["cli"] = {}
        for name, a in (("simulate", SIMULATE), ("modes", MODES)):
            c, _ = cli(a, fresh)
            w, _ = cli(a, fresh, R)
            out["cli"][name] = {"cold_s": c, "warm_s": w}
        shutil.rmtree(fresh, ignore_errors=True)
    finally:
        shutil.rmtree(cache, ignore_errors=True)
    save_json(args.out, out)
    s, o = out["sweep256"], out["optimize"]
    print(f"machine: {out['machine']['cpu_count']} CPUs, dense matmul {out['machine']['matmul_flops_per_s'] / 1e9:.1f} GFlop/s")
    print(f"sweep 256 designs (CLI): cold {s['cli_cold_s']:.2f} s, warm {s['cli_warm_s']:.2f} s; numpy loop "
          f"{s['numpy_loop_s']:.2f} s (+{s['numpy_start_up_s']:.2f} s imports): ratio cold {s['ratio_cold_over_numpy']:.2f}, "
          f"warm {s['ratio_warm_over_numpy']:.2f}")
    print(f"  per design in a batch {1e3 * s['per_design_batch_s']:.2f} ms; flop bound "
          f"{1e3 * s['flop_bound_per_design_s']:.2f} ms ({s['flops_per_design']['total'] / 1e6:.0f} Mflop): "
          f"{s['per_design_over_bound']:.1f}x the bound")
    for k, r in out["riccati"].items():
        print(f"Riccati {k} states: ours {1e3 * r['ours_s']:.2f} ms, scipy {1e3 * r['scipy_s']:.2f} ms "
              f"(ratio {r['ratio_ours_over_scipy']:.2f}); residual {r['residual_ours']:.1e} vs {r['residual_scipy']:.1e}")
    print(f"optimize (CLI, warm): {o['cli_warm_s']:.2f} s, objective {o['objective']:.4f}; scipy+FD {o['scipy_fd_s']:.2f} s "
          f"(objective {o['scipy_fd_objective']:.4f}, {o['scipy_fd_evaluations']} evaluations): {o['speedup_vs_scipy_fd']:.1f}x")
    print(f"  per SLSQP iteration {1e3 * o['per_iteration_s']:.1f} ms = {o['per_iteration_over_value_and_grad']:.2f} x "
          f"value_and_grad ({1e3 * o['value_and_grad_s']:.1f} ms; Jacobian {1e3 * o['jacobian_s']:.1f} ms)")
    if "em_codesign" in out:
        e = out["em_codesign"]
        print(f"electromechanical co-design, 3 tracks: {e['cli_s_incl_compile']:.1f} s (compile included), "
              f"{e['iterations']} iterations, KKT {e['kkt_residual']:.1e}, feasible on every track: {e['feasible_every_track']}")
    lc = out["light_car_28t"]
    print(f"28 t / 40 m/s / 3 km: cold {lc['cli_cold_s']:.1f} s, warm {lc['cli_warm_s']:.1f} s, {lc['iterations']} "
          f"iterations, success {lc['success']}, objective {lc['objective']:.4f}, "
          f"{lc['improvement_vs_paper_family_percent']:+.2f} % vs K_o's family, "
          f"{lc['improvement_vs_paper_K_o_percent']:+.2f} % vs K_o")
    for k, r in out["cli"].items():
        print(f"railsusp {k} --json: cold {r['cold_s']:.2f} s, warm {r['warm_s']:.2f} s")
    d, sp = out["design_map"], out["spectral"]
    print(f"design map {d['grid'][0]} x {d['grid'][1]}: cold {', '.join(f'{t:.1f}' for t in d['cli_cold_runs_s'])} s, "
          f"warm {d['cli_warm_s']:.1f} s, "
          f"{d['solves']} solves, error bound {d['interpolation_error_bound']:.1e}")
    print(f"spectral optimisation: cold {', '.join(f'{t:.2f}' for t in sp['optimisation_cold_runs_s'])} s, "
          f"warm {sp['optimisation_warm_s']:.2f} s "
          f"({sp['iterations']} iterations; whole command cold {sp['command_cold_s']:.1f} s)")
    print(f"results: {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
