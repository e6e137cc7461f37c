"""Long runs in chunks (bounded memory) equal the unchunked run."""

import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.control import LQR, Passive, build_system
from railsusp_jax.metrics import actuator_duty, deflections, electrical_works, long_run_summary, mechanical_works, ride
from railsusp_jax.simulate import simulate


@pytest.fixture(scope="module")
def track():
    return rs.synthesize_track("german-low", length_m=3000.0, rms_mm=1.0, band_m=(3.0, 70.0), seed=3, name="long-test")


@pytest.mark.parametrize("kind", ["passive", "lqr", "electromechanical"])
def test_chunked_equals_unchunked(params, track, kind):
    act = rs.ActuatorParams() if kind == "electromechanical" else None
    sub = 4 if act is not None else 1
    system, _ = build_system(params, Passive() if kind == "passive" else LQR(), None, act)
    sim = simulate(system, track, substeps=sub)
    s = long_run_summary(system, track, substeps=sub, chunk=2999, actuator=act)  # ragged chunks, several of them
    assert s.samples == sim.y.shape[0] and s.t_chunks.shape[0] > 3
    r, d = ride(sim), deflections(sim)
    for k in ("yc", "yc1", "yc2", "yca", "psic", "thetac"):
        assert float(getattr(s.ride, k)) == pytest.approx(float(getattr(r, k)), rel=1e-10), k
    assert float(s.deflections.secondary_max) == pytest.approx(float(d.secondary_max), rel=1e-10)
    assert float(s.deflections.primary_max) == pytest.approx(float(d.primary_max), rel=1e-10)
    if kind != "passive":
        w = mechanical_works(sim)
        assert float(s.works.plus) == pytest.approx(float(w.plus), rel=1e-9)
        assert float(s.works.minus) == pytest.approx(float(w.minus), rel=1e-9)
        np.testing.assert_allclose(np.asarray(s.works_chunks)[-1, :2], [float(w.plus), float(w.minus)], rtol=1e-9)
    if act is not None:
        e, du = electrical_works(sim), actuator_duty(sim, act)
        assert float(s.electrical.plus) == pytest.approx(float(e.plus), rel=1e-9)
        for f in ("peak_motor_speed", "rms_torque", "peak_torque", "tracking_error", "rms_current"):
            assert float(getattr(s.duty, f)) == pytest.approx(float(getattr(du, f)), rel=1e-9), f
