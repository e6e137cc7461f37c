"""`railsusp simulate --controller lqr` and `railsusp sensitivity` JSON contracts."""

import json

import numpy as np

from railsusp_jax.cli import main


def test_cli_lqr_json_and_sensitivity(capsys):
    rc = main(["simulate", "--track", "section1", "--controller", "lqr", "--eta", "0.35", "--mu", "0.0", "--json"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and set(d["energy"]) >= {"E_plus", "E_minus", "W"}
    assert d["closed_loop"]["max_real_part"] < 0
    rc = main(["sensitivity", "--track", "section3", "--controller", "lqr", "--json"])
    s = json.loads(capsys.readouterr().out)
    assert rc == 0
    for k in ("rho1", "rho2", "rho3", "rho4", "eta", "mu"):
        assert k in s["gradient"]["W"] and k in s["gradient"]["yca"]
        assert np.isclose(s["gradient_log"]["W"][k], s["gradient"]["W"][k] * s["at"][k])
