"""The journey design problem (#28): its journey equals simulate_journey's, its gradients central differences,
its schedule survives a TOML round trip, its sub-designs (K_o's family, the single design) run on its program."""

import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.control import SpeedSchedule, read_schedule, write_schedule
from railsusp_jax.design import (ElectromechanicalActuator, IdealActuator, JourneyProblem, Limits, ScheduleSpace,
                                 Store)
from railsusp_jax.design._journey import family_design, tied_design
from railsusp_jax.studies._journey import simulate_journey
from railsusp_jax.track import Route, Segment, StoreWindow
from tests._helpers import assert_rows_match_steps, problem_step_study

#: steps of the step study in the log design entries (relative changes of the raw values)
LOG_STEPS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
#: the steps the gradient test checks: the study's best step of every entry lies among them (each point costs one
#: call of the Jacobian program that serves the problem's values)
CHECK_STEPS = LOG_STEPS[2:5]


@pytest.fixture(scope="module")
def route():
    """Three segments of section1 (150 m each; the shortest that still covers the vehicle twice over), a stop
    after the second: a boundary carried over at a speed change and a restart at rest."""
    t = rs.bundled_track("section1")
    a, b, c = t.crop(0.0, 150.0), t.crop(150.25, 300.0), t.crop(300.25, 450.0)
    return Route((Segment(a, 50.0), Segment(b, 35.0, dwell_s=30.0), Segment(c, 45.0)), StoreWindow(initial_J=5.0))


@pytest.fixture(scope="module")
def ideal(route):
    return JourneyProblem(route, space=ScheduleSpace("rho", (35.0, 50.0)), actuator=IdealActuator(eta=0.35),
                          store=Store(mu=0.1), limits=Limits(lateral_acceleration_m_s2=0.5))


def _scheduled_x(space):
    """A schedule whose knots differ (rho4 halved at 50 m/s, rho1 doubled at 35 m/s)."""
    x = np.asarray(space.x0(), dtype=float).copy()
    x[space.names.index("rho4@50")] += np.log(0.5)
    x[space.names.index("rho1@35")] += np.log(2.0)
    return x


def test_journey_equals_simulate_journey(ideal, route, params):
    x = _scheduled_x(ideal.space)
    rep = ideal.report(x)
    sim = simulate_journey(route, params, rho=ideal.space.schedule(x), eta=0.35, mu=0.1)
    for a, b in zip(rep["segments"], sim["segments"]):
        assert a["ride"]["yca"] == pytest.approx(b["ride"]["yca"], rel=1e-10)
        assert a["W_J"] == pytest.approx(b["energy"]["W"], rel=1e-9, abs=1e-9)
    for k in ("yc", "yc1", "yc2", "yca", "psic", "thetac"):
        assert rep["journey"]["ride"][k] == pytest.approx(sim["journey"]["ride"][k], rel=1e-10)
    assert rep["journey"]["W_J"] == pytest.approx(sim["journey"]["energy"]["W"], rel=1e-9, abs=1e-9)
    # the schedule is what changes the design: at the knots' K_o it is K_o's journey
    ko = ideal.report(ideal.space.x0())
    assert abs(ko["journey"]["ride"]["yca"] - rep["journey"]["ride"]["yca"]) > 1e-3


def test_schedule_interpolates_log_weights_and_round_trips(tmp_path, ideal):
    x = _scheduled_x(ideal.space)
    sc = ideal.space.schedule(x)
    r4_35, r4_50 = sc(35.0)[3], sc(50.0)[3]
    assert r4_50 == pytest.approx(0.5 * r4_35, rel=1e-12)
    assert sc(42.5)[3] == pytest.approx(np.sqrt(r4_35 * r4_50), rel=1e-12)  # log-linear: the geometric mean
    assert sc(20.0)[3] == pytest.approx(r4_35, rel=1e-12) and sc(70.0)[3] == pytest.approx(r4_50, rel=1e-12)
    for v in (30.0, 40.0, 47.0, 60.0):
        assert np.allclose(sc(v), np.asarray(ideal.space.base.rho_of(ideal.space.at_speed(x, v))), rtol=1e-12)
    f = write_schedule(tmp_path / "s.toml", sc)
    assert read_schedule(f) == sc
    bad = tmp_path / "bad.toml"
    bad.write_text("[schedule]\nknots_m_s = [50.0, 35.0]\nrho1 = [0.01, 0.01]\nrho2 = [0.4, 0.4]\n"
                   "rho3 = [0.01, 0.01]\nrho4 = [4e-11, 4e-11]\n")
    with pytest.raises(ValueError, match=r"bad.toml: \[schedule\]: .*increasing") as e:
        read_schedule(bad)
    assert "\n" not in str(e.value)
    with pytest.raises(ValueError, match="rho4 has 1 values for 2 knots"):
        SpeedSchedule.from_dict({"knots_m_s": [35.0, 50.0], "rho1": [0.01] * 2, "rho2": [0.4] * 2,
                                 "rho3": [0.01] * 2, "rho4": [4e-11]})


def test_stability_is_checked_between_and_beyond_the_knots(ideal, route):
    v = ideal.stability_speeds
    assert min(v) <= 35.0 and max(v) >= 50.0 and len(v) >= 25
    assert all(s.speed in v for s in route.segments)
    names = ideal.constraint_names()
    assert sum(n.startswith("stability[") for n in names) == len(v)


def test_family_and_single_designs_run_on_the_problem_program(ideal):
    fam, single = family_design(ideal), tied_design(ideal)
    # the family's K_o point and the single design's start are the problem's K_o at every knot
    for sub in (fam, single):
        v_sub, J_sub = sub.compiled_jacobian(sub.space.x0())
        v, J = ideal.compiled_jacobian(ideal.space.x0())
        assert np.allclose(v_sub, v, rtol=1e-14)
    # d/d log rho4 of the family = the sum of the problem's columns of rho4 at each knot
    cols = [i for i, n in enumerate(ideal.space.names) if n.startswith("rho4@")]
    assert np.allclose(np.asarray(fam.compiled_jacobian(fam.space.x0())[1])[:, 0], np.asarray(J)[:, cols].sum(1),
                       rtol=1e-12, atol=1e-14)
    d = fam.describe(fam.space.x0())
    assert np.allclose(d["rho4"], [rs.K_O_RHO[3]] * 2, rtol=1e-14) and np.allclose(d["rho1"], [rs.K_O_RHO[0]] * 2,
                                                                                  rtol=1e-14)


@pytest.fixture(scope="module")
def electromechanical(route):
    """The electromechanical journey with the schedule, k_t and the screw pitch free. substeps 2 (the tests of
    the electromechanical co-design check substep convergence; here only the derivative of what is computed)."""
    space = ScheduleSpace(rs.DesignSpace.create(("rho13", "rho4", "k_t", "n")), (35.0, 50.0))
    return JourneyProblem(route, space=space, actuator=ElectromechanicalActuator(), store=Store(mu=0.1),
                          substeps=2, limits=Limits(lateral_acceleration_m_s2=0.5))


def test_gradients_match_central_differences(electromechanical):
    """d(journey ride) and d(journey W) / d(knot weights, k_t, n) by forward mode against central differences.

    Step study (steps in the log design entries, i.e. relative changes of the raw values; relative error of the
    central difference, measured):

    ==========  =======  =======  =======  =======  =======  =======
    row, entry  1e-2     1e-3     1e-4     1e-5     1e-6     1e-7
    ==========  =======  =======  =======  =======  =======  =======
    ride rho4@50 4.5e-6  4.6e-8   2.5e-9   1.9e-8   1.0e-7   1.5e-6
    ride k_t    1.8      2.7e-3   2.9e-5   2.2e-6   1.8e-5   2.4e-4
    ride n      1.7e-1   9.6e-4   1.0e-5   4.1e-7   4.8e-6   9.9e-5
    W rho4@35   1.5e-4   2.9e-6   1.2e-7   2.1e-9   6.8e-8   6.7e-8
    W k_t       5.7e-1   9.4e-3   1.2e-4   6.8e-6   1.4e-7   6.2e-7
    W n         5.1e-1   8.6e-3   1.1e-4   5.9e-6   2.2e-7   3.7e-7
    ==========  =======  =======  =======  =======  =======  =======

    The energy and the ride are strongly curved in k_t and n (the 1e-2 difference is off by 50-180 %), the
    error falls like h^2 to its best step and rises with round-off below it. An entry passes where its best step
    of 1e-4, 1e-5, 1e-6 (``CHECK_STEPS``: the best of every entry of the study) agrees to 1e-6 relative, or to
    1e-6 of its row's largest derivative (the ride's d/d log k_t is 200 times smaller than its d/d log rho4, and
    its best step stops at 2.2e-6 relative, 4.9e-8 mm/s^2 absolute)."""
    prob = electromechanical
    x0 = np.asarray(prob.space.x0(), dtype=float)
    x0[prob.space.names.index("rho4@50")] += np.log(0.7)
    _, J = prob.compiled_jacobian(x0)
    J = np.asarray(J)
    assert prob.space.names == ("rho13@35", "rho4@35", "rho13@50", "rho4@50", "k_t", "n")
    # rows 0: journey y_ca (mm/s^2), 1: (journey W - budget) / 10 J
    assert_rows_match_steps(J, problem_step_study(prob, x0, CHECK_STEPS), prob.space.names)
