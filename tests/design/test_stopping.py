"""The stopping rule of every solver (#26): no improvement of objective and feasibility for a number of
iterations ends a run; feasible = converged (with its KKT residual), infeasible = never a success."""

import numpy as np
import pytest

from railsusp_jax.design import RESULTS, SLSQP, AugmentedLagrangian, CoDesignProblem, TrustConstr, optimize
from railsusp_jax.design._solution import FEASIBILITY_TOL
from railsusp_jax.design._solvers import StallRule


def test_stall_rule_counts_iterates_without_improvement():
    s = StallRule(3, rtol=1e-9, vtol=1e-9)
    x = np.zeros(2)
    # infeasible iterates that lower the objective or the violation improve
    assert not s.update(x, 10.0, 0.0)
    assert not s.update(x + 1, 9.0, 1e-2)  # lower objective
    assert not s.update(x + 2, 9.5, 1e-4)  # lower violation
    assert s.since == 0
    assert not s.update(x + 3, 9.2, 5e-10)  # lower objective than iterate 0, lower violation than 1 and 2
    # cycling at the optimum (changes below the tolerances) stalls after 3 iterates
    assert not s.update(x + 4, 9.2 - 1e-12, 0.0)
    assert not s.update(x + 5, 9.2 + 1e-12, 2e-11)
    assert s.since == 2
    assert s.update(x + 6, 9.2, 1e-12)
    np.testing.assert_array_equal(s.best(), x + 4)  # least objective among those within vtol
    # a rejected (unstable) trial point never improves
    s2 = StallRule(1, 1e-9, 1e-9)
    s2.update(x, 1.0, 0.0)
    assert s2.update(x + 1, -5.0, 0.0, rejected=True)
    # an infeasible run's best is its least violation
    s3 = StallRule(None, 1e-9, 1e-9)
    s3.update(x, 1.0, 0.5)
    s3.update(x + 1, 2.0, 0.1)
    assert not s3.update(x + 2, 3.0, 0.2) and s3.best()[0] == 1.0  # None: never stalls
    # no feasible iterate yet: no stall, however long nothing improves; the first feasible one may end it
    s5 = StallRule(2, 1e-9, 1e-9)
    s5.update(x, 1.0, 0.1)
    assert not any(s5.update(x + k, 1.0, 0.2) for k in range(1, 6)) and s5.since == 5
    assert s5.update(x + 6, 1.0, 0.0) is False and s5.update(x + 7, 1.0, 0.0) is False  # improved, then 1
    assert s5.update(x + 8, 1.0, 0.0)
    # an iterate that rides better by spending a little (within FEASIBILITY_TOL, beyond vtol) is not the best
    s4 = StallRule(3, 1e-9, 1e-9)
    s4.update(x, 5.0, 0.0)
    s4.update(x + 1, 4.9, 0.5 * FEASIBILITY_TOL)
    assert s4.best()[0] == 0.0


@pytest.mark.parametrize("bad", [0, -1, 2.5, True])
def test_stall_iterations_refused(bad):
    with pytest.raises(ValueError, match="stall_iterations"):
        StallRule(bad, 1e-9, 1e-9)
    with pytest.raises(ValueError, match="stall_rtol"):
        StallRule(3, float("nan"), 1e-9)


@pytest.fixture(scope="module")
def short_problem(params, short_track):
    return CoDesignProblem((short_track,), params, "rho")


def test_stalled_slsqp_run_is_converged_with_its_kkt_residual(short_problem):
    """Started at its optimum with ftol 0 SLSQP itself never reports convergence: the stopping rule ends it
    after ``stall_iterations`` iterates without improvement, as a success with its KKT residual."""
    r0 = optimize(short_problem, SLSQP(strict=False))
    r = optimize(short_problem, SLSQP(tol=0.0, strict=True, maxiter=50), x0=r0.x)
    assert r.result is RESULTS.successful and r.message.startswith("stalled")
    assert r.stats.iterations <= 3 + 1  # the start and 3 iterates without improvement
    assert r.max_violation <= FEASIBILITY_TOL
    assert np.isfinite(r.kkt_residual) and r.kkt_residual < 1e-4
    assert r.objective == pytest.approx(r0.objective, rel=1e-9)
    # without the rule the same run is not ended by it
    off = optimize(short_problem, SLSQP(tol=0.0, strict=False, maxiter=8, stall_iterations=None), x0=r0.x)
    assert not off.message.startswith("stalled")


def test_kkt_residual_and_active_set_of_an_interior_end(short_problem):
    """An end a little inside the binding energy constraint (an interior-point end) is measured against the
    KKT conditions with complementarity: the energy constraint is active (binding), the residual is not the
    1.0 of |grad f| / |grad f| that an empty active set gives."""
    r0 = optimize(short_problem, SLSQP(strict=False))
    lo, hi = short_problem.space.log_bounds()
    from railsusp_jax.design._solution import fitted_multipliers, active_mask
    # a point 1e-3 (normalised: 0.01 J) inside W <= 0 along -grad c_W
    v, J = (np.asarray(a) for a in short_problem.compiled_jacobian(r0.x))
    g = J[1]
    x = r0.x - 1e-3 * g / (g @ g)
    v, J = (np.asarray(a) for a in short_problem.compiled_jacobian(x))
    assert -2e-3 < v[1] < -5e-4
    lam, kkt = fitted_multipliers(x, J, v[1:], lo, hi)
    assert lam[0] == pytest.approx(r0.multipliers[0], rel=0.05)
    assert 1e-6 < kkt < 0.1
    assert active_mask(v[1:], lam, J)[0] and not active_mask(v[1:], lam, J)[1:].any()


@pytest.mark.slow
@pytest.mark.parametrize("solver", [TrustConstr(strict=False, maxiter=60), AugmentedLagrangian()])
def test_every_solver_reports_the_same_optimum(short_problem, solver):
    r0 = optimize(short_problem, SLSQP(strict=False))
    r = optimize(short_problem, solver)
    assert r.objective == pytest.approx(r0.objective, rel=2e-3)
    assert "W[section1-400m]" in r.active and r.kkt_residual < 0.1
