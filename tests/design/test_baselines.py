"""Honest baselines (#26): K_o as it is and K_o's family (rho4 alone varied) held to the optimum's constraints."""

import dataclasses
import time

import numpy as np
import pytest

from railsusp_jax.control import K_O_RHO
from railsusp_jax.design import SLSQP, CoDesignProblem, IdealActuator, Store, optimize
from railsusp_jax.design._baselines import family_problem, improvement_percent, paper_baselines
from railsusp_jax.design._problem import ENERGY_SCALE_J
from railsusp_jax.design._solution import FEASIBILITY_TOL


@pytest.fixture(scope="module")
def case(params, short_track):
    prob = CoDesignProblem((short_track,), params, "rho", IdealActuator(eta=0.35), Store(mu=0.0))
    return prob, optimize(prob, SLSQP(strict=False)), paper_baselines(prob)


def test_family_meets_the_same_energy_constraint_on_the_rho4_line(case):
    prob, r, b = case
    ko, fam = b["paper_K_o"], b["paper_family"]
    name = prob.track_names[0]
    assert fam.feasible and fam.max_violation <= FEASIBILITY_TOL
    assert fam.W_J[name] <= prob.budget + ENERGY_SCALE_J * FEASIBILITY_TOL  # the optimum's W <= budget
    assert abs(fam.W_J[name] - prob.budget) < 1e-3  # binding: the ride improves as rho4 falls
    for i, k in enumerate(("rho1", "rho2", "rho3")):  # on K_o's line
        assert fam.design[k] == ko.design[k] == pytest.approx(K_O_RHO[i], rel=1e-12)
    assert ko.rho4 == pytest.approx(K_O_RHO[3], rel=1e-12)
    # raised where K_o overspends, lowered where it has a surplus
    assert (fam.rho4 > ko.rho4) == (ko.W_J[name] > prob.budget)
    assert ko.feasible == (ko.W_J[name] <= prob.budget + ENERGY_SCALE_J * FEASIBILITY_TOL)
    # the best member of the line: 1 % of rho4 either way is infeasible or rides worse
    line = family_problem(prob)
    for d in (-0.01, 0.01):
        v = np.asarray(line.compiled_vector(np.log([fam.rho4]) + d))
        assert v[1:].max() > FEASIBILITY_TOL or v[0] > fam.objective_mm_s2


def test_optimum_is_at_least_as_good_as_the_family(case):
    prob, r, b = case
    fam = b["paper_family"]
    assert r.objective <= fam.objective_mm_s2 * (1 + 1e-9)
    imp = improvement_percent(r.objective, fam)
    assert imp == pytest.approx(100 * (1 - r.objective / fam.objective_mm_s2), rel=1e-12) and imp >= 0
    js = fam.to_json()
    assert set(js) >= {"rho4", "objective_mm_s2", "W_J", "feasible"}


def test_family_runs_on_the_problems_own_programs(case, params, short_track):
    """Where rho4 is free and the start is K_o's point, the family is the problem restricted to its rho4
    coordinate (OnLine): the same values and Jacobian column as a rho4-only problem of its own, and its solve
    compiles nothing after the problem's own solve (counted with jax_log_compiles)."""
    import logging

    import equinox as eqx
    import jax

    from railsusp_jax.design._baselines import OnLine
    from railsusp_jax.design._space import DesignSpace

    prob, r, b = case
    line = family_problem(prob)
    assert isinstance(line, OnLine)
    own = eqx.tree_at(lambda q: q.space, prob, DesignSpace.create(("rho4",), bounds={"rho4": prob.space.bounds[-1]}))
    x = np.log([2.5e-11])
    (v1, j1), (v2, j2) = line.compiled_jacobian(x), own.compiled_jacobian(x)
    np.testing.assert_allclose(np.asarray(v1), np.asarray(v2), rtol=1e-11, atol=1e-13)
    np.testing.assert_allclose(np.asarray(j1), np.asarray(j2), rtol=1e-8, atol=1e-11)
    assert line.describe(x) == pytest.approx(own.describe(x), rel=1e-12)
    seen = []

    class Count(logging.Handler):
        def emit(self, rec):
            if rec.getMessage().startswith("Compiling"):
                seen.append(rec.getMessage().split()[1])

    h, log = Count(), logging.getLogger("jax")
    log.addHandler(h)
    try:
        with jax.log_compiles(True):
            fam = optimize(line, SLSQP(strict=False))
            line.report(fam.x)
    finally:
        log.removeHandler(h)
    assert seen == []
    assert fam.objective == pytest.approx(b["paper_family"].objective_mm_s2, rel=1e-12)
    # a start clipped into user bounds is not K_o's point: the family is a problem of its own
    clipped = CoDesignProblem((short_track,), params, DesignSpace.create(("rho1", "rho3", "rho4"),
                                                                         bounds={"rho1": (0.02, 1.0)}))
    assert not isinstance(family_problem(clipped), OnLine)


@pytest.mark.slow
def test_28t_40ms_case_converges_and_its_family_meets_the_constraint():
    """The #26 case: car body 28 t at 40 m/s on 3 km of German-low track (band 3-70 m, RMS 1.5 mm, seed 2),
    eta 0.35, mu 0.1, rho varied. SLSQP alone cycled here for ~75 iterations after converging by iteration 26;
    the stopping rule ends it as converged. (Its wall time is measured, not asserted: docs/reliability.md.)"""
    from railsusp_jax.model import VehicleParams
    from railsusp_jax.studies import run_codesign
    from railsusp_jax.track import synthesize_track

    p = dataclasses.replace(VehicleParams(), car_body_mass=28000.0, speed=40.0)
    t = synthesize_track("german-low", 3000.0, 0.25, 1.5, (3.0, 70.0), seed=2, name="gl3k_s2")
    prob = CoDesignProblem((t,), p, "rho", IdealActuator(eta=0.35), Store(mu=0.1))
    t0 = time.time()
    res = run_codesign(prob, SLSQP(strict=False), validate=[])
    print(f"28 t case: {time.time() - t0:.1f} s, {res['solver']}")
    assert res["solver"]["success"] and res["kkt_residual"] < 1e-4
    fam = res["baselines"]["paper_family"]
    assert fam["feasible"] and fam["W_J"]["gl3k_s2"] <= ENERGY_SCALE_J * FEASIBILITY_TOL
    assert res["per_track"]["gl3k_s2"]["W_J"] <= ENERGY_SCALE_J * FEASIBILITY_TOL
    assert res["objective"] <= fam["objective_mm_s2"]
    assert res["improvement_vs_paper_family_percent"] >= 0
