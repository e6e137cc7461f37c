import json
import subprocess
import sys

import pytest

from railsusp_jax.cli import main


def run_cli(capsys, *args):
    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_simulate_passive_json(capsys):
    rc, out, _ = run_cli(capsys, "simulate", "--track", "section1", "--controller", "passive", "--json")
    assert rc == 0
    d = json.loads(out)
    assert set(d["ride"]) >= {"yc", "yc1", "yc2", "yca", "psic", "thetac"}
    assert set(d["deflection"]) >= {"secondary_max_mm", "primary_max_mm"}
    assert d["track"]["synthetic"] and "synthetic" in d["track"]["note"]
    assert 40 < d["ride"]["yca"] < 90


def test_simulate_table_output_and_speed(capsys):
    rc, out, _ = run_cli(capsys, "simulate", "--track", "section3", "--speed", "40")
    assert rc == 0 and "y_ca" in out and "V = 40 m/s" in out


def test_modes_json(capsys):
    rc, out, _ = run_cli(capsys, "modes", "--json")
    d = json.loads(out)
    assert rc == 0 and {"eigenvalues", "max_real_part", "critical_speed_m_s"} <= set(d)
    assert d["max_real_part"] < 0 and d["critical_speed_m_s"] > 50


def test_track_synth_and_info(tmp_path, capsys):
    f = tmp_path / "my.csv"
    rc, _, _ = run_cli(capsys, "track", "synth", "--psd", "fra-5", "--length", "300", "--rms", "2.0",
                       "--band", "3:70", "--seed", "4", "--out", str(f))
    assert rc == 0 and f.exists()
    rc, out, _ = run_cli(capsys, "track", "info", str(f), "--json")
    d = json.loads(out)
    assert abs(d["rms_mm"] - 2.0) < 1e-4 and d["provenance"]["spectrum"] == "fra-5"
    rc, out, _ = run_cli(capsys, "simulate", "--track", str(f), "--json")
    assert rc == 0 and json.loads(out)["track"]["synthetic"]


@pytest.mark.parametrize("args,needle", [
    (["simulate", "--track", "nope.csv"], "nope.csv"),
    (["simulate", "--track", "section1", "--speed", "-3"], "speed"),
    (["track", "synth", "--band", "70:3", "--out", "x.csv"], "band"),
])
def test_errors_are_clear(capsys, args, needle):
    rc, _, err = run_cli(capsys, *args)
    assert rc == 2 and needle in err and "Traceback" not in err


def test_console_script_installed():
    r = subprocess.run([sys.executable, "-m", "railsusp_jax.cli", "modes", "--json"], capture_output=True,
                       text=True, timeout=300)
    assert r.returncode == 0 and "critical_speed_m_s" in r.stdout
