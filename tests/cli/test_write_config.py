"""``optimize --write-config``: the optimum as a TOML that ``--config`` reads back to the same numbers;
``simulate`` from it on the same track reproduces the optimum's ride and exact (unsmoothed) W as the
optimisation JSON reports them, to 1e-9 relative (docs/outputs.md)."""

import pytest

import railsusp_jax as rs
from railsusp_jax.cli import main
from railsusp_jax.model import dump_config, load_config
from tests._helpers import cli_json, cli_run, write_track200

REL = 1e-9


run, run_json = cli_run, cli_json


@pytest.fixture(scope="module")
def track200(tmp_path_factory):
    return write_track200(tmp_path_factory.mktemp("tracks"))


def rel(a, b) -> float:
    return abs(a - b) / abs(b)


def round_trip(capsys, tmp_path, track, opt_args, sim_args, name=None):
    """optimize with --write-config, simulate from the file; the largest relative errors of ride and W."""
    cfg = tmp_path / "optimum.toml"
    res = run_json(capsys, "optimize", "--tracks", track, "--validate", "none", "--quiet", "--write-config", cfg,
                   *opt_args)
    assert res["config_written"] == str(cfg)
    read = load_config(cfg)
    assert read["vehicle"].to_dict() == res["inputs"]["vehicle"]
    assert [read["controller"][k] for k in ("rho1", "rho2", "rho3", "rho4")] == pytest.approx(
        [res["design"][k] for k in ("rho1", "rho2", "rho3", "rho4")], rel=1e-15)
    sim = run_json(capsys, "simulate", "--config", cfg, "--track", track, "--controller", "lqr", *sim_args)
    t = res["per_track"][name or next(iter(res["per_track"]))]
    ride = max(rel(sim["ride"][k], t["ride"][k]) for k in t["ride"])
    W = sim["energy_electrical"]["W"] if "energy_electrical" in sim else sim["energy"]["W"]
    return res, read, ride, rel(W, t["W_exact_J"])


def test_dump_config_reads_back_exactly(tmp_path):
    p = rs.VehicleParams().replace(car_body_mass=28000.0 + 1e-9, speed=40.0 / 3.0)
    act = rs.ActuatorParams().replace(torque_constant=0.1 / 3.0, screw_pitch=7.123456789012345e-4)
    rho = (0.1 / 7.0, 0.4, 1e-7 / 3.0, 4.5e-11 / 7.0)
    f = tmp_path / "c.toml"
    f.write_text(dump_config(p, act, rho, comments=("a\nmulti-line comment",)))
    cfg = load_config(f)
    assert cfg["vehicle"].to_dict() == p.to_dict() and cfg["actuator"].to_dict() == act.to_dict()
    assert tuple(cfg["controller"][k] for k in ("rho1", "rho2", "rho3", "rho4")) == rho


def test_round_trip_ideal_actuator(capsys, tmp_path, track200):
    res, read, ride, W = round_trip(capsys, tmp_path, track200, ["--vary", "rho4", "--maxiter", "2", "--eta", "0.3",
                                                                  "--mu", "0.1"], ["--eta", "0.3", "--mu", "0.1"])
    print(f"ideal: ride rel {ride:.2e}, W rel {W:.2e}")
    assert ride <= REL and W <= REL, (ride, W)
    assert read["actuator"].to_dict() == rs.ActuatorParams().to_dict()


def test_write_config_refuses_an_existing_file_without_force(capsys, tmp_path, track200):
    cfg = tmp_path / "there.toml"
    cfg.write_text("# mine\n")
    rc, _, err = run(capsys, "optimize", "--tracks", track200, "--validate", "none", "--write-config", cfg)
    assert rc == 2 and "--write-config" in err and "--force" in err and cfg.read_text() == "# mine\n"
    rc, _, err = run(capsys, "optimize", "--tracks", track200, "--design-map", "mu=0:0.1:2", "--write-config",
                     tmp_path / "new.toml")
    assert rc == 2 and "--write-config" in err and not (tmp_path / "new.toml").exists()
    rc, _, err = run(capsys, "optimize", "--tracks", track200, "--write-config", tmp_path)
    assert rc == 2 and "folder" in err


@pytest.mark.slow
def test_round_trip_28t_case(capsys, tmp_path):
    """The issue's case: 28 t at 40 m/s, a 3 km German-low track (band 3-70 m, RMS 1.5 mm, seed 1), eta 0.35,
    mu 0.1, --vary rho: simulate from the written file reproduces ride and exact W to 1e-9."""
    track = tmp_path / "gl3k.csv"
    assert main(["track", "synth", "--psd", "german-low", "--length", "3000", "--rms", "1.5", "--band", "3:70",
                 "--seed", "1", "--out", str(track)]) == 0
    base = tmp_path / "light.toml"
    base.write_text("[vehicle]\ncar_body_mass = 28000.0\nspeed = 40.0\n")
    capsys.readouterr()
    res, read, ride, W = round_trip(capsys, tmp_path, track, ["--config", base, "--vary", "rho", "--eta", "0.35",
                                                              "--mu", "0.1"], ["--eta", "0.35", "--mu", "0.1"])
    print(f"28 t case: ride rel {ride:.2e}, W rel {W:.2e} (W {res['per_track']['gl3k']['W_exact_J']:.6g} J)")
    assert ride <= REL and W <= REL, (ride, W)
    assert read["vehicle"].car_body_mass == 28000.0 and read["vehicle"].speed == 40.0


@pytest.mark.slow
def test_round_trip_electromechanical_actuator(capsys, tmp_path, track200):
    """k_t, n, r_arm varied: the written [actuator] carries them (k_e tied to k_t) and the electrical W.

    This optimum's exact W is the small difference of the harvested and spent energies (-5.7e-4 J of
    E+ = 12.41 J, E- = -12.41 J, with the curving constraint active since #26's limits): the two runs agree on
    it to 3e-12 J, 5e-9 of W itself and 1.2e-13 of the throughput E+ + |E-|, so W is compared on that scale."""
    res, read, ride, W = round_trip(capsys, tmp_path, track200, ["--actuator", "electromechanical", "--vary",
                                                                  "rho4,actuator", "--maxiter", "60", "--mu", "0.1"],
                                    ["--actuator", "electromechanical", "--mu", "0.1"])
    sim = run_json(capsys, "simulate", "--config", tmp_path / "optimum.toml", "--track", track200, "--controller",
                   "lqr", "--actuator", "electromechanical", "--mu", "0.1")["energy_electrical"]
    t = next(iter(res["per_track"].values()))
    W_scale = abs(sim["W"] - t["W_exact_J"]) / (sim["E_plus"] + abs(sim["E_minus"]))
    print(f"electromechanical: ride rel {ride:.2e}, W rel {W:.2e} of W, {W_scale:.2e} of E+ + |E-|")
    assert ride <= REL and W_scale <= REL, (ride, W_scale)
    a = read["actuator"]
    assert (a.torque_constant, a.screw_pitch, a.winding_resistance) == pytest.approx(
        (res["design"]["k_t"], res["design"]["n"], res["design"]["r_arm"]), rel=1e-15)
    assert a.back_emf_constant == a.torque_constant
