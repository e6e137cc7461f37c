"""Sweeps: structure (eta, mu without new simulations), chunking, sharding over 2 devices, 2 processes."""

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO
from railsusp_jax.studies import lqr_study, parse_spec, run_sweep


def test_parse_spec_and_errors():
    n, v = parse_spec("rho4=1e-11:1e-10:3:log")
    assert n == "rho4" and np.allclose(v, [1e-11, np.sqrt(1e-21), 1e-10])
    for bad in ("rho4=1:2", "rho4=1:2:x", "rho4=-1:1:3:log"):
        with pytest.raises(ValueError, match="sweep spec"):
            parse_spec(bad)
    with pytest.raises(ValueError, match="cannot sweep"):
        run_sweep(["nonsense=1:2:2"], rs.bundled_track("section3"))


def test_sweep_matches_single_runs_and_eta_mu_need_no_simulation(params):
    t = rs.bundled_track("section3")
    r = run_sweep(["rho4=2e-11:8e-11:3:log", "eta=0.2:0.4:3", "mu=0.0:0.2:2"], t, params, chunk=2)
    assert r["simulated_designs"] == 3 and len(r["rows"]) == 18  # chunk 2 < 3 designs: padding path
    for row in r["rows"][::5]:
        s = lqr_study(params, t, np.array([K_O_RHO[0], K_O_RHO[1], K_O_RHO[2], row["rho4"]]))
        assert abs(row["yca"] / (float(s["yca"]) * 1e3) - 1) < 1e-10
        W = (1 + row["eta"]) * float(s["A_plus"]) - (1 - row["mu"]) * (1 - row["eta"]) * float(s["A_minus"])
        assert abs(row["W"] - W) < 1e-8 * max(1.0, abs(W))


SCRIPT = r"""
import json, sys
import jax
import railsusp_jax as rs
from railsusp_jax.studies import run_sweep
t = rs.bundled_track("section3")
specs = ["rho4=2e-11:8e-11:4:log"]
a = run_sweep(specs, t, devices=jax.devices()[:2])
b = run_sweep(specs, t)
print(json.dumps({"n": len(jax.devices()), "a": [r["yca"] for r in a["rows"]], "b": [r["yca"] for r in b["rows"]],
                  "wa": [r["W"] for r in a["rows"]], "wb": [r["W"] for r in b["rows"]]}))
"""


def test_sharded_over_two_devices_equals_unsharded():
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2", RAILSUSP_CACHE_DIR="off")
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=400, env=env)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["n"] == 2
    np.testing.assert_allclose(d["a"], d["b"], rtol=1e-12)
    np.testing.assert_allclose(d["wa"], d["wb"], rtol=1e-10)


def test_two_processes_with_jax_distributed(tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    out = tmp_path / "dist"
    cmd = [sys.executable, "-m", "railsusp_jax.cli", "sweep", "rho4=2e-11:8e-11:4:log", "--track", "section3",
           "--out", str(out), "--coordinator", f"127.0.0.1:{port}", "--num-processes", "2"]
    env = dict(os.environ, RAILSUSP_CACHE_DIR="off")
    procs = [subprocess.Popen(cmd + ["--process-id", str(i), "--json"], stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True, env=env) for i in range(2)]
    outs = [p.communicate(timeout=400) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-1500:] for o in outs]
    merged = json.loads((out / "sweep.json").read_text())
    assert merged["processes"] == 2 and merged["simulated_designs"] == 4
    parts = [json.loads((out / f"part-{i}.json").read_text()) for i in range(2)]
    assert [p["simulated_designs"] for p in parts] == [2, 2]
    single = run_sweep(["rho4=2e-11:8e-11:4:log"], rs.bundled_track("section3"))
    np.testing.assert_allclose([r["yca"] for r in merged["rows"]], [r["yca"] for r in single["rows"]], rtol=1e-12)
