"""Eq (18) gain switching as a control-layer system: solve_ivp cross-check, chattering bound, gradients.

Moved from tests/test_switching.py (the scenario A/B/C test through the case runner and the CLI
stays there). The old ``simulate_switching(system, track, p, substeps, rtol=1e-8, atol=1e-10, fixed)``
is ``simulate(system, track, substeps=..., simulator=DiffraxSimulator(rtol, atol, fixed))``: the run
starts from ``system.initial_state()`` (X = 0, W = E_ini, h = lambda = 0)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.integrate

from railsusp_jax.control import SwitchingSettings, switching_system
from railsusp_jax.metrics import ride_indices, switch_times
from railsusp_jax.simulate import DiffraxSimulator, simulate, wheelset_inputs
from tests._helpers import fd_step_study


def _numpy_rhs(sysm, w_samples, dt):
    """Independent NumPy transcription of the switching loop (for solve_ivp): eq (18) demand, storage,
    relay and ramp; with ``sysm.guarded`` also the guard level and the smooth clamp of the force (ideal) or
    of the converter voltage with integrator hold (electromechanical)."""
    A, Bu, E = (np.asarray(v) for v in (sysm.A, sysm.Bu, sysm.E))
    C, Du, D = (np.asarray(v) for v in (sysm.C, sysm.Du, sysm.D))
    Ko, Kp = np.asarray(sysm.K_o), np.asarray(sysm.K_frugal)
    s = sysm.settings
    o = sysm.base_outputs
    n = A.shape[0]
    ts = dt * np.arange(w_samples.shape[0])
    ws = np.asarray(w_samples)
    sig = lambda x: 0.5 * (1 + np.tanh(0.5 * x))  # noqa: E731
    soft = lambda x, e: e * np.logaddexp(0.0, x / e)  # noqa: E731
    pos = lambda x: soft(x, s.power_smooth_W)  # noqa: E731

    def clamp(x, c, q, e):
        lo, hi = -soft(c * q, e), soft(-c * q, e)
        return x - soft(x - hi, e) + soft(lo - x, e)

    def parts(t, Z):
        X, W, h, lam = Z[:n], Z[n], Z[n + 1], Z[n + 2]
        g = (sig((W - (s.E_th + s.guard_margin_J - 0.5 * s.guard_width_J)) / (s.guard_width_J / 8.0))
             if sysm.guarded else 0.0)
        w = np.array([np.interp(t, ts, ws[:, j]) for j in range(4)])
        u = -((1 - lam) * Ko + lam * Kp) @ X[:34]
        if not sysm.electrical:
            y0 = C @ X + D @ w
            zd = np.array([y0[o.index("zdot1")], y0[o.index("zdot2")]])
            u = u + g * (clamp(u, 1e9, zd, s.guard_smooth_N) - u)
        y = C @ X + Du @ u + D @ w
        dX = A @ X + Bu @ u + E @ w
        if sysm.electrical:
            iv, ii = [o.index("v_a1"), o.index("v_a2")], [o.index("i_a1"), o.index("i_a2")]
            dv = g * (clamp(y[iv], float(sysm.c_guard), y[ii], s.guard_smooth_V) - y[iv])
            y[iv] += dv
            dX[[34, 40]] += dv / float(sysm.inductance)
            dX[[39, 45]] *= 1 - g
            pw = y[iv] * y[ii]
            P = np.sum(pos(pw) - (1 - s.mu) * pos(-pw))
        else:
            pw = np.array([y[o.index("U1")] * y[o.index("zdot1")], y[o.index("U2")] * y[o.index("zdot2")]])
            P = np.sum((1 + s.eta) * pos(pw) - (1 - s.mu) * (1 - s.eta) * pos(-pw))
        return dX, W, h, lam, y, P, g

    def rhs(t, Z):
        dX, W, h, lam, y, P, g = parts(t, Z)
        dh = (sig((W - s.E_th) / s.relay_width_J) * (1 - h) - sig((s.E_th - s.hysteresis_J - W) / s.relay_width_J) * h)
        return np.concatenate([dX, [P, dh / s.relay_time_s, np.tanh((h - lam) / 0.05) / s.ramp_time_s]])

    return rhs, parts, ts


@pytest.mark.parametrize("electromechanical", [False, True])
def test_agrees_with_solve_ivp(params, short_track, electromechanical):
    sub = 4 if electromechanical else 1
    if electromechanical:  # 200 m (3,200 substeps): the Python oracle costs ~10 ms per step of the stiff loop
        short_track = short_track.crop(0.0, 200.0)
    sysm = switching_system(params, electromechanical=electromechanical)
    res = jax.jit(lambda s: simulate(s, short_track, substeps=sub,
                                     simulator=DiffraxSimulator(rtol=1e-10, atol=1e-12)))(sysm)
    w, dt = wheelset_inputs(short_track, params, sub)
    rhs, parts, ts = _numpy_rhs(sysm, w, float(dt))
    Z0 = np.asarray(sysm.initial_state())
    # integrate piece by piece between samples (the input has kinks there)
    Zs = [Z0]
    Z = Z0
    for k in range(len(ts) - 1):
        sol = scipy.integrate.solve_ivp(rhs, (ts[k], ts[k + 1]), Z, method="DOP853", rtol=1e-11, atol=1e-13)
        Z = sol.y[:, -1]
        Zs.append(Z)
    ys = np.array([parts(t, Z)[4] for t, Z in zip(ts, Zs)])
    o = sysm.base_outputs
    r = lambda name: np.sqrt(np.mean(ys[:, o.index(name)] ** 2))  # noqa: E731
    ref = {"yc": r("yc_dd"), "yc1": r("yc1_dd"), "yc2": r("yc2_dd"), "psic": r("psic_dd"), "thetac": r("thetac_dd")}
    ours = ride_indices(res)
    for k, v in ref.items():
        assert abs(float(ours[k]) / v - 1) < 1e-4, k
    assert abs(float(res["storage_J"][-1]) - Zs[-1][sysm.n_plant]) < 0.1
    assert len(switch_times(np.asarray(res.t), np.asarray(res["lambda_s"]))) >= 1  # the run does switch


def test_switch_count_bounded_by_hysteresis(params, section1):
    """Between switches the store must travel the band: rate <= max|P| / band."""
    sysm = switching_system(params, electromechanical=False)
    res = jax.jit(lambda s: simulate(s, section1, simulator=DiffraxSimulator(rtol=1e-8, atol=1e-10)))(sysm)
    t, lam, W = (np.asarray(v) for v in (res.t, res["lambda_s"], res["storage_J"]))
    st = switch_times(t, lam)
    Pmax = np.max(np.abs(np.diff(W) / np.diff(t)))
    n_bound = 1 + Pmax * (t[-1] - t[0]) / sysm.settings.hysteresis_J
    assert 1 <= len(st) <= n_bound
    # and with a wider band fewer switches
    wide = jax.jit(lambda s: simulate(s, section1, simulator=DiffraxSimulator(rtol=1e-8, atol=1e-10)))(
        switching_system(params, settings=SwitchingSettings(hysteresis_J=4.0)))
    assert len(switch_times(np.asarray(wide.t), np.asarray(wide["lambda_s"]))) < len(st)


# FD steps (relative). E_th acts through a logistic of width 0.05 J, so its central difference
# needs h well below that width; study of dW_final/dE_th (relative FD error): h = 1e-3: 1.4,
# 1e-4: 5.7e-4, 1e-5: 6.3e-7, 1e-6: 7.1e-9, 1e-7: 2.5e-9 -> 1e-6. The others: 1e-4 (the
# plateau of the Riccati study in tests/test_sensitivity.py).
SW_STEP = {"E_th": 1e-6}


def test_gradients_match_finite_differences(params, short_track):
    """d(final storage, y_ca)/d(E_th, ramp time, rho4 of K_o and K_p), smooth blend, fixed steps
    on the sample grid (the discrete solution is smooth in the parameters)."""
    def f(th):
        s = SwitchingSettings(E_th=th["E_th"], ramp_time_s=th["ramp"])
        sysm = switching_system(params, weights_o=jnp.stack([0.01, 0.4, 0.01, th["rho4_o"]]),
                                weights_frugal=jnp.stack([0.01, 0.4, 0.01, th["rho4_p"]]), settings=s)
        res = simulate(sysm, short_track, simulator=DiffraxSimulator(rtol=1e-8, atol=1e-10, fixed=True))
        return {"W_final": res["storage_J"][-1], "yca": ride_indices(res)["yca"]}

    th0 = {"E_th": jnp.asarray(-50.0), "ramp": jnp.asarray(0.5), "rho4_o": jnp.asarray(4e-11),
           "rho4_p": jnp.asarray(1e-10)}
    fj = jax.jit(f)
    J = jax.jit(jax.jacrev(f))(th0)
    for key in th0:
        h = SW_STEP.get(key, 1e-4) * abs(float(th0[key]))
        tp, tm = dict(th0), dict(th0)
        tp[key] = th0[key] + h
        tm[key] = th0[key] - h
        fp, fm = fj(tp), fj(tm)
        for out in ("W_final", "yca"):
            fd = float((fp[out] - fm[out]) / (2 * h))
            an = float(J[out][key])
            assert abs(an - fd) <= 1e-4 * abs(fd) + 1e-12 * abs(float(fj(th0)[out])) / h, (key, out, an, fd)


# ---- the guarded law (scenario A') --------------------------------------------------------------


@pytest.mark.parametrize("electromechanical", [False, True])
def test_guarded_agrees_with_solve_ivp(params, short_track, electromechanical):
    """Started 0.5 J below the ceiling, so that the guard acts for much of the run."""
    from railsusp_jax.model import ActuatorParams
    sub = 4 if electromechanical else 1
    track = short_track.crop(0.0, 150.0 if electromechanical else 400.0)
    settings = SwitchingSettings(E_ini=-48.5, E_th=-50.0, guard_margin_J=2.0)
    sysm = switching_system(params, settings=settings, actuator=ActuatorParams() if electromechanical else None,
                            guarded=True)
    assert sysm.c_guard == (ActuatorParams().winding_resistance if electromechanical else 1e9)
    res = jax.jit(lambda s: simulate(s, track, substeps=sub, simulator=DiffraxSimulator(rtol=1e-10, atol=1e-12)))(sysm)
    w, dt = wheelset_inputs(track, params, sub)
    rhs, parts, ts = _numpy_rhs(sysm, w, float(dt))
    Z = np.asarray(sysm.initial_state())
    Zs = [Z]
    for k in range(len(ts) - 1):
        sol = scipy.integrate.solve_ivp(rhs, (ts[k], ts[k + 1]), Z, method="DOP853", rtol=1e-11, atol=1e-13)
        Z = sol.y[:, -1]
        Zs.append(Z)
    out = [parts(t, Z) for t, Z in zip(ts, Zs)]
    ys, gs = np.array([o[4] for o in out]), np.array([o[6] for o in out])
    assert np.mean(gs > 0.5) > 0.2  # the guard does act in this run
    np.testing.assert_allclose(np.asarray(res["guard_level"]), gs, atol=1e-6)
    o = sysm.base_outputs
    for name in ("yc_dd", "yc1_dd", "yc2_dd", "psic_dd", "thetac_dd"):
        ref = np.sqrt(np.mean(ys[:, o.index(name)] ** 2))
        assert abs(np.sqrt(np.mean(np.asarray(res[name]) ** 2)) / ref - 1) < 1e-4, name
    assert abs(float(res["storage_J"][-1]) - Zs[-1][sysm.n_plant]) < 0.1


def test_guard_holds_the_store_below_the_ceiling(params, section1):
    """Ideal actuator, eta 35 %, mu 15 %, section1 with the store starting at E_th: eq (18) alone lets the
    store drain well past E_th + 2 J, the guard holds it there (max rise within the margin + 0.5 J)."""
    from railsusp_jax.metrics import ride_indices as ri
    run = jax.jit(lambda s: simulate(s, section1, simulator=DiffraxSimulator(rtol=1e-8, atol=1e-10)))
    settings = SwitchingSettings(mu=0.15, guard_margin_J=2.0)
    free, guarded = (run(switching_system(params, settings=settings, guarded=g)) for g in (False, True))
    rise = lambda r: float(np.max(np.asarray(r["storage_J"]))) - settings.E_th  # noqa: E731
    assert rise(free) > 3.0  # the paper's law alone does not hold it
    assert rise(guarded) < settings.guard_margin_J + 0.5
    # the guarded ride lies between K_o alone (B) and the passive vehicle (C) on every index
    from railsusp_jax.control import K_O_RHO
    from railsusp_jax.studies import lqr_study, passive_study
    B, C, A = lqr_study(params, section1, jnp.asarray(K_O_RHO)), passive_study(params, section1), ri(guarded)
    for k in ("yc", "yc1", "yc2", "yca", "psic", "thetac"):
        assert float(B[k]) <= float(A[k]) <= float(C[k]), k


# FD steps (relative): margin and E_th act through logistics of width guard_width / 8 = 0.125 J and 0.05 J,
# so their central differences need small steps (study in the test); rho4: 1e-4 (the Riccati plateau).
def test_guarded_gradients_match_finite_differences(params, short_track):
    """d(final storage, y_ca)/d(guard margin, E_th, rho4 of K_o) through the guarded loop (fixed steps on
    the sample grid: the discrete solution is smooth in the parameters), started near the ceiling."""
    def f(th):
        s = SwitchingSettings(E_ini=-48.5, E_th=th["E_th"], guard_margin_J=th["margin"], mu=0.15)
        sysm = switching_system(params, weights_o=jnp.stack([0.01, 0.4, 0.01, th["rho4_o"]]), settings=s,
                                guarded=True)
        res = simulate(sysm, short_track, simulator=DiffraxSimulator(rtol=1e-8, atol=1e-10, fixed=True))
        return {"W_final": res["storage_J"][-1], "yca": ride_indices(res)["yca"]}

    th0 = {"margin": jnp.asarray(2.0), "E_th": jnp.asarray(-50.0), "rho4_o": jnp.asarray(4e-11)}
    fj = jax.jit(f)
    J = jax.jit(jax.jacrev(f))(th0)
    f0 = fj(th0)
    for key in th0:
        def g(x, key=key):  # both outputs of one run, as an array
            out = fj(dict(th0, **{key: jnp.asarray(x)}))
            return np.array([float(out["W_final"]), float(out["yca"])])
        studies = fd_step_study(g, float(th0[key]), (1e-3, 1e-4, 1e-5, 1e-6), scalar=False)
        for i, out in enumerate(("W_final", "yca")):
            study = [(hr, fd[i]) for hr, fd in studies]
            an = float(J[out][key])
            assert abs(an) > 0 or key != "margin", (key, out)
            ok = [abs(an - fd) <= 1e-4 * abs(fd) + 1e-12 * abs(float(f0[out])) / (hr * abs(float(th0[key])))
                  for hr, fd in study]
            assert any(ok), (key, out, an, study)
