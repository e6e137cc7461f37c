"""`railsusp simulate --actuator electromechanical --json` contract."""


def test_cli_json_keys(capsys):
    from railsusp_jax.cli import main
    import json
    rc = main(["simulate", "--track", "section3", "--controller", "lqr", "--actuator", "electromechanical",
               "--mu", "0.15", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and set(d["energy_electrical"]) >= {"E_plus", "E_minus", "W"}
    assert set(d["actuator"]) >= {"c_eq", "peak_motor_speed_rpm", "rms_torque_Nm", "peak_torque_Nm"}
    assert d["closed_loop"]["max_real_part"] < 0 and d["closed_loop"]["states"] == 46


def test_energy_blocks_say_their_law_and_the_text_shows_the_actuators_w(capsys, tmp_path):
    """The eq (14) block names its law and eta; the electrical energy is the actuator's W (text first), and the
    echo carries the actuator (Table VI, or --config [actuator]) exactly."""
    from railsusp_jax.cli import main
    from railsusp_jax.model import load_config
    import json
    cfg = tmp_path / "act.toml"
    cfg.write_text("[actuator]\nscrew_pitch = 7.71e-4\n")
    args = ["simulate", "--track", "section3", "--controller", "lqr", "--actuator", "electromechanical", "--mu", "0.15",
            "--config", str(cfg)]
    assert main(args + ["--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["energy"]["eta"] == 0.35 and "eq (14)" in d["energy"]["law"] and d["energy"]["mu"] == 0.15
    assert "v_a i_a" in d["energy_electrical"]["law"] and d["energy_electrical"]["mu"] == 0.15
    act = d["inputs"]["actuator"]
    assert act.pop("model") == "electromechanical" and act.pop("c_eq") == load_config(cfg)["actuator"].c_eq
    assert act == load_config(cfg)["actuator"].to_dict() and act["screw_pitch"] == 7.71e-4
    assert main(args) == 0
    text = capsys.readouterr().out
    first = next(line for line in text.splitlines() if " W " in line)
    assert "actuator W (electrical energy" in first and f"W {d['energy_electrical']['W']:.2f} J" in first
    assert "not the actuator's W" in text
