"""Journeys (#28, first part): a route's simulation against today's `simulate` (one segment) and against an
independent NumPy/SciPy transcription (two segments at two speeds, the state and each wheelset's input carried
over the boundary; scipy.signal.lsim per segment); the store over a stop; route files refused line by line."""

import numpy as np
import pytest
import scipy.integrate
import scipy.signal

import railsusp_jax as rs

from railsusp_jax.control import LQR, Guarded, Passive, Switching, close_loop, lqr_design, switching_system
from railsusp_jax.metrics import energy, ride_indices
from railsusp_jax.simulate import wheelset_inputs
from railsusp_jax.studies._journey import journey_settings, simulate_journey
from railsusp_jax.track import Route, Segment, StoreWindow, joined_line, load_route
from tests.control.test_switching import _numpy_rhs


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


def _transcribed_guarded_journey(params, route, settings, rho):
    """solve_ivp over each segment of a stop-free route: the NumPy transcription of the guarded loop
    (tests/control/test_switching.py) at the segment's speed, plus the full store's shedding, from the previous
    segment's final state (the plant state, the store, the relay and the ramp carried over the boundary)."""
    line, starts = joined_line([s.track for s in route.segments])
    w_line = np.asarray(wheelset_inputs(line, params)[0])
    soft = lambda x, e: e * np.logaddexp(0.0, x / e)  # noqa: E731
    sig = lambda x: 0.5 * (1 + np.tanh(0.5 * x))  # noqa: E731
    Z, out = None, []
    for j, (seg, a, b) in enumerate(zip(route.segments, starts, starts[1:] + [w_line.shape[0]])):
        sysm = switching_system(params.replace(speed=seg.speed), weights_o=rho, settings=settings, guarded=True)
        w, dt = w_line[(a - 1 if j else 0):b], float(line.spacing) / seg.speed
        rhs0, parts, ts = _numpy_rhs(sysm, w, dt)
        n = sysm.n_plant

        def rhs(t, Zt, rhs0=rhs0, n=n):
            d = rhs0(t, Zt)
            shed = sig((settings.E_full + 2 * settings.relay_width_J - Zt[n]) / (settings.relay_width_J / 8))
            d[n] += shed * soft(-d[n], settings.power_smooth_W)
            return d

        Z = np.asarray(sysm.initial_state()) if Z is None else Z
        Zs = [Z]
        for k in range(len(ts) - 1):
            Z = scipy.integrate.solve_ivp(rhs, (ts[k], ts[k + 1]), Z, method="DOP853", rtol=1e-11, atol=1e-13).y[:, -1]
            Zs.append(Z)
        ys = np.array([parts(t, z)[4] for t, z in zip(ts, Zs)])
        own = slice(1 if j else 0, None)
        o = sysm.base_outputs
        acc = [np.sqrt(np.mean(ys[own, o.index(c)] ** 2)) for c in ("yc_dd", "yc1_dd", "yc2_dd")]
        out.append({"yca": 1e3 * np.mean(acc), "stored": -np.array([z[n] for z in Zs])[own]})
    return out


def test_guarded_journey_agrees_with_solve_ivp_across_a_boundary(params, pieces):
    """Two segments at 50 and 35 m/s with a store of 0..2.2 J starting at 2 J: the guard (its level 1/2 at 1.5 J)
    and the full store's shedding both act. The diffrax journey against the transcription:
    each segment's ride to 1e-5, the store along the whole run to 0.05 J."""
    a, b = pieces[0].crop(0.0, 200.0), pieces[1].crop(300.25, 450.0)
    store = StoreWindow(initial_J=2.0, min_J=0.0, max_J=2.2)
    route = Route((Segment(a, 50.0), Segment(b, 35.0)), store)
    settings = journey_settings(store, 0.35, 0.15)
    res = simulate_journey(route, params, controller=Guarded(), settings=settings)
    ref = _transcribed_guarded_journey(params, route, settings, rs.K_O_RHO)
    stored = np.asarray(res["storage"]["stored_J"])[1:]
    got = np.split(stored, [len(ref[0]["stored"]) - 1])
    for seg, r, s in zip(res["segments"], ref, got):
        assert seg["ride"]["yca"] == pytest.approx(r["yca"], rel=1e-5)
    np.testing.assert_allclose(stored, np.concatenate([ref[0]["stored"][1:], ref[1]["stored"]]), atol=0.05)
    e = res["journey"]["energy"]
    assert e["storage_min_J"] >= 0.0 and e["storage_max_J"] <= 2.2 and not e["left_window"]
    assert stored.min() < 1.6 and stored.max() > 2.1  # the guard and the shedding (from 0.1 J below the top) act


def test_switching_laws_need_a_floor(params, pieces):
    with pytest.raises(ValueError, match=r"route \[store\]: min_J is needed"):
        simulate_journey(Route((Segment(pieces[0], 50.0),)), params, controller=Switching())


@pytest.mark.parametrize("route_name", ["stress_route", pytest.param("paddington_bristol", marks=pytest.mark.slow)])
def test_the_guard_keeps_the_store_in_its_window(params, route_name):
    """The bundled routes with eta 0.35, mu 0.1: LQR (K_o at every speed) leaves the store window, the guarded
    law keeps the store inside [min_J, max_J] along the whole journey (exactly, no tolerance)."""
    route = load_route(route_name)
    lqr = simulate_journey(route, params, eta=0.35, mu=0.1)
    guarded = simulate_journey(route, params, controller=Guarded(), eta=0.35, mu=0.1)
    assert lqr["journey"]["energy"]["left_window"]
    e = guarded["journey"]["energy"]
    assert route.store.min_J <= e["storage_min_J"] and e["storage_max_J"] <= route.store.max_J, e
    assert not e["left_window"]
    stored = np.asarray(guarded["storage"]["stored_J"])
    assert stored.size == len(guarded["storage"]["t_s"]) and np.all(np.isfinite(stored))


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


ROUTE_100KM = """
import json, sys
import railsusp_jax as rs
from railsusp_jax.control import Guarded, LQR, Passive
from railsusp_jax.studies._journey import simulate_journey
from railsusp_jax.track import Route, Segment, StoreWindow
s1, s2, s3 = (rs.bundled_track(n) for n in ("section1", "section2", "section3"))
segs = []
for i in range(10):  # 10 x 9.5 km of the bundled sections, a stop after every third group, then 6 km of section2
    segs += [Segment(s1, 45.0), Segment(s2, 56.0), Segment(s3, 35.0, dwell_s=60.0 if i % 3 == 2 else 0.0)]
segs.append(Segment(s2, 50.0))
route = Route(tuple(segs), StoreWindow(initial_J=100.0, min_J=0.0, max_J=500.0, self_discharge_W=0.02), "100km")
out = {}
for c in (Passive(), LQR(), Guarded()):
    r = simulate_journey(route, controller=c, eta=0.35, mu=0.1)
    json.dumps(r, allow_nan=False)
    out[c.name] = {"km": r["journey"]["length_m"] / 1e3, "yca": r["journey"]["ride"]["yca"],
                   "energy": r["journey"].get("energy")}
hwm = [l for l in open("/proc/self/status") if l.startswith("VmHWM")]
out["peak_rss_GB"] = int(hwm[0].split()[1]) / 1e6
print(json.dumps(out))
"""


@pytest.mark.slow
def test_a_100_km_route_runs_in_under_2_GB():
    """Passive, LQR and the guarded law over a 101 km route of the bundled sections in one process: its peak
    resident memory (VmHWM) under 2 GB; the guard keeps the store in its window over the whole route."""
    import json
    import subprocess
    import sys

    r = subprocess.run([sys.executable, "-c", ROUTE_100KM], capture_output=True, text=True, timeout=1500)
    assert r.returncode == 0, r.stderr[-2000:]
    d = json.loads(r.stdout.strip().splitlines()[-1])
    assert d["peak_rss_GB"] < 2.0, d
    for c in ("passive", "lqr", "guarded"):
        assert d[c]["km"] > 100.0 and 5.0 < d[c]["yca"] < 200.0, d
    e = d["guarded"]["energy"]
    assert 0.0 <= e["storage_min_J"] and e["storage_max_J"] <= 500.0, e
