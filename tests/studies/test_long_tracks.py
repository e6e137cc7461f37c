"""Long tracks in bounded memory: the FOH cases run in chunks (metrics.long_run_summary)."""

import json
import subprocess
import sys

import pytest

import railsusp_jax as rs
from railsusp_jax.control import LQR, Passive, build_system
from railsusp_jax.metrics import long_run_summary, ride
from railsusp_jax.simulate import simulate

SCRIPT = """
import json, resource, sys
import railsusp_jax as rs
from railsusp_jax.control import LQR, Passive
from railsusp_jax.model import ActuatorParams
from railsusp_jax.studies import case_json, run_case
t = rs.synthesize_track("german-low", length_m=1_000_000.0, rms_mm=1.0, band_m=(3.0, 70.0), seed=11, name="1000km")
out = {}
for c, a in (("passive", "ideal"), ("lqr", "ideal"), ("lqr", "electromechanical")):
    r = run_case(t, rs.VehicleParams(), controller={"passive": Passive(), "lqr": LQR()}[c],
                 act=ActuatorParams() if a == "electromechanical" else None, mu=0.15 if a != "ideal" else 0.0)
    d = case_json(r)
    json.dumps(d, allow_nan=False)
    out[f"{c}-{a}"] = {"engine": r.engine, "yca": d["ride"]["yca"]}
# VmHWM: this process image's peak RSS (ru_maxrss can carry the forking parent's peak across exec)
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")]
out["peak_rss_GB"] = (int(hwm[0].split()[1]) if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss) / 1e6
# the first 50 km of the same track: chunked summary vs the unchunked run
from railsusp_jax.control import LQR, Passive, build_system
from railsusp_jax.metrics import long_run_summary, ride
from railsusp_jax.simulate import simulate
head = t.crop(0.0, 50_000.0)
system, _ = build_system(rs.VehicleParams(), LQR())
r, s = ride(simulate(system, head)), long_run_summary(system, head)
out["first_50km"] = {k: [float(getattr(s.ride, k)), float(getattr(r, k))] for k in ("yc", "yc1", "yc2", "yca", "psic", "thetac")}
print(json.dumps(out))
"""


@pytest.mark.slow
def test_1000_km_track_runs_in_under_2_GB():
    r = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["peak_rss_GB"] < 2.0, d
    for k in ("passive-ideal", "lqr-ideal", "lqr-electromechanical"):
        assert d[k]["engine"] == "foh-chunked" and 5.0 < d[k]["yca"] < 200.0, d
    for k, (chunked, full) in d["first_50km"].items():
        assert chunked == pytest.approx(full, rel=1e-10), k


@pytest.mark.slow
def test_chunked_run_equals_unchunked_on_50_km(params):
    t = rs.synthesize_track("german-low", length_m=50_000.0, rms_mm=1.0, band_m=(3.0, 70.0), seed=11, name="50km")
    for controller in (Passive(), LQR()):
        system, _ = build_system(params, controller)
        r = ride(simulate(system, t))
        s = long_run_summary(system, t)
        for k in ("yc", "yc1", "yc2", "yca", "psic", "thetac"):
            assert float(getattr(s.ride, k)) == pytest.approx(float(getattr(r, k)), rel=1e-10), (controller.name, k)
