"""Issue #5 Must-show lines: optimum beats K_o at W = 0 (active), KKT, SLSQP = augmented Lagrangian,
vmapped design map = single optimisations, electromechanical design self-powered on three tracks."""

import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.control import K_O_RHO
from railsusp_jax.design import (SLSQP, AugmentedLagrangian, CoDesignProblem, DesignSpace, ElectromechanicalActuator,
                                 GuardedProblem, Limits, optimize)
from railsusp_jax.studies._batch import lqr_study, passive_study
from railsusp_jax.track import make_track


@pytest.fixture(scope="module")
def opt(params, section1):
    """--vary rho on section1, eta 35 %, mu 0 (rho2 holds the scale gauge)."""
    space = DesignSpace.create(("rho1", "rho2", "rho3", "rho4"))
    return optimize(CoDesignProblem((section1,), params, space).at(eta=0.35, mu=0.0))


def _ko_line_at_zero_energy(params, track, eta=0.35, mu=0.0):
    """The paper's procedure (Fig 3): rho1 = rho3 = 0.01, rho2 = 0.4, rho4 raised until W = 0."""
    from scipy.optimize import brentq

    def study(l4):
        return lqr_study(params, track, np.array([0.01, 0.4, 0.01, 10.0**l4]))

    def W(l4):
        s = study(l4)
        return (1 + eta) * float(s["A_plus"]) - (1 - mu) * (1 - eta) * float(s["A_minus"])

    l4 = brentq(W, np.log10(K_O_RHO[3]) - 1, np.log10(K_O_RHO[3]) + 1.5, xtol=1e-10)
    return 10.0**l4, float(study(l4)["yca"]) * 1e3


def test_optimum_beats_the_paper_Ko_line_at_zero_energy(opt, params, section1):
    """On the calibrated section1 the paper's K_o itself is not self-powered at eta 35 %, mu 0 (W ~ +6.7 J,
    as Table II's works imply; Table I prints -1.3 J); the comparison is with the self-powered design on
    K_o's line (rho4 raised to W = 0), which the optimum, free in rho1, rho3, rho4, must beat."""
    ko = lqr_study(params, section1, np.asarray(K_O_RHO))
    assert 1.35 * float(ko["A_plus"]) - 0.65 * float(ko["A_minus"]) > 0  # K_o spends energy here
    rho4_line, yca_line = _ko_line_at_zero_energy(params, section1)
    assert rho4_line > K_O_RHO[3]
    W = 10.0 * opt.c[0]
    assert W <= 1e-6  # self-powered
    assert abs(W) < 1e-3 and "W[section1]" in opt.active  # the energy constraint is active
    assert opt.objective < 0.995 * yca_line  # better than the paper's procedure at the same energy
    # the smoothed energy used by the optimiser agrees with the exact one at the optimum (0.01 W width)
    d = opt.design
    s = lqr_study(params, section1, np.array([d["rho1"], d["rho2"], d["rho3"], d["rho4"]]))
    assert abs(1.35 * float(s["A_plus"]) - 0.65 * float(s["A_minus"]) - W) < 0.05
    assert float(s["yca"]) * 1e3 == pytest.approx(opt.objective, rel=1e-12)


def test_kkt_conditions_hold(opt):
    """Projected gradient of the Lagrangian with SLSQP's own multipliers, and with NNLS-fitted ones."""
    lam = opt.solver_multipliers
    assert np.all(lam >= -1e-8)
    assert lam[0] > 0.5  # energy multiplier: the constraint binds
    assert np.all(lam[1:] < 1e-8)  # strokes and stability are slack
    assert opt.kkt_residual_at(lam) < 1e-4
    assert opt.kkt_residual < 1e-4
    np.testing.assert_allclose(opt.multipliers[0], lam[0], rtol=1e-3)
    # a wrong multiplier must fail the check (the test can fail)
    assert opt.kkt_residual_at(lam * 1.5) > 1e-2


def test_gauge_scale_invariance(params, section1):
    """K(c rho) = K(rho): the reason rho2 is held when all four weights are free."""
    from railsusp_jax.control import lqr_design
    r = jnp.asarray(K_O_RHO)
    np.testing.assert_allclose(lqr_design(params, 7.3 * r).K, lqr_design(params, r).K, rtol=1e-8, atol=1e-12)
    assert DesignSpace.create(("rho1", "rho2", "rho3", "rho4")).names == ("rho1", "rho3", "rho4")
    assert DesignSpace.create(("rho1", "rho2", "rho3", "rho4"), fix_scale=False).gauge is None


@pytest.fixture(scope="module")
def short_problem(params, section1):
    """First 200 m of section1: the vmapped augmented Lagrangian is slow on 2 CPU cores. (On the first 100 m of
    the calibrated section1, half of them its fade-in, W <= 0 cannot be met within the weight bounds.)"""
    t = make_track(section1.distance[:801], section1.lateral[:801], name="section1-200m")
    return CoDesignProblem((t,), params, DesignSpace.create(("rho13", "rho2", "rho4")))


@pytest.fixture(scope="module")
def dmap(short_problem):
    """The augmented Lagrangian at every (eta, mu) of the grid (etas x mus), one solve per point."""
    etas, mus = [0.30, 0.40], [0.05]
    return {"eta": etas, "mu": mus,
            "solutions": [[optimize(short_problem.at(eta=e, mu=m), AugmentedLagrangian()) for m in mus] for e in etas]}


@pytest.mark.slow
def test_design_map_matches_single_slsqp_optimisations(short_problem, dmap):
    """The augmented Lagrangian (pure JAX, optax L-BFGS) agrees with SLSQP point by point."""
    for i, eta in enumerate(dmap["eta"]):
        for j, mu in enumerate(dmap["mu"]):
            r = optimize(short_problem.at(eta=eta, mu=mu))
            a = dmap["solutions"][i][j]
            assert a.solver == "auglag"
            assert a.max_violation < 1e-8
            assert a.objective == pytest.approx(r.objective, rel=1e-6)
            np.testing.assert_allclose(a.x, r.x, atol=1e-4)  # log design
            np.testing.assert_allclose(a.solver_multipliers[0], r.solver_multipliers[0], rtol=1e-3)


@pytest.mark.slow
def test_design_map_trend(dmap):
    """Higher actuator loss leaves less to spend: the best ride gets worse."""
    obj = np.array([[a.objective for a in row] for row in dmap["solutions"]])
    assert obj[1, 0] > obj[0, 0]


@pytest.fixture(scope="module")
def three_short(params):
    return tuple(make_track(t.distance[:801], t.lateral[:801], name=f"{t.name}-200m")
                 for t in (rs.bundled_track(n) for n in ("section1", "section2", "section3")))


@pytest.mark.slow
def test_electromechanical_design_self_powered_on_three_tracks(params, three_short):
    """mu = 15 %: one design (rho4, k_t, n) with W_elec <= 0 on all three tracks at once (200 m of each here;
    the full tracks with rho13, rho4, k_t, n, r_arm free: experiments/optimised.py and the README)."""
    space = DesignSpace.create(("rho4", "k_t", "n"))
    # without the curving constraint (#26): at 1 m/s^2 the passive vehicle already needs 65.7 / 64.2 mm on the
    # full sections 2 / 3 (settled 45.7 + dynamic), K_o 73.7 / 70.4 mm, over the 60 mm limit; with it no
    # (rho4, k_t, n) design was found feasible here (W[section3-200m] 0.6 J over). This test is about W_elec.
    prob = CoDesignProblem(three_short, params, space, actuator=ElectromechanicalActuator(),
                           limits=Limits(lateral_acceleration_m_s2=0.0)).at(eta=0.35, mu=0.15)
    r = optimize(prob, SLSQP(maxiter=60, strict=False))
    rep = prob.report(r.x)
    assert r.max_violation < 1e-6
    for t in three_short:
        d = rep["per_track"][t.name]
        assert d["W_J"] <= 1e-5
        assert d["peak_motor_speed_rpm"] <= 3000 * (1 + 1e-6)
        pas = float(passive_study(params, t)["yca"]) * 1e3
        assert d["ride"]["yca"] < 0.8 * pas  # a real improvement over passive on every track
    assert rep["min_damping_ratio"] >= 0.003 - 1e-8 and rep["spectral_abscissa"] < -0.02


@pytest.mark.slow
def test_stalled_line_search_is_restarted(params):
    """On the calibrated section2, SLSQP's line search stalls (mode 8) with W <= 0 met only to ~4e-5 J; the
    driver restarts from there instead of failing (this ended `railsusp reproduce` before the restart)."""
    space = DesignSpace.create(("rho1", "rho2", "rho3", "rho4"))
    # without the curving constraint (#26): on section2 at 1 m/s^2 even the passive vehicle needs 65.7 mm (K_o
    # 73.7 mm) of the 60 mm stroke, and no feasible LQR design was found with it; this test is about the restart
    r = optimize(CoDesignProblem((rs.bundled_track("section2"),), params, space,
                                 limits=Limits(lateral_acceleration_m_s2=0.0)).at(eta=0.35, mu=0.0))
    assert r.max_violation <= 1e-6 and r.kkt_residual < 1e-4
    assert "W[section2]" in r.active


@pytest.mark.slow
def test_guarded_design_improves_the_guarded_ride(params, short_track):
    """K_o's weights under the guard (ideal actuator, mu 15 %), on 200 m started 1 J below the ceiling so that the
    guard acts: the optimum rides better than the paper's K_o under the same guard, with the final storage
    constraint met (the Jacobian is FD-checked in tests/control/test_switching.py)."""
    from railsusp_jax.control import SwitchingSettings

    s = SwitchingSettings(E_ini=-49.0, E_th=-50.0, mu=0.15)
    short_track = short_track.crop(0.0, 200.0)
    gp = GuardedProblem(short_track, params, s, budget=0.0)
    r = optimize(gp, SLSQP(maxiter=6, tol=1e-9, strict=False))
    rep = gp.report(r.x)
    assert rep["final_storage_J"] <= s.E_ini + 1e-4
    start = r.history[0]  # the paper's K_o (rho1 = rho3, rho4)
    np.testing.assert_allclose(start["x"], np.log([K_O_RHO[0], K_O_RHO[3]]), rtol=0, atol=1e-12)
    assert r.objective < start["objective"] - 1e-3
    assert rep["max_rise_J"] <= s.guard_margin_J + 0.5
    v = np.asarray(gp.compiled_vector(jnp.log(jnp.array([r.design["rho1"], r.design["rho4"]]))))
    assert v[0] == pytest.approx(r.objective, rel=1e-12)


class _ToyProblem:
    """[f, c1, c2] of x in R^3: f = |x|^2, c1 = 1 - x0 - x1^3 (nonlinear, active), c2 = x2 - 5 (inactive); the
    part of a problem that :class:`~railsusp_jax.design._evaluator.Evaluator` uses."""

    values_from_jacobian = False

    def constraint_names(self):
        return ["c1", "c2"]

    def compiled_jacobian(self, x):
        x = np.asarray(x, dtype=float)
        v = np.array([x @ x, 1.0 - x[0] - x[1] ** 3, x[2] - 5.0])
        J = np.array([2 * x, [-1.0, -3 * x[1] ** 2, 0.0], [0.0, 0.0, 1.0]])
        return v, J

    def compiled_vector(self, x):
        return self.compiled_jacobian(x)[0]

    def describe(self, x):
        return {f"x{i}": float(v) for i, v in enumerate(x)}


def test_slightly_infeasible_stall_is_projected_onto_the_active_constraints():
    """SLSQP can stop ("Positive directional derivative") with an active constraint violated by ~1e-6
    (seen at a design-map grid point): the SLSQP solver then takes Gauss-Newton steps on the active constraints."""
    from railsusp_jax.design._evaluator import Evaluator
    from railsusp_jax.design._solvers import restore_feasibility
    lo, hi = np.full(3, -10.0), np.full(3, 10.0)
    x = np.array([0.3, 0.9, 0.2])
    x[0] = 1.0 - x[1] ** 3 - 2e-6  # c1 = 2e-6: violated by a hair
    ev = Evaluator(_ToyProblem())
    raw = _ToyProblem().compiled_jacobian
    v0, _ = raw(x)
    assert 1e-6 < v0[1] < 1e-5
    xr = restore_feasibility(ev, x, lo, hi)
    v, _ = raw(xr)
    assert v[1:].max() <= 1e-9 and abs(v[1]) <= 1e-9  # on the active constraint, the inactive one untouched
    assert np.linalg.norm(xr - x) < 1e-5 and xr[2] == x[2]
    # a start far outside, or already feasible, is left alone
    assert restore_feasibility(ev, np.array([0.0, 0.0, 0.0]), lo, hi) is None
    assert restore_feasibility(ev, np.array([0.5, 0.9, 0.0]), lo, hi) is None
    # the fixed variable at its bound stays there
    lo2 = lo.copy()
    lo2[1] = x[1]
    xb = restore_feasibility(ev, x, lo2, hi)
    assert xb[1] == x[1] and abs(raw(xb)[0][1]) <= 1e-9
