"""Calibrated stand-ins: the bundled tracks reproduce the published responses they were fitted
to (by simulation, not by their headers), the fit recovers known parameters, and its Jacobian
agrees with central finite differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax.control import K_O_RHO
from railsusp_jax.metrics import eq14_from_works
from railsusp_jax.studies import (PAPER_TARGETS, TABLE2_ETAS, TABLE2_MU, TABLE2_W, StandInTarget, calibrate_stand_in,
                                  paper_eta_at_zero_W, paper_implied_works, stand_in_responses)
from railsusp_jax.studies._calibration import FAMILY, _responses_fn
from railsusp_jax.track import BUNDLED, bundled_track, synthesize_track
from railsusp_jax.track._synthesis import gaussian_coefficients

TABLE1_PASSIVE_YCA = {"section1": 64.0, "section2": 99.2, "section3": 199.0}  # mm/s^2
PAPER_ETA0 = {"section1": 0.286, "section2": 0.315, "section3": 0.325}  # as the issue rounds them


@pytest.fixture(scope="module")
def responses(params):
    return {n: stand_in_responses(bundled_track(n), params) for n in BUNDLED}


@pytest.mark.parametrize("name", BUNDLED)
def test_bundled_track_meets_table1_and_table2(responses, name):
    r = responses[name]
    assert abs(1e3 * r["passive_yca"] / TABLE1_PASSIVE_YCA[name] - 1) < 0.03
    assert abs(r["eta_at_W0"] - PAPER_ETA0[name]) < 0.01
    assert abs(r["rms_mm"] / PAPER_TARGETS[name].rms_mm - 1) < 1e-7  # the CSV holds 1 nm


def test_track_ordering_as_in_the_paper(responses):
    etas = [responses[n]["eta_at_W0"] for n in BUNDLED]
    assert etas[0] < etas[1] < etas[2]  # section1 hardest to self-power


def test_paper_implied_works_reproduce_table2():
    implied = {"section1": (136, 271), "section2": (787, 1678), "section3": (564, 1231)}
    for name, Ws in TABLE2_W.items():
        ap, am = paper_implied_works(Ws)
        assert abs(ap - implied[name][0]) < 1.0 and abs(am - implied[name][1]) < 1.0
        W = [float(eq14_from_works(ap, am, e, TABLE2_MU).W) for e in TABLE2_ETAS]
        np.testing.assert_allclose(W, Ws, atol=1.0)  # the rows are linear in eta to 0.9 J (section 2's worst)
        assert abs(paper_eta_at_zero_W(Ws) - PAPER_ETA0[name]) < 0.001


@pytest.fixture(scope="module")
def short_truth(params):
    """A 600 m realisation with known shape parameters, and its responses as targets."""
    kw = dict(FAMILY, length_m=600.0, rms_mm=1.0, seed=2, highpass_m=60.0, tilt=0.3, envelope=None)
    r = stand_in_responses(synthesize_track(name="truth", **kw), params)
    target = StandInTarget("truth", 600.0, 1.0, r["max_mm"], r["passive_yca"], r["eta_at_W0"])
    return kw, target


def test_calibration_recovers_known_parameters(params, short_truth):
    kw, target = short_truth
    cal = calibrate_stand_in(target, params, seeds=[2])
    assert cal.seed == 2
    assert abs(cal.highpass_m / 60.0 - 1) < 1e-6 and abs(cal.tilt - 0.3) < 1e-6
    res = cal.residuals()
    assert abs(res["passive_yca_rel"]) < 1e-9 and abs(res["eta_at_W0_pp"]) < 1e-7


def test_unreachable_targets_are_refused(params, short_truth):
    _, target = short_truth
    bad = StandInTarget("truth", 600.0, 1.0, target.max_mm, 10 * target.passive_yca, target.eta_at_W0)
    with pytest.raises(RuntimeError, match="no seed"):
        calibrate_stand_in(bad, params, seeds=[2])


def test_calibration_jacobian_against_central_differences(params, short_truth):
    _, target = short_truth
    f, n = _responses_fn(params, target, FAMILY, jnp.asarray(K_O_RHO))
    g = jnp.asarray(gaussian_coefficients(n, 2))
    th = jnp.array([np.log(60.0), 0.3])
    fj = jax.jit(f)
    J = np.asarray(jax.jit(jax.jacfwd(f))(th, g))[:2]
    for k in range(2):
        errs = []
        for h in (1e-2, 1e-3, 1e-4, 1e-5):  # step study: truncation error falls as h^2, then rounding
            e = np.zeros(2)
            e[k] = h
            fd = (np.asarray(fj(th + e, g)) - np.asarray(fj(th - e, g)))[:2] / (2 * h)
            errs.append(np.max(np.abs(fd - J[:, k]) / np.abs(J[:, k])))
        assert min(errs) < 1e-6, errs
        assert errs[1] < errs[0]  # the error decreases with the step before it plateaus
