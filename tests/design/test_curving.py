"""Physical limits (#26): the quasi-static curving stroke and the ideal actuator's force and power limits.

The settled stroke of the closed loop under the steady lateral load is checked against an independent numpy
equilibrium (numpy.linalg.solve of A_cl x = -b_load) and, for the passive vehicle, against the hand
force balance of the car body and the bogies; its gradient against central differences."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax.control import close_loop, lqr_design
from railsusp_jax.design import CoDesignProblem, DesignSpace, IdealActuator, Limits, SpectralProblem
from railsusp_jax.metrics import quasi_static_stroke
from railsusp_jax.model import ActuatorParams, VehicleParams, active_plant, build_model, passive
from railsusp_jax.track import synthesize_track

P = VehicleParams()
A_LAT = 1.0


def _numpy_settled(p: VehicleParams, K, a_lat=A_LAT):
    """(q_ss, z_ss) of the ideal closed loop A - B K under a steady lateral acceleration, by numpy only:
    the load m a_lat on y_c (car body) and y_t1, y_t2 (bogies), the mass matrix diagonal of Table V."""
    plant = active_plant(p)
    A, B = np.asarray(plant.A), np.asarray(plant.B)
    A_cl = A - B @ np.asarray(K)
    masses = np.asarray(np.diag(np.asarray(build_model(p).M)))
    f = np.zeros(17)
    f[0], f[3], f[6] = p.car_body_mass, p.bogie_mass, p.bogie_mass  # y_c, y_t1, y_t2
    b = np.concatenate([np.zeros(17), f / masses]) * a_lat
    x = np.linalg.solve(A_cl, -b)
    return x, np.asarray(plant.G_secondary) @ x[:17]


def _designs():
    sp = DesignSpace.from_spec("rho")
    x0 = np.asarray(sp.x0())
    lo, hi = sp.log_bounds()
    floating = x0.copy()
    floating[0] = hi[0]  # rho1 at its upper bound: the low-eta corner's floating body
    rng = np.random.default_rng(3)
    return sp, [x0, floating, x0 + rng.normal(scale=0.5, size=x0.size)]


def test_passive_hand_check_body_and_bogies():
    """Passive vehicle (U = -C_sy zdot = 0 at rest): the car body's lateral balance gives
    k_sy (z1 + z2) = m_c a exactly (z includes the roll terms), whatever the bogie mass; the bogies' gives
    k_py (sum of the four primary deflections) = (m_c + 2 m_t) a."""
    z = np.asarray(quasi_static_stroke(passive(P), active_plant(P).F_load, A_LAT))
    k_sy, m_c, m_t = P.secondary_lateral_stiffness, P.car_body_mass, P.bogie_mass
    assert z.mean() == pytest.approx(m_c * A_LAT / (2 * k_sy), rel=1e-9)  # 45.7 mm at 1 m/s^2
    x, zn = _numpy_settled(P, np.zeros((2, 34)))  # K = 0: the open active loop = the passive one at rest
    np.testing.assert_allclose(zn, z, rtol=1e-9)
    primary = np.asarray(build_model(P).G_primary) @ x[:17]
    assert primary.sum() == pytest.approx((m_c + 2 * m_t) * A_LAT / P.primary_lateral_stiffness, rel=1e-9)
    heavy = P.replace(bogie_mass=2 * m_t)  # the bogies' own load goes through the primary only
    z2 = np.asarray(quasi_static_stroke(passive(heavy), active_plant(heavy).F_load, A_LAT))
    assert z2.mean() == pytest.approx(z.mean(), rel=1e-9)
    assert (np.asarray(build_model(heavy).G_primary) @ _numpy_settled(heavy, np.zeros((2, 34)))[0][:17]).sum() \
        == pytest.approx((m_c + 4 * m_t) * A_LAT / P.primary_lateral_stiffness, rel=1e-9)
    # linear in the load
    z_half = np.asarray(quasi_static_stroke(passive(P), active_plant(P).F_load, 0.5))
    np.testing.assert_allclose(z_half, 0.5 * z, rtol=1e-12)


def test_numpy_and_jax_settled_strokes_agree_and_the_force_balance_holds():
    sp, designs = _designs()
    for x in designs:
        sol = lqr_design(active_plant(P), sp.rho_of(jnp.asarray(x)))
        z = np.asarray(quasi_static_stroke(close_loop(P, sol), sol.plant.F_load, A_LAT))
        xs, zn = _numpy_settled(P, sol.K)
        np.testing.assert_allclose(z, zn, rtol=1e-9, atol=1e-12)
        U = -np.asarray(sol.K) @ xs  # the active force at rest: body balance k_sy (z1 + z2) - (U1 + U2) = m_c a
        assert P.secondary_lateral_stiffness * zn.sum() - U.sum() == pytest.approx(P.car_body_mass * A_LAT,
                                                                                    rel=1e-8)
        # the electromechanical loop's PI integrator delivers the demand at rest: the same equilibrium
        z_em = np.asarray(quasi_static_stroke(close_loop(P, sol, ActuatorParams()), sol.plant.F_load, A_LAT))
        np.testing.assert_allclose(z_em, zn, rtol=1e-6)
    # the floating design (rho1 at its bound) settles far further out than K_o
    z0 = _numpy_settled(P, lqr_design(active_plant(P), sp.rho_of(jnp.asarray(designs[0]))).K)[1]
    zf = _numpy_settled(P, lqr_design(active_plant(P), sp.rho_of(jnp.asarray(designs[1]))).K)[1]
    assert np.max(np.abs(zf)) > 1.5 * np.max(np.abs(z0))


def _settled_of(x):
    sp = DesignSpace.from_spec("rho")
    sol = lqr_design(active_plant(P), sp.rho_of(x))
    return jnp.max(jnp.abs(quasi_static_stroke(close_loop(P, sol), sol.plant.F_load, A_LAT)))


def test_settled_stroke_gradient_matches_central_differences():
    # step study (relative error of the central difference in log rho_k vs jax.grad, worst of the 3 rho, K_o):
    # h = 1e-2: 1.5e-5, 1e-3: 1.5e-7, 1e-4: 1.5e-9, 1e-5: 1.7e-9, 1e-6: 1.1e-8, 1e-7: 3.2e-8 (round-off)
    x0 = jnp.asarray(_designs()[1][0])
    g = np.asarray(jax.grad(_settled_of)(x0))
    h = 1e-4
    for k in range(x0.size):
        e = np.zeros(x0.size)
        e[k] = h
        fd = (float(_settled_of(x0 + e)) - float(_settled_of(x0 - e))) / (2 * h)
        assert abs(g[k] - fd) <= 1e-8 * abs(fd), (k, g[k], fd)


@pytest.fixture(scope="module")
def short_problem():
    track = synthesize_track(length_m=300.0, rms_mm=1.0, seed=4, name="short")
    return CoDesignProblem(track, space="rho")


def test_curving_constraint_names_report_and_gradient(short_problem):
    prob = short_problem
    names = prob.constraint_names()
    for n in ("curving_stroke[short]", "peak_force[short]", "peak_power[short]"):
        assert n in names
    x0 = jnp.asarray(prob.space.x0())
    rep = prob.report(x0)  # compiled measures
    d = rep["per_track"]["short"]
    qs = max(abs(v) for v in rep["curving"]["quasi_static_stroke_mm"])
    assert qs > 40.0  # K_o settles ~53 mm at 1 m/s^2
    assert d["curving_stroke_mm"] >= qs + 0.0 and d["curving_stroke_mm"] <= qs + d["secondary_stroke_mm"] + 1e-9
    assert d["peak_force_N"] > 0 and d["peak_power_W"] > 0
    k = names.index("curving_stroke[short]")
    # step study (relative error of the central difference in log rho_k vs the forward-mode Jacobian, worst
    # of the 3 rho, K_o; the KS aggregate is smooth): h = 1e-2: 1.6e-5, 1e-3: 1.6e-7, 1e-4: 3.0e-9,
    # 1e-5: 1.2e-8, 1e-6: 3.2e-7 (round-off)
    v, J = prob.compiled_jacobian(x0)
    h = 1e-4
    for j in range(x0.size):
        e = jnp.zeros(x0.size).at[j].set(h)
        fd = (float(prob.compiled_vector(x0 + e)[1 + k]) - float(prob.compiled_vector(x0 - e)[1 + k])) / (2 * h)
        assert abs(float(J[1 + k, j]) - fd) <= 2e-8 * max(abs(fd), 1e-3), (j, float(J[1 + k, j]), fd)


def test_no_curving_constraint_at_zero_acceleration_and_spectral_problem():
    track = synthesize_track(length_m=300.0, rms_mm=1.0, seed=4, name="short")
    prob = CoDesignProblem(track, space="rho", limits=Limits(lateral_acceleration_m_s2=0.0))
    assert not any(n.startswith("curving_stroke") for n in prob.constraint_names())
    sp = SpectralProblem(points=60)
    assert "curving_stroke[spectral:german-low]" in sp.constraint_names()
    assert "curving_stroke[spectral:german-low]" not in SpectralProblem(
        points=60, limits=Limits(lateral_acceleration_m_s2=0.0)).constraint_names()


def test_limit_defaults_from_table_vi():
    L = Limits()
    assert L.peak_force_N == pytest.approx(3.58 / 7.96e-4)  # 4497 N: peak torque / screw pitch (eq 16)
    assert L.peak_power_W == pytest.approx(3.58 * 3000 * 2 * np.pi / 60)  # 1125 W: peak torque at 3000 rpm
    assert L.lateral_acceleration_m_s2 == 1.0
    assert IdealActuator.extra_constraints == ("peak_force", "peak_power")


@pytest.mark.parametrize("field,value,rng", [
    ("lateral_acceleration_m_s2", -1.0, ">= 0"), ("lateral_acceleration_m_s2", float("nan"), ">= 0"),
    ("peak_force_N", 0.0, "> 0"), ("peak_force_N", float("inf"), "> 0"), ("peak_power_W", -5.0, "> 0"),
    ("peak_power_W", "1e3", "> 0"), ("secondary_stroke_m", 0.0, "> 0"), ("ks_rho", True, "> 0"),
])
def test_bad_limits_refused(field, value, rng):
    with pytest.raises(ValueError, match=rf"^Limits\.{field}: must be a finite number {rng}, got") as e:
        Limits(**{field: value})
    assert "\n" not in str(e.value)
