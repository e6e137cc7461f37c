"""Journey benchmarks (#28), each in a fresh process with no program or compilation cache (cold):

1. the schedule optimisation of the bundled route: ``optimize(JourneyProblem(paddington_bristol, knots 35, 45, 56,
   eta 0.35, mu 0.1, tangent track), SLSQP(tol=JOURNEY_FTOL))`` from K_o at every speed (target: < 60 s on 2 cores);
2. the 101 km route of tests/studies/test_journey.py run passive, LQR and guarded: wall time and peak resident
   memory (VmHWM; target < 2 GB).

    .venv/bin/python benchmarks/journey.py [--out benchmarks/journey.json]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

SCHEDULE = """
import json, time
t0 = time.time()
import jax
jax.config.update("jax_enable_x64", True)
from railsusp_jax.design import IdealActuator, JourneyProblem, Limits, SLSQP, ScheduleSpace, Store, optimize
from railsusp_jax.design._journey import JOURNEY_FTOL
from railsusp_jax.track import load_route
route = load_route("paddington_bristol")
prob = JourneyProblem(route, space=ScheduleSpace("rho", (35.0, 45.0, 56.0)), actuator=IdealActuator(eta=0.35),
                      store=Store(mu=0.1), limits=Limits(lateral_acceleration_m_s2=0.0))
t1 = time.time()
prob.compiled_jacobian(prob.space.x0())
t2 = time.time()
sol = optimize(prob, SLSQP(tol=JOURNEY_FTOL, strict=False))
rep = prob.report(sol.x)
t3 = time.time()
print(json.dumps({"seconds": t3 - t0, "import_and_build_s": t1 - t0, "first_jacobian_s": t2 - t1,
                  "solve_s": t3 - t2, "iterations": sol.stats.iterations, "result": str(sol.result),
                  "yca_mm_s2": rep["journey"]["ride"]["yca"], "W_J": rep["journey"]["W_J"]}))
"""


def run(code: str) -> dict:
    env = dict(os.environ, RAILSUSP_CACHE_DIR="off", JAX_PLATFORMS="cpu")
    t0 = time.time()
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env)
    if r.returncode:
        raise SystemExit(r.stderr[-3000:])
    out = json.loads(r.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = time.time() - t0
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).with_name("journey.json")))
    args = ap.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
    from tests.studies.test_journey import ROUTE_100KM

    res = {"schedule_optimisation": run(SCHEDULE)}
    print(json.dumps(res, indent=2), flush=True)
    res["route_100km"] = run(ROUTE_100KM)
    print(json.dumps(res["route_100km"], indent=2))
    Path(args.out).write_text(json.dumps(res, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
