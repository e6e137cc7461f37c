import numpy as np

import railsusp_jax as rs
from railsusp_jax.metrics import critical_speed, max_real_part, modes_report


def test_critical_speed_against_bruteforce_sweep(params):
    vc = critical_speed(params)
    assert vc is not None and 60 < vc < 400
    # independent brute-force sweep on a fine grid with plain numpy eigenvalues
    vs = np.arange(5.0, 400.0, 0.25)
    import jax
    A_of = jax.jit(lambda v: rs.state_space(params.replace(speed=v))[0])
    re = np.array([np.max(np.linalg.eigvals(np.asarray(A_of(v))).real) for v in vs])
    first_unstable = vs[np.argmax(re >= 0)]
    assert re[0] < 0 and np.any(re >= 0)
    assert first_unstable - 0.25 <= vc <= first_unstable + 1e-9
    assert abs(max_real_part(params, vc)) < 1e-6


def test_klingel_frequency_of_free_wheelset():
    """Free wheelset (creep forces only): kinematic frequency V/(2 pi) sqrt(lambda/(b r0)).

    The linear model's wheelset rows with all suspension elements removed: with
    inertia shrunk (M -> eps M) the hunting eigenvalue tends to the Klingel value."""
    p = rs.VehicleParams()
    V, lam, b, r0 = 20.0, p.conicity, p.half_contact_distance, p.wheel_radius
    f22, f11 = p.lateral_creep_coefficient, p.longitudinal_creep_coefficient
    klingel = V / (2 * np.pi) * np.sqrt(lam / (b * r0))
    for eps, tol in [(1.0, 0.03), (1e-3, 1e-4)]:
        m, I = eps * p.wheelset_mass, eps * p.wheelset_yaw_inertia
        # from eqs (1)-(2) with K_py = C_py = K_px = C_px = 0
        K = np.array([[0.0, -2 * f22], [2 * f11 * lam * b / r0, 0.0]])
        C = np.diag([2 * f22 / V, 2 * f11 * b**2 / V])
        M = np.diag([m, I])
        A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
        ev = np.linalg.eigvals(A)
        osc = ev[np.abs(ev.imag) > 1e-9]
        f = np.min(np.abs(osc.imag)) / (2 * np.pi)
        assert abs(f / klingel - 1) < tol, (eps, f, klingel)


def test_free_wheelset_from_assembled_model():
    """Same check through build_model: suspension removed, one wheelset's rows."""
    p = rs.VehicleParams().replace(speed=20.0, primary_lateral_stiffness=0.0, primary_longitudinal_stiffness=0.0,
                                   wheelset_mass=1.75, wheelset_yaw_inertia=1.4)
    m = rs.build_model(p)
    iy, ip = 9, 10
    idx = [iy, ip]
    K = np.asarray(m.K)[np.ix_(idx, idx)]
    C = np.asarray(m.C_active)[np.ix_(idx, idx)]
    M = np.asarray(m.M)[np.ix_(idx, idx)]
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.linalg.solve(M, K), -np.linalg.solve(M, C)]])
    ev = np.linalg.eigvals(A)
    f = np.min(np.abs(ev.imag[np.abs(ev.imag) > 1e-9])) / (2 * np.pi)
    klingel = 20.0 / (2 * np.pi) * np.sqrt(p.conicity / (p.half_contact_distance * p.wheel_radius))
    assert abs(f / klingel - 1) < 1e-4


def test_modes_report_keys(params):
    r = modes_report(params)
    assert len(r["eigenvalues"]) == 34 and all(len(e) == 2 for e in r["eigenvalues"])
    assert r["max_real_part"] < 0 and r["stable"]
    body_modes = [m for m in r["modes"] if m["im"] > 0 and m["dominant_body"] == "car body"]
    assert body_modes and all(0.3 < m["frequency_hz"] < 3 for m in body_modes)
