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
