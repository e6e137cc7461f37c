"""Journeys (#28, first part): a route's simulation against today's `simulate` (one segment) and against an
independent NumPy/SciPy transcription (two segments at two speeds, the state and each wheelset's input carried
over the boundary; scipy.signal.lsim per segment); the store over a stop; route files refused line by line."""

import numpy as np
import pytest
import scipy.signal

import railsusp_jax as rs
from railsusp_jax.control import LQR, Passive, Switching, close_loop, lqr_design
from railsusp_jax.metrics import energy, ride_indices
from railsusp_jax.studies._journey import simulate_journey
from railsusp_jax.track import Route, Segment, StoreWindow, load_route


@pytest.fixture(scope="module")
def pieces():
    s1 = rs.bundled_track("section1")
    return s1.crop(0.0, 300.0), s1.crop(300.25, 500.0)


def test_one_segment_route_is_todays_simulate(params, pieces):
    t = pieces[0]
    for controller in (Passive(), LQR()):
        res = simulate_journey(Route((Segment(t, 50.0),)), params, controller=controller, eta=0.35, mu=0.1)
        p = params.replace(speed=50.0)
        sysm = rs.passive(p) if not controller.has_gain else close_loop(p, lqr_design(p).K)
        sim = rs.simulate(sysm, t)
        ref = ride_indices(sim)
        for k in ("yca", "psic", "thetac"):
            assert res["segments"][0]["ride"][k] == pytest.approx(float(ref[k]) * 1e3, rel=1e-12)
            assert res["journey"]["ride"][k] == pytest.approx(float(ref[k]) * 1e3, rel=1e-12)
        if controller.has_gain:
            e = energy(sim, 0.35, 0.1)
            assert res["segments"][0]["energy"]["W"] == pytest.approx(float(e.W), rel=1e-10)
            assert res["journey"]["energy"]["W"] == pytest.approx(float(e.W), rel=1e-10)


def _numpy_journey(params, pieces, speeds, eta, mu):
    """Independent transcription: the joined line, each wheelset's delayed input by np.interp, lsim (linear input
    between samples) per segment from the previous segment's final state, eq (14) per sample by hand."""
    h = float(pieces[0].spacing)
    y = np.concatenate([np.asarray(t.lateral) for t in pieces])
    s = h * np.arange(y.size)
    d = np.asarray(params.wheelset_offsets)
    w = np.stack([np.interp(s - di, s, y, left=0.0) for di in d], 1)
    starts = np.cumsum([0] + [t.n_samples for t in pieces])
    x, out = None, []
    for j, v in enumerate(speeds):
        p = params.replace(speed=v)
        sysm = close_loop(p, lqr_design(p).K)
        A, E, C, D = (np.asarray(m) for m in (sysm.A, sysm.E, sysm.C, sysm.D))
        lo, hi = (starts[j] - 1 if j else 0), starts[j + 1]
        dt = h / v
        tt = dt * np.arange(hi - lo)
        _, Y, X = scipy.signal.lsim(scipy.signal.StateSpace(A, E, C, D), w[lo:hi], tt,
                                    X0=np.zeros(A.shape[0]) if x is None else x, interp=True)
        x = X[-1]
        names = sysm.outputs
        own = Y[1:] if j else Y
        r = {n: np.sqrt(np.mean(own[:, names.index(n)] ** 2)) for n in ("yc_dd", "yc1_dd", "yc2_dd", "psic_dd")}
        P = Y[:, [names.index("U1"), names.index("U2")]] * Y[:, [names.index("zdot1"), names.index("zdot2")]]
        pos = (1 + eta) * np.maximum(P, 0).sum(1)
        neg = -(1 - mu) * (1 - eta) * np.maximum(-P, 0).sum(1)
        W = np.trapezoid(pos + neg, dx=dt)
        out.append({"yca": (r["yc_dd"] + r["yc1_dd"] + r["yc2_dd"]) / 3 * 1e3, "psic": r["psic_dd"] * 1e3, "W": W})
    return out


def test_two_segments_at_two_speeds_match_an_independent_transcription(params, pieces):
    speeds = (50.0, 35.0)
    res = simulate_journey(Route(tuple(Segment(t, v) for t, v in zip(pieces, speeds))), params, eta=0.35, mu=0.1)
    ref = _numpy_journey(params, pieces, speeds, 0.35, 0.1)
    for got, want in zip(res["segments"], ref):
        assert got["ride"]["yca"] == pytest.approx(want["yca"], rel=1e-6)
        assert got["ride"]["psic"] == pytest.approx(want["psic"], rel=1e-6)
        assert got["energy"]["W"] == pytest.approx(want["W"], rel=1e-5, abs=1e-6)
    assert res["journey"]["energy"]["W"] == pytest.approx(sum(r["W"] for r in ref), rel=1e-5, abs=1e-6)
    # the boundary matters: the second segment run from rest on its own rides differently
    alone = simulate_journey(Route((Segment(pieces[1], 35.0),)), params, eta=0.35, mu=0.1)
    assert abs(alone["segments"][0]["ride"]["yca"] / res["segments"][1]["ride"]["yca"] - 1) > 1e-4


def test_switching_laws_are_not_journey_controllers_yet(params, pieces):
    with pytest.raises(ValueError, match=r"controller: Passive\(\) or LQR\(\) for a journey"):
        simulate_journey(Route((Segment(pieces[0], 50.0),)), params, controller=Switching())


def test_a_stop_starts_the_next_segment_at_rest_and_costs_the_store(params, pieces):
    store = StoreWindow(initial_J=40.0, min_J=0.0, max_J=60.0, self_discharge_W=0.1)
    route = Route((Segment(pieces[0], 50.0, dwell_s=30.0), Segment(pieces[1], 40.0)), store)
    res = simulate_journey(route, params, eta=0.35, mu=0.0)
    alone = simulate_journey(Route((Segment(pieces[1], 40.0),)), params, eta=0.35, mu=0.0)
    assert res["segments"][1]["ride"]["yca"] == pytest.approx(alone["segments"][0]["ride"]["yca"], rel=1e-12)
    stored = np.asarray(res["storage"]["stored_J"])
    assert stored.max() <= 60.0 + 1e-12 and res["journey"]["duration_s"] == pytest.approx(
        res["journey"]["running_s"] + 30.0)
    W1, W2 = (s["energy"]["W"] for s in res["segments"])
    if stored.max() < 60.0 - 1e-9:  # never full: nothing shed, the balance is exact
        assert stored[-1] == pytest.approx(40.0 - W1 - W2 - 0.1 * 30.0, rel=1e-9)


@pytest.mark.parametrize("body,needle", [
    ("", "no [[segment]] tables"),
    ("[[segment]]\ntrack = 'section1'\n", "segment 1: needs track and speed"),
    ("[[segment]]\ntrack = 'section1'\nspeed = 500\n", "segment 1: speed must be a finite number in [1, 100]"),
    ("[[segment]]\ntrack = 'section1'\nspeed = 50\n[[segment]]\ntrack = 'section1'\nspeed = 50\nend_m = 5000\n",
     "segment 2: need 0 <= start_m < end_m"),
    ("[[segment]]\ntrack = 'nosuch.csv'\nspeed = 50\n", "segment 1: track 'nosuch.csv'"),
    ("[[segment]]\ntrack = 'section1'\nspeed = 50\ncolour = 1\n", "segment 1: unknown key(s) colour"),
    ("[[segment]]\ntrack = 'section1'\nspeed = 50\n[store]\ninitial_J = 5\nmin_J = 10\n", "need min_J <= initial_J"),
    ("[[segment]\n", "not TOML"),
])
def test_bad_route_files_are_refused_naming_segment_and_key(tmp_path, body, needle):
    f = tmp_path / "r.toml"
    f.write_text(body)
    with pytest.raises(ValueError, match=None) as e:
        load_route(f)
    assert needle in str(e.value) and str(f) in str(e.value) and "\n" not in str(e.value)
