"""The README's Python example runs exactly as printed; jax.grad through the public API matches FD."""

import contextlib
import io
import re
from pathlib import Path

import jax
import numpy as np
import pytest

import railsusp_jax as rs

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_example() -> str:
    text = README.read_text()
    section = text[text.index("## Python API"):]
    m = re.search(r"```python\n(.*?)```", section, re.S)
    assert m, "no python block in the README's Python API section"
    return m.group(1)


def test_example_is_short():
    assert len(_python_example().strip().splitlines()) <= 15


def test_readme_example_runs_as_printed():
    buf = io.StringIO()
    ns: dict = {}
    with contextlib.redirect_stdout(buf):
        exec(compile(_python_example(), str(README) + ":python-api", "exec"), ns)
    out = buf.getvalue()
    ride = ns["rs"].ride(ns["sim"]).paper_units()
    assert "'yca'" in out and 10.0 < ride["yca"] < 100.0
    res = ns["res"]
    assert isinstance(res, rs.DesignSolution) and res.max_violation <= 1e-6
    assert res.result is rs.RESULTS.successful and res.stats.iterations > 0
    # jax.jacfwd of the example gives what jax.grad gives (one CARE rule for both modes)
    g, jf = ns["jax"].grad(ns["yca"])(ns["w"]), ns["jax"].jacfwd(ns["yca"])(ns["w"])
    for name in ("rho1", "rho2", "rho3", "rho4"):
        np.testing.assert_allclose(float(getattr(jf, name)), float(getattr(g, name)), rtol=1e-9)
    # the optimum is self-powered here and rides better than the passive vehicle (K_o itself spends
    # energy on these 500 m of the calibrated section1 at eta 35 %, mu 0)
    p, track = ns["p"], ns["track"]
    passive = rs.ride(rs.simulate(rs.passive(p), track)).paper_units()["yca"]
    assert f"W[{track.name}]" in res.constraint_names  # max_violation <= 1e-6 above: W <= 0
    assert res.objective < 0.6 * passive


# relative FD steps: the error falls like h^2 down to the plateau (~1e-4), then the Riccati
# solve's round-off takes over; the study is asserted below and h = 1e-4 is used for the check
STEPS = (1e-2, 1e-3, 1e-4, 1e-5)


@pytest.fixture(scope="module")
def grad_setup():
    track = rs.bundled_track("section1").crop(0.0, 300.0)
    p = rs.VehicleParams().replace(speed=45.0)

    def yca(w):
        return rs.ride(rs.simulate(rs.close_loop(p, rs.lqr_design(p, w)), track)).yca

    f = jax.jit(yca)
    w0 = rs.OutputWeights()
    return f, jax.jit(jax.grad(yca))(w0), w0


@pytest.mark.parametrize("name", ["rho1", "rho2", "rho3", "rho4"])
def test_public_grad_of_yca_matches_central_differences(grad_setup, name):
    f, g, w0 = grad_setup
    an = float(getattr(g, name))
    errs = []
    for h_rel in STEPS:
        h = h_rel * float(getattr(w0, name))
        fp = float(f(w0.__class__(**{**w0.to_dict(), name: getattr(w0, name) + h})))
        fm = float(f(w0.__class__(**{**w0.to_dict(), name: getattr(w0, name) - h})))
        errs.append(abs((fp - fm) / (2 * h) - an) / abs(an))
    print(name, an, ["%.1e" % e for e in errs])
    assert errs[2] < 1e-5, errs  # h = 1e-4
    assert min(errs) == min(errs[1:]) and errs[0] > errs[2], errs  # converges as h falls to the plateau
