"""Issue #25: the design layer refuses what would be silently wrong - an objective weight <= 0 (it would
maximise the ride), bounds of a variable that is not varied, a variable given twice, eta or mu outside
[0, 1), a non-finite budget, a track shorter than the vehicle - and an infeasible problem is reported as
"infeasible: the energy budget cannot be met within the bounds", not as a solver failure."""

import math

import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax import design
from railsusp_jax.design import DesignSpace, OptimizationError, parse_objective, parse_vary


@pytest.fixture(scope="module")
def track():
    return rs.bundled_track("section1").crop(0.0, 200.0)


@pytest.mark.parametrize("spec,needle", [("yca:-1", "weight of 'yca' must be finite and > 0"),
                                         ("yca:0", "must be finite and > 0"), ("yca:nan", "finite and > 0"),
                                         ("yca:inf", "finite and > 0"), ("yca:1,psic:-0.5", "weight of 'psic'"),
                                         ("yca:1,yca:2", "term 'yca': ride index given twice"),
                                         ("ycb", "term 'ycb': unknown ride index")])
def test_objective_weights_must_be_positive(spec, needle):
    """--objective yca:-1 maximised the ride at 32e2feb."""
    with pytest.raises(ValueError, match=rf"^objective: .*{needle}"):
        parse_objective(spec)


def test_objective_tuples_follow_the_same_rules(track):
    with pytest.raises(ValueError, match="weight of 'yca'"):
        rs.CoDesignProblem(track, space="rho4", objective=(("yca", -1.0),))
    assert parse_objective("yca:1, psic:0.5") == (("yca", 1.0), ("psic", 0.5))


@pytest.mark.parametrize("vary,bounds,needle", [
    ("rho", "k_t=0.1:1", "a bound for 'k_t', but k_t is not varied; the varied design variables are rho1, rho3, rho4"),
    ("rho", "rho2=0.1:1", "rho2 is held at its start value to fix the common scale"),
    ("rho4", "K_p=1:10", "'pi_kp', but pi_kp is not varied"),
])
def test_bounds_of_a_variable_that_is_not_varied_are_refused(vary, bounds, needle):
    """--bounds k_t=... with --vary rho was ignored at 32e2feb."""
    with pytest.raises(ValueError, match=rf"^bounds: .*{needle}"):
        DesignSpace.from_spec(vary, bounds=bounds)
    assert DesignSpace.from_spec("rho4,k_t", bounds="k_t=0.1:1").bounds[1] == (0.1, 1.0)
    assert DesignSpace.from_spec("pi_kp", bounds="K_p=1:10").bounds == ((1.0, 10.0),)


@pytest.mark.parametrize("spec", ["rho1,rho1", "rho,rho4", "pi,K_p", "actuator,k_t"])
def test_a_design_variable_given_twice_is_refused(spec):
    with pytest.raises(ValueError, match=r"^vary: design variable '.*' given twice"):
        parse_vary(spec)


@pytest.mark.parametrize("make,needle", [
    (lambda: design.IdealActuator(eta=1.5), "eta"), (lambda: design.IdealActuator(eta=1.0), "eta"),
    (lambda: design.Store(mu=1.0), "mu"), (lambda: design.Store(mu=-0.1), "mu"),
    (lambda: design.IdealActuator(eta=math.nan), "eta"),
])
def test_loss_coefficients_outside_the_half_open_unit_interval_are_refused(make, needle):
    """eta = 1.5 gave "SLSQP did not converge: Positive directional derivative" at 32e2feb."""
    with pytest.raises(ValueError, match=rf"^{needle}: a loss coefficient must lie in \[0, 1\)"):
        make()


def test_at_refuses_what_the_constructor_refuses(track):
    prob = rs.CoDesignProblem(track, space="rho4")
    for kw, needle in (({"eta": 1.5}, "eta"), ({"mu": -0.5}, "mu"), ({"budget": math.nan}, "budget")):
        with pytest.raises(ValueError, match=rf"^{needle}:"):
            prob.at(**kw)
    assert prob.at(eta=0.2, mu=0.1, budget=-1.0).eta == 0.2
    assert prob.at(eta=1.0, mu=1.0).mu == 1.0  # evaluated there by the design map (its affine end points)


@pytest.mark.parametrize("budget", [math.nan, math.inf, "0", None])
def test_a_budget_that_is_no_number_of_joules_is_refused(track, budget):
    with pytest.raises(ValueError, match="^budget: the energy budget must be a finite number of joules"):
        rs.CoDesignProblem(track, space="rho4", budget=budget)


def test_a_problem_on_a_track_shorter_than_the_vehicle_is_refused(track):
    with pytest.raises(ValueError, match="shorter than the vehicle"):
        rs.CoDesignProblem(track.crop(0.0, 10.0), space="rho4")


def test_the_start_weights_are_checked():
    with pytest.raises(ValueError, match="rho4"):
        DesignSpace.create(("rho1",), rho=(0.01, 0.4, 0.01, 0.0))
    assert DesignSpace.from_spec("rho4", rho=(0.02, 0.4, 0.01, 1e-10)).rho == (0.02, 0.4, 0.01, 1e-10)


class _Space:
    names = ("x0", "x1")

    def x0(self):
        return np.array([0.0, 0.5])

    def log_bounds(self):
        return np.array([-1.0, -1.0]), np.array([1.0, 1.0])


class _Toy:
    """[f, c_W, c_2]: f = |x|^2, an energy-like c_W = need - x0 (infeasible within x0 <= 1 where need > 1) and an
    inactive c_2 = x1 - 5: the part of a problem that the solvers use."""

    values_from_jacobian = False
    budget = -7.0

    def __init__(self, need):
        self.need, self.space = need, _Space()

    def constraint_names(self):
        return ["W[toy]", "c2"]

    def compiled_jacobian(self, x):
        x = np.asarray(x, dtype=float)
        return (np.array([x @ x, self.need - x[0], x[1] - 5.0]),
                np.array([2 * x, [-1.0, 0.0], [0.0, 1.0]]))

    def compiled_vector(self, x):
        return self.compiled_jacobian(x)[0]

    def describe(self, x):
        return {n: float(v) for n, v in zip(self.space.names, x)}

    def signature(self):
        return {"problem": "toy", "need": self.need}


def test_an_infeasible_problem_is_reported_as_infeasible():
    """An infeasible budget gave "SLSQP did not converge: Positive directional derivative" at 32e2feb."""
    with pytest.raises(OptimizationError, match=r"^infeasible: the energy budget \(W <= -7 J: W\[toy\]\) cannot be "
                                                r"met within the bounds of x0, x1 \(no move within the bounds lowers "
                                                r"the largest normalised violation, 1, at \{'x0': (1\.0|0\.99999)"):
        rs.optimize(_Toy(need=2.0), rs.SLSQP(maxiter=20))
    assert rs.optimize(_Toy(need=0.5), rs.SLSQP(maxiter=20)).design["x0"] == pytest.approx(0.5)


def test_the_feasibility_phase_moves_to_the_least_violation():
    from railsusp_jax.design._evaluator import Evaluator
    from railsusp_jax.design._solvers import least_violation, violation_stationary
    lo, hi = _Space().log_bounds()
    x = np.array([0.0, 0.0])
    xs, t = least_violation(Evaluator(_Toy(need=2.0)), x, lo, hi)  # c_W falls with x0 up to its bound
    assert xs[0] == pytest.approx(1.0) and t == pytest.approx(1.0)
    xs, t = least_violation(Evaluator(_Toy(need=0.5)), x, lo, hi)  # a feasible point exists
    assert t <= 1e-6 and xs[0] >= 0.5 - 1e-6
    G, c = np.array([[-1.0, 0.0], [0.0, 1.0]]), np.array([1.0, -5.0])
    assert violation_stationary(np.array([1.0, 0.0]), G, c, lo, hi)  # at the bound x0 = 1: no move lowers it
    assert not violation_stationary(np.array([0.0, 0.0]), G, c, lo, hi)


def test_optimize_reports_an_infeasible_budget_in_one_line(tmp_path, capsys):
    from railsusp_jax.cli import main
    from railsusp_jax.track import write_track
    f = tmp_path / "s200.csv"
    write_track(f, rs.bundled_track("section1").crop(0.0, 200.0))
    rc = main(["optimize", "--tracks", str(f), "--vary", "rho4", "--budget", "-10000", "--validate", "none",
               "--maxiter", "5", "--quiet"])
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert rc == 3 and len(err) == 1
    assert err[0].startswith("railsusp: error: infeasible: the energy budget (W <= -10000 J: W[s200]) cannot be met "
                             "within the bounds of rho4")
