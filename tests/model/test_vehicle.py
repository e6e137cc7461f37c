"""The assembled model against an independent transcription of eqs (1)-(8)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.model import IDX, NQ, build_model, passive


def paper_forces(p, q, qd, U, yr):
    """Right-hand sides of eqs (1)-(8) as printed (active form), with the h_tp theta correction of docs/conventions.md
    (h_tp theta, not h_tp thetadot, in the stiffness brackets). Returns the
    generalised force vector in the order of q (eq 9)."""
    g = lambda n: q[IDX[n]]  # noqa: E731
    gd = lambda n: qd[IDX[n]]  # noqa: E731
    a, l, b, r0 = p.half_wheelbase, p.bogie_pivot_half_spacing, p.half_contact_distance, p.wheel_radius
    b1, b2, b3, b4 = (p.primary_longitudinal_half_spacing, p.secondary_longitudinal_half_spacing,
                      p.primary_vertical_half_spacing, p.secondary_vertical_half_spacing)
    hcs, hts, htp = p.body_cg_to_secondary_lateral, p.bogie_cg_to_secondary_lateral, p.bogie_cg_to_primary_lateral
    Kpx, Kpy, Kpz = p.primary_longitudinal_stiffness, p.primary_lateral_stiffness, p.primary_vertical_stiffness
    Cpx, Cpy, Cpz = p.primary_longitudinal_damping, p.primary_lateral_damping, p.primary_vertical_damping
    Ksx, Ksy, Ksz = p.secondary_longitudinal_stiffness, p.secondary_lateral_stiffness, p.secondary_vertical_stiffness
    Csx, Csz = p.secondary_longitudinal_damping, p.secondary_vertical_damping
    V, f11, f22, lam = p.speed, p.longitudinal_creep_coefficient, p.lateral_creep_coefficient, p.conicity
    F = np.zeros(NQ)
    # (1), (2) wheelsets
    for i in range(1, 5):
        j = 1 if i <= 2 else 2
        s = (-1) ** i
        F[IDX[f"y_w{i}"]] = (Kpy * (g(f"y_t{j}") - s * a * g(f"psi_t{j}") - htp * g(f"theta_t{j}") - g(f"y_w{i}"))
                             + Cpy * (gd(f"y_t{j}") - s * a * gd(f"psi_t{j}") - htp * gd(f"theta_t{j}") - gd(f"y_w{i}"))
                             - 2 * f22 / V * gd(f"y_w{i}") + 2 * f22 * g(f"psi_w{i}"))
        F[IDX[f"psi_w{i}"]] = (Kpx * b1**2 * (g(f"psi_t{j}") - g(f"psi_w{i}"))
                               + Cpx * b1**2 * (gd(f"psi_t{j}") - gd(f"psi_w{i}"))
                               - 2 * f11 * b**2 / V * gd(f"psi_w{i}")
                               - 2 * f11 * lam * b / r0 * (g(f"y_w{i}") - yr[i - 1]))
    # (3)-(5) bogies
    sec = {}
    for i in (1, 2):
        s = (-1) ** i
        yt, pt, tt = g(f"y_t{i}"), g(f"psi_t{i}"), g(f"theta_t{i}")
        ytd, ptd, ttd = gd(f"y_t{i}"), gd(f"psi_t{i}"), gd(f"theta_t{i}")
        wl, wt = 2 * i - 1, 2 * i
        sec[i] = g("y_c") - s * l * g("psi_c") - hcs * g("theta_c") - hts * tt - yt
        lead = yt + a * pt - htp * tt - g(f"y_w{wl}")
        leadd = ytd + a * ptd - htp * ttd - gd(f"y_w{wl}")
        trail = yt - a * pt - htp * tt - g(f"y_w{wt}")
        traild = ytd - a * ptd - htp * ttd - gd(f"y_w{wt}")
        F[IDX[f"y_t{i}"]] = Ksy * sec[i] - U[i - 1] - Kpy * lead - Cpy * leadd - Kpy * trail - Cpy * traild
        F[IDX[f"psi_t{i}"]] = (Ksx * b2**2 * (g("psi_c") - pt) + Csx * b2**2 * (gd("psi_c") - ptd)
                               - Kpy * a * lead - Cpy * a * leadd + Kpy * a * trail + Cpy * a * traild
                               - Kpx * b1**2 * (pt - g(f"psi_w{wl}")) - Cpx * b1**2 * (ptd - gd(f"psi_w{wl}"))
                               - Kpx * b1**2 * (pt - g(f"psi_w{wt}")) - Cpx * b1**2 * (ptd - gd(f"psi_w{wt}")))
        F[IDX[f"theta_t{i}"]] = (Ksy * hts * sec[i] - U[i - 1] * hts + Ksz * b4**2 * (g("theta_c") - tt)
                                 + Csz * b4**2 * (gd("theta_c") - ttd)
                                 + Kpy * htp * lead + Cpy * htp * leadd + Kpy * htp * trail + Cpy * htp * traild
                                 - 2 * Kpz * b3**2 * tt - 2 * Cpz * b3**2 * ttd)
    # (6)-(8) car body
    F[IDX["y_c"]] = -Ksy * sec[1] - Ksy * sec[2] + U[0] + U[1]
    F[IDX["psi_c"]] = (-Ksy * l * sec[1] - Ksx * b2**2 * (g("psi_c") - g("psi_t1")) + Ksy * l * sec[2]
                       - Csx * b2**2 * (gd("psi_c") - gd("psi_t1")) - Ksx * b2**2 * (g("psi_c") - g("psi_t2"))
                       - Csx * b2**2 * (gd("psi_c") - gd("psi_t2")) + (U[0] - U[1]) * l)
    F[IDX["theta_c"]] = (Ksy * hcs * sec[1] - Ksz * b4**2 * (g("theta_c") - g("theta_t1")) + Ksy * hcs * sec[2]
                         - Csz * b4**2 * (gd("theta_c") - gd("theta_t1")) - Ksz * b4**2 * (g("theta_c") - g("theta_t2"))
                         - Csz * b4**2 * (gd("theta_c") - gd("theta_t2")) - (U[0] + U[1]) * hcs)
    return F


def paper_matrices(p):
    z17, z2, z4 = np.zeros(NQ), np.zeros(2), np.zeros(4)
    K = -np.stack([paper_forces(p, e, z17, z2, z4) for e in np.eye(NQ)], axis=1)
    C = -np.stack([paper_forces(p, z17, e, z2, z4) for e in np.eye(NQ)], axis=1)
    Su = np.stack([paper_forces(p, z17, z17, e, z4) for e in np.eye(2)], axis=1)
    Sw = np.stack([paper_forces(p, z17, z17, z2, e) for e in np.eye(4)], axis=1)
    return K, C, Su, Sw


# a parameter set with every element non-zero, so that no term can hide behind a zero
NONZERO = dict(primary_longitudinal_damping=1.1e3, primary_lateral_damping=2.3e3,
               half_wheelbase=1.3, primary_longitudinal_half_spacing=1.1, secondary_longitudinal_half_spacing=1.2,
               primary_vertical_half_spacing=0.95, secondary_vertical_half_spacing=1.05)


@pytest.mark.parametrize("overrides", [{}, NONZERO])
def test_assembled_rows_equal_paper_equations_term_by_term(overrides):
    p = rs.VehicleParams().replace(**overrides)
    m = build_model(p)
    K, C, Su, Sw = paper_matrices(p)
    for name, ours, ref in [("K", m.K, K), ("C", m.C_active, C), ("S_u", m.S_u, Su), ("S_w", m.S_w, Sw)]:
        ours = np.asarray(ours)
        scale = np.max(np.abs(ref))
        bad = np.argwhere(np.abs(ours - ref) > 1e-12 * scale)
        assert bad.size == 0, f"{name}: entries differ at {bad[:5].tolist()}"
    assert np.allclose(np.diag(np.asarray(m.M)), [
        p.car_body_mass, p.car_body_yaw_inertia, p.car_body_roll_inertia,
        p.bogie_mass, p.bogie_yaw_inertia, p.bogie_roll_inertia] * 1 + [
        p.bogie_mass, p.bogie_yaw_inertia, p.bogie_roll_inertia] + [p.wheelset_mass, p.wheelset_yaw_inertia] * 4)


def test_suspension_matrices_symmetric_and_creep_not(params):
    m = build_model(params)
    Ks, Cs = np.asarray(m.K_suspension), np.asarray(m.C_passive)
    np.testing.assert_allclose(Ks, Ks.T, atol=0)
    np.testing.assert_allclose(Cs, Cs.T, atol=0)
    K = np.asarray(m.K)
    assert np.max(np.abs(K - K.T)) > 1e5  # creep stiffness is non-symmetric
    # suspension stiffness is positive semi-definite (energy k delta^2 / 2)
    assert np.min(np.linalg.eigvalsh(Ks)) > -1e-6 * np.max(np.abs(Ks))


def test_passive_damping_is_active_plus_csy(params):
    m = build_model(params)
    G = np.asarray(m.G_secondary)
    np.testing.assert_allclose(np.asarray(m.C_passive) - np.asarray(m.C_active),
                               params.secondary_lateral_damping * G.T @ G, rtol=0, atol=1e-9)


def test_passive_vehicle_stable_at_50(params):
    A, _, _ = rs.state_space(params, active=False)
    assert np.max(np.linalg.eigvals(np.asarray(A)).real) < -0.5


def test_passive_output_U_is_damper_force(params, short_track):
    from railsusp_jax.simulate import simulate
    r = simulate(passive(params), short_track)
    np.testing.assert_allclose(np.asarray(r["U1"]), -params.secondary_lateral_damping * np.asarray(r["zdot1"]))


def test_model_differentiable_in_every_parameter(params):
    """d(max passive eigen-real-part proxy)/dp exists and matches FD for speed."""
    def trace_A(p):
        A, _, _ = rs.state_space(p)
        return jnp.trace(A) + jnp.sum(A[17:, :17] ** 2) * 1e-12

    g = jax.grad(trace_A)(params)
    leaves = jax.tree_util.tree_leaves(g)
    assert all(np.isfinite(leaves))
    h = 1e-4
    fd = (trace_A(params.replace(speed=50 + h)) - trace_A(params.replace(speed=50 - h))) / (2 * h)
    np.testing.assert_allclose(float(g.speed), float(fd), rtol=1e-6)
