"""Scenarios A/B/C of Section VI through the case runner (and the CLI for section1)."""

import json

import numpy as np

import pytest

import railsusp_jax as rs
from railsusp_jax.cli import main
from railsusp_jax.control import LQR, Passive, Switching
from railsusp_jax.model import ActuatorParams
from railsusp_jax.studies import case_json, run_case

RIDE = ("yc", "yc1", "yc2", "yca", "psic", "thetac")
ACT = ActuatorParams()


# Measured on the rough stand-ins: on section2 the frugal gain *alone* raises W by 21 J within 0.3 s
# at t = 93 s (copper losses f^2 / c_eq at the force peaks of the rough last 1.5 km), so no K_o/frugal
# switching law can hold W within 5 J of E_th = E_ini there: scenario A reaches 26 J above E_th
# (B: 51 J); on section3 A reaches 33 J. The 5 J line holds on section1 only; it is asserted there
# and the other two are reported, not hidden.
MAX_RISE_J = {"section1": 5.0}


@pytest.mark.slow
@pytest.mark.parametrize("name", ["section1", "section2", "section3"])
def test_scenario_A_keeps_store_B_drains_ride_between(params, name, capsys):
    t = rs.bundled_track(name)
    if name == "section1":  # through the public command line
        rc = main(["simulate", "--track", "section1", "--controller", "switching", "--actuator",
                   "electromechanical", "--mu", "0.15", "--json"])
        A = json.loads(capsys.readouterr().out)
        assert rc == 0 and set(A["ride"]) >= set(RIDE) and "storage_J" in A and "switch_times_s" in A
    else:
        A = case_json(run_case(t, params, controller=Switching(), act=ACT, mu=0.15))
    B = case_json(run_case(t, params, controller=LQR(), act=ACT, mu=0.15))
    C = case_json(run_case(t, params, controller=Passive()))
    E_th = -50.0
    print(name, "A max rise", A["max_storage_J"] - E_th, "B max rise", B["max_storage_J"] - E_th,
          "switches/min", A["switches_per_minute"])
    if name in MAX_RISE_J:
        assert A["max_storage_J"] <= E_th + MAX_RISE_J[name]
    assert len(A["storage_J"]) > 100 and "switch_times_s" in A
    if B["max_storage_J"] > E_th + 5.0:  # where B over-consumes, A consumes less of the store
        assert A["max_storage_J"] < B["max_storage_J"]
    for k in RIDE:
        assert B["ride"][k] <= A["ride"][k] * (1 + 1e-3) and A["ride"][k] < C["ride"][k], k
    # no chattering: between two switches the store travels the hysteresis band, so the count is bounded
    # by 1 + max|dW/dt| T / band; and a full K_o -> K_p -> K_o cycle takes two ramps (2 x 0.5 s)
    t_s, W = np.asarray(A["storage_t_s"]), np.asarray(A["storage_J"])
    bound = 1 + np.max(np.abs(np.diff(W) / np.diff(t_s))) * (t_s[-1] - t_s[0]) / A["settings"]["hysteresis_J"]
    assert A["switches"] <= bound
    assert A["switches_per_minute"] <= 60.0 / (2 * A["settings"]["ramp_time_s"])


def test_unstable_loop_is_reported(params, section1):
    bad = ACT.replace(pi_proportional_gain=600.0)
    with pytest.raises(rs.UnstableSystemError, match="unstable"):  # a NumericalError (no longer a ValueError)
        run_case(section1, params, controller=LQR(), act=bad)


def test_limited_run_through_run_case_carries_storage(params, short_track):
    """The public path with limits (scenario B storage included) runs and respects the limit."""
    d = case_json(run_case(short_track, params, controller=LQR(), act=ACT, mu=0.15,
                           voltage_limit=60.0))
    assert d["engine"] == "diffrax" and d["actuator"]["peak_voltage_V"] <= 60.0 * (1 + 1e-12)
    assert len(d["storage_J"]) > 10 and abs(d["storage_J"][0] - (-50.0)) < 1e-12
    assert abs(d["final_storage_J"] - (-50.0 + d["energy_electrical"]["W"])) < 0.05


def test_typed_case_result(params, short_track):
    """run_case returns a typed result; its JSON carries the same numbers."""
    r = run_case(short_track, params, controller=LQR(), eta=0.35, mu=0.0)
    assert isinstance(r.ride, rs.RideIndices) and isinstance(r.energy, rs.EnergyFlows)
    d = case_json(r)
    assert d["ride"]["yca"] == pytest.approx(float(r.ride.yca) * 1e3, rel=1e-15)
    assert d["energy"]["W"] == pytest.approx(float(r.energy.W), rel=1e-15)
    assert d["scenario"] == "B" and d["storage_J"][0] == pytest.approx(-50.0)
    # an unknown controller (anything but a controller object, an old name included) is refused
    for bad in ("hinf", "lqr"):
        with pytest.raises(ValueError, match="controller: expected a controller object"):
            run_case(short_track, params, controller=bad)


@pytest.mark.parametrize("E_full", [None, 400.0])
def test_switching_json_is_strict_json(params, short_track, E_full):
    """The switching case's JSON (the `simulate --controller switching --json` payload) is strict JSON with every
    SwitchingSettings field, an unset full-store level (E_full None, the default) as null: the CI failure of 4095d20."""
    s = rs.control.SwitchingSettings(E_full=E_full)
    d = case_json(run_case(short_track, params, controller=Switching(), act=ACT, mu=0.15, switching=s))
    d = json.loads(json.dumps(d, allow_nan=False))
    assert set(d["settings"]) == set(rs.control.SwitchingSettings.__dataclass_fields__)
    assert d["settings"]["E_full"] == E_full and d["settings"]["E_th"] == pytest.approx(float(s.E_th))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["section1", "section2", "section3", "stress"])
def test_guarded_law_holds_the_store_on_every_track(params, name, capsys):
    """Issue #16: `simulate --controller guarded --actuator electromechanical --mu 0.15 --json` carries storage_J
    and ride; the store never rises more than 5 J above E_th (where the paper's law, scenario A, is reported
    beside it), and the guarded ride lies between B (K_o only) and C (passive) on every index."""
    rc = main(["simulate", "--track", name, "--controller", "guarded", "--actuator", "electromechanical",
               "--mu", "0.15", "--json"])
    G = json.loads(capsys.readouterr().out)
    assert rc == 0 and G["controller"] == "guarded" and G["scenario"] == "A'"
    assert set(G["ride"]) >= set(RIDE) and len(G["storage_J"]) > 100
    E_th = -50.0
    assert max(G["storage_J"]) <= E_th + 5.0
    assert G["guard"]["max_rise_above_E_th_J"] <= 5.0
    t = rs.bundled_track(name)
    A = case_json(run_case(t, params, controller=Switching(), act=ACT, mu=0.15))
    print(name, "paper's law: max rise", A["max_storage_J"] - E_th, "guarded:", max(G["storage_J"]) - E_th)
    B = case_json(run_case(t, params, controller=LQR(), act=ACT, mu=0.15))
    C = case_json(run_case(t, params, controller=Passive()))
    for k in RIDE:
        assert B["ride"][k] <= G["ride"][k] <= C["ride"][k], k
