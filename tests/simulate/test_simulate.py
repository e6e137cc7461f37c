import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.signal

from railsusp_jax.metrics import ride_indices
from railsusp_jax.model import passive
from railsusp_jax.simulate import DiffraxSimulator, FOHSimulator, simulate, wheelset_inputs


def _yca(y, names):
    r = lambda n: np.sqrt(np.mean(y[:, names.index(n)] ** 2))  # noqa: E731
    return (r("yc_dd") + r("yc1_dd") + r("yc2_dd")) / 3


def test_wheelset_inputs_delays(params, short_track):
    w, dt = wheelset_inputs(short_track, params)
    assert np.isclose(float(dt), short_track.spacing / params.speed)
    y = np.asarray(short_track.lateral)
    # d = [0, 2a, 2l, 2l+2a] = [0, 2.5, 18, 20.5] m = [0, 10, 72, 82] samples at 0.25 m
    for i, lag in enumerate([0, 10, 72, 82]):
        np.testing.assert_allclose(np.asarray(w[lag:, i]), y[: y.size - lag], atol=1e-15)
        assert np.all(np.asarray(w[:lag, i]) == 0.0)
    # a system carries the speed and offsets it was built for: the same inputs
    ws, dts = wheelset_inputs(short_track, passive(params))
    np.testing.assert_array_equal(np.asarray(ws), np.asarray(w))
    assert float(dts) == float(dt)


def test_uniform_interpolation_equals_numpy_interp():
    """The index-arithmetic interpolation of the track (uniform grid) equals np.interp with the
    same end rules (0 before the first sample, the last value after the end), at grid points,
    between them, at the ends and outside."""
    from railsusp_jax.simulate._engines import _uniform_interp

    rng = np.random.default_rng(1)
    s = 0.5 + 0.25 * np.arange(101)
    y = rng.standard_normal(101)
    q = np.concatenate([np.linspace(-3.0, 40.0, 5001), s, s - 2.5, s - 0.1, [s[-1], s[0], s[0] - 1e-12, 1e3]])
    got = np.asarray(_uniform_interp(jnp.asarray(q), s[0], 0.25, jnp.asarray(y)))
    np.testing.assert_allclose(got, np.interp(q, s, y, left=0.0, right=y[-1]), rtol=0, atol=1e-14)


def test_foh_diffrax_lsim_agree(params, short_track):
    sys = passive(params)
    w, dt = wheelset_inputs(short_track, params)
    foh = FOHSimulator()(sys, w, dt)
    dfx = jax.jit(DiffraxSimulator(rtol=1e-11, atol=1e-13))(sys, w, dt)
    t = np.asarray(dt) * np.arange(w.shape[0])
    lti = scipy.signal.StateSpace(np.asarray(sys.A), np.asarray(sys.E), np.asarray(sys.C), np.asarray(sys.D))
    _, y_lsim, _ = scipy.signal.lsim(lti, np.asarray(w), t, interp=True)
    ref = _yca(y_lsim, sys.outputs)
    for y in (foh.y, dfx.y):
        assert abs(_yca(np.asarray(y), sys.outputs) / ref - 1) < 1e-6
    # and sample by sample on the body lateral acceleration
    k = sys.outputs.index("yc_dd")
    scale = np.max(np.abs(y_lsim[:, k]))
    assert np.max(np.abs(np.asarray(foh.y[:, k]) - y_lsim[:, k])) < 1e-8 * scale
    assert np.max(np.abs(np.asarray(dfx.y[:, k]) - y_lsim[:, k])) < 1e-6 * scale


def test_vmap_over_speed_matches_loop(params, short_track):
    def yca(v):
        p = params.replace(speed=v)
        return ride_indices(simulate(passive(p), short_track))["yca"]

    vs = jnp.array([30.0, 50.0, 70.0])
    batched = jax.jit(jax.vmap(yca))(vs)
    loop = jnp.stack([yca(v) for v in vs])
    np.testing.assert_allclose(np.asarray(batched), np.asarray(loop), rtol=1e-10)


def test_gradient_wrt_speed_and_stiffness_matches_fd(params, short_track):
    def yca(p):
        return ride_indices(simulate(passive(p), short_track))["yca"]

    f = jax.jit(yca)
    g = jax.jit(jax.grad(yca))(params)
    for name, h in [("speed", 1e-3), ("secondary_lateral_stiffness", 3.5e5 * 1e-5),
                    ("secondary_lateral_damping", 5.2e4 * 1e-5)]:
        x0 = getattr(params, name)
        fd = (f(params.replace(**{name: x0 + h})) - f(params.replace(**{name: x0 - h}))) / (2 * h)
        np.testing.assert_allclose(float(getattr(g, name)), float(fd), rtol=1e-5)


def test_passive_section1_ride_per_mm_near_paper(params, section1):
    ind = ride_indices(simulate(passive(params), section1))
    yca_mm = float(ind["yca"]) * 1e3
    # Table I: 64.0 mm/s^2 per mm (track 1); synthetic stand-in -> within 15 %
    assert 64.0 * 0.85 < yca_mm < 64.0 * 1.15
    assert float(ind["secondary_max"]) < 0.060 and float(ind["primary_max"]) < 0.010


def test_padded_track_gives_identical_results(params):
    """Zero-padding a track to a shared length (one compiled program) changes nothing."""
    import railsusp_jax as rs
    from railsusp_jax.metrics import energy
    from railsusp_jax.track import pad_track
    t = rs.bundled_track("section3")
    tp = pad_track(t, 9000)
    a = simulate(passive(params), t)
    b = simulate(passive(params), tp)
    ia, ib = ride_indices(a), ride_indices(b)
    for k in ia:
        assert abs(float(ib[k] / ia[k]) - 1) < 1e-12, k
    ea, eb = energy(a, 0.35, 0.1), energy(b, 0.35, 0.1)
    assert abs(float(eb.W / ea.W) - 1) < 1e-12
    assert tp.info()["rms_mm"] == pytest.approx(t.info()["rms_mm"]) and tp.length == t.length
