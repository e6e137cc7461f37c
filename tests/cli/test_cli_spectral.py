"""`railsusp spectral` JSON contracts (ideal and electromechanical actuator)."""


def test_cli_spectral(capsys):
    import json
    from railsusp_jax.cli import main
    rc = main(["spectral", "--psd", "german-low", "--rms", "1.0", "--band", "3:70", "--controller", "lqr", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and set(d["ride"]) >= {"yc", "yc1", "yc2", "yca", "psic", "thetac"} and "energy_rate_W" in d
    rc = main(["spectral", "--psd", "section1", "--rms", "1.0", "--controller", "passive", "--json"])
    d2 = json.loads(capsys.readouterr().out)
    assert rc == 0 and 30 < d2["ride"]["yca"] < 100


def test_spectral_with_electromechanical_actuator_close_to_ideal(capsys):
    import json
    from railsusp_jax.cli import main
    out = {}
    for act in ("ideal", "electromechanical"):
        rc = main(["spectral", "--controller", "lqr", "--actuator", act, "--points", "1500", "--json"])
        out[act] = json.loads(capsys.readouterr().out)
        assert rc == 0
    for k in ("yca", "psic", "thetac"):
        assert abs(out["electromechanical"]["ride"][k] / out["ideal"]["ride"][k] - 1) < 0.02
