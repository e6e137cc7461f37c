"""Robust journeys (#28 item 4): a journey set equals each journey's own problem, the pooled tolerance bound
equals its NumPy formula, and its gradient (the chain rule through the sets' Jacobians) central differences."""

import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.design import IdealActuator, JourneyProblem, Limits, ScheduleSpace, Store
from railsusp_jax.design._chance import tolerance_factor
from railsusp_jax.design._robust_journey import CHUNK, JourneySet, RobustJourneyProblem
from railsusp_jax.track import Route, Segment
from tests._helpers import assert_rows_match_steps, problem_step_study

#: steps of the step study in the log design entries (relative changes of the raw values)
LOG_STEPS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6, 1e-7)
#: the steps the test checks: the study's best step of every entry lies among them (each point costs one call of
#: the Jacobian program that serves the problem's values)
CHECK_STEPS = LOG_STEPS[1:4]
#: journeys per speed level (two levels: 20, the tolerance bound's minimum; 10 = one full chunk and a padded one)
PER_LEVEL = 10


def _journey(seed: int, factor: float) -> Route:
    """Two 150 m segments (synthetic realisations, seeded; named alike so that journeys share programs) at
    50 and 35 m/s x ``factor``, a stop after the first."""
    a = rs.synthesize_track("german-low", length_m=150.0, rms_mm=1.5, seed=2 * seed, name="a")
    b = rs.synthesize_track("german-low", length_m=150.0, rms_mm=1.5, seed=2 * seed + 1, name="b")
    return Route((Segment(a, 50.0 * factor, dwell_s=20.0), Segment(b, 35.0 * factor)))


SPACE = ScheduleSpace("rho", (35.0, 50.0))


def _problem(route):
    return JourneyProblem(route, space=SPACE, actuator=IdealActuator(eta=0.35), store=Store(mu=0.1),
                          limits=Limits(lateral_acceleration_m_s2=0.0))


@pytest.fixture(scope="module")
def sets():
    out = []
    for k, f in enumerate((1.0, 0.9)):
        routes = [_journey(100 * k + j, f) for j in range(PER_LEVEL)]
        out.append((routes, JourneySet(_problem(routes[0]), routes)))
    return out


def _x():
    x = np.asarray(SPACE.x0(), dtype=float).copy()
    x[SPACE.names.index("rho4@50")] += np.log(0.6)
    x[SPACE.names.index("rho1@35")] += np.log(1.5)
    return x


def test_journey_set_equals_each_journeys_problem(sets):
    """Rows and Jacobian of a set (vmapped in chunks, the last padded) equal each journey's own JourneyProblem
    (its objective and constraints; the last row, E+ + |E-|, equals the sum of its segments' throughput)."""
    routes, s = sets[0]
    assert s.journeys == PER_LEVEL and s.chunks == 2 and PER_LEVEL < 2 * CHUNK
    x = _x()
    v, J, m = s.evaluation(x)
    assert v.shape[0] == PER_LEVEL and J.shape == v.shape + (SPACE.size,)
    for j in (0, PER_LEVEL - 1):  # the first chunk's first journey and the padded chunk's real one
        own = _problem(routes[j])
        vj, Jj = (np.asarray(a) for a in own.compiled_jacobian(x))
        np.testing.assert_allclose(v[j, :-1], vj, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(J[j, :-1], Jj, rtol=1e-10, atol=1e-12)
        mj, _ = own.compiled_evaluation(x)
        throughput = np.sum(np.asarray(mj["W"]) / np.asarray(mj["W_norm"]))
        assert v[j, -1] == pytest.approx(throughput, rel=1e-12) and throughput > 0
        np.testing.assert_allclose(m["W_exact"][j], np.asarray(mj["W_exact"]), rtol=1e-12, atol=1e-12)
    # another journey set of the same layout has other rows (the tracks are data, not constants of the program)
    assert np.max(np.abs(v[0] - v[1])) > 1e-6


def test_pooled_bound_is_the_tolerance_formula(sets):
    prob = RobustJourneyProblem([s for _, s in sets], 0.9)
    x = _x()
    v, _ = prob.compiled_jacobian(x)
    rows = np.concatenate([s.evaluation(x)[0][:, [0, 1, -1]] for _, s in sets])
    w = rows[:, 1] * 10.0 / rows[:, 2]
    k = tolerance_factor(2 * PER_LEVEL, 0.9, 0.05)
    assert v[0] == pytest.approx(np.mean(rows[:, 0]), rel=1e-13)
    assert v[1] == pytest.approx(100.0 * (np.mean(w) + k * np.std(w, ddof=1)), rel=1e-10, abs=1e-12)
    assert len(v) == 1 + len(prob.constraint_names())
    assert prob.constraint_names()[0] == "W_ratio_tolerance_bound[0.9]"
    rep = prob.report(x)
    assert rep["chance_constraint"]["journeys"] == 2 * PER_LEVEL and len(rep["journeys"]["W_ratio"]) == 2 * PER_LEVEL
    np.testing.assert_allclose(rep["journeys"]["W_ratio"], w, rtol=1e-12)


def test_pooled_gradient_matches_central_differences(sets):
    """d(mean ride) and d(tolerance bound) / d(knot weights) by the chain rule through the sets' forward-mode
    Jacobians, against central differences.

    Step study (steps in the log design entries; relative error of the central difference, measured):

    =============  =======  =======  =======  =======  =======  =======
    row, entry     1e-2     1e-3     1e-4     1e-5     1e-6     1e-7
    =============  =======  =======  =======  =======  =======  =======
    ride rho1@35   4.2e-6   3.8e-8   2.2e-8   7.7e-8   4.7e-7   4.9e-6
    ride rho3@35   5.2e-6   3.2e-8   1.6e-7   2.0e-6   4.2e-6   4.5e-5
    ride rho4@50   4.2e-6   4.2e-8   1.2e-9   6.3e-9   5.6e-8   1.1e-6
    bound rho1@35  5.3e-4   9.7e-6   3.4e-9   2.8e-6   9.9e-6   2.0e-4
    bound rho4@35  1.4e-3   1.9e-5   8.7e-8   3.5e-7   7.8e-6   4.9e-5
    bound rho3@50  7.8e-6   1.0e-7   1.4e-7   9.0e-8   1.0e-5   5.1e-5
    bound rho4@50  3.4e-5   1.8e-8   1.1e-8   5.1e-8   7.1e-8   9.5e-6
    =============  =======  =======  =======  =======  =======  =======

    The bound (mean + k sd of 20 work ratios) is curved more than the ride (the 1e-2 difference is off by up to
    1e-3); every entry's best step agrees to 1e-7 or better, round-off takes over below 1e-5. An entry passes
    where its best step of 1e-3, 1e-4, 1e-5 (``CHECK_STEPS``: the best of every entry of the study) agrees to 1e-6
    relative or to 1e-6 of its row's largest derivative.
    """
    prob = RobustJourneyProblem([s for _, s in sets], 0.95)
    x0 = _x()
    _, J = prob.compiled_jacobian(x0)
    # rows 0: mean journey y_ca (mm/s^2), 1: the bound (scaled by 100)
    assert_rows_match_steps(J, problem_step_study(prob, x0, CHECK_STEPS), SPACE.names)


def test_bad_sets_are_refused(sets):
    (routes, s), (_, s2) = sets
    with pytest.raises(ValueError, match="at least 20 training journeys, got 10"):
        RobustJourneyProblem([s], 0.9)
    with pytest.raises(ValueError, match=r"q: the share of self-powered journeys, 0.5 <= q < 1, got 1"):
        RobustJourneyProblem([s, s2], 1.0)
    with pytest.raises(ValueError, match="journey 2 has another layout"):
        JourneySet(_problem(routes[0]), [routes[0], _journey(7, 1.1)])
    with pytest.raises(ValueError, match="labels: one per journey"):
        RobustJourneyProblem([s, s2], 0.9, labels=("a",))


def test_sets_of_equal_structure_pool_and_others_are_refused(sets):
    """Sets built with equal (not identical) spaces pool; another actuator is refused."""
    (routes, s), _ = sets
    twin = JourneySet(JourneyProblem(routes[0], space=ScheduleSpace("rho", (35.0, 50.0)), actuator=IdealActuator(eta=0.35),
                                     store=Store(mu=0.1), limits=Limits(lateral_acceleration_m_s2=0.0)), routes)
    assert RobustJourneyProblem([s, twin], 0.9).journeys == 2 * PER_LEVEL
    other = JourneySet(JourneyProblem(routes[0], space=SPACE, actuator=IdealActuator(eta=0.2), store=Store(mu=0.1),
                                      limits=Limits(lateral_acceleration_m_s2=0.0)), routes)
    with pytest.raises(ValueError, match="one ScheduleSpace, actuator and store"):
        RobustJourneyProblem([s, other], 0.9)
