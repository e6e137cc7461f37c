"""Issue #25, silently accepted inputs (beyond track data): each is now read or refused with one line on
stderr and exit 2 (or, for the [controller] table, read: the run changes as --rho would change it)."""

import json

import pytest

import railsusp_jax as rs
from railsusp_jax.track import write_track
from tests.cli.test_bad_inputs import one_line_error, run


@pytest.fixture(scope="module")
def track200(tmp_path_factory):
    f = tmp_path_factory.mktemp("tracks") / "s200.csv"
    write_track(f, rs.bundled_track("section1").crop(0.0, 200.0))
    return f


def _cfg(tmp_path, text):
    f = tmp_path / "c.toml"
    f.write_text(text)
    return str(f)


def _yca(capsys, *args):
    rc, out, err = run(capsys, *args, "--json")
    assert rc == 0, err
    return json.loads(out)


def test_the_controller_table_of_a_config_is_read(tmp_path, capsys, track200):
    """[controller] rho = [...] in --config was ignored at 32e2feb."""
    base = ["simulate", "--track", str(track200), "--controller", "lqr"]
    cfg = _cfg(tmp_path, "[controller]\nrho = [0.01, 0.4, 0.01, 1e-10]\n")
    from_cfg = _yca(capsys, *base, "--config", cfg)
    from_rho = _yca(capsys, *base, "--rho", "0.01", "0.4", "0.01", "1e-10")
    default = _yca(capsys, *base)
    assert from_cfg["rho"] == from_rho["rho"] == {"rho1": 0.01, "rho2": 0.4, "rho3": 0.01, "rho4": 1e-10}
    assert from_cfg["ride"] == from_rho["ride"] != default["ride"]
    explicit = _yca(capsys, *base, "--config", cfg, "--rho", "0.01", "0.4", "0.01", "4e-11")  # --rho wins
    assert explicit["ride"] == default["ride"]


@pytest.mark.parametrize("text,needle", [("[controller]\nrho = [0.01, 0.4]\n", "[controller]"),
                                         ("[controller]\nrho6 = 1.0\n", "rho6"),
                                         ("[controller]\nrho = [0.01, 0.4, 0.01, -1]\n", "rho4"),
                                         ("[vehicle]\nspeeed = 40.0\n", "speeed"),
                                         ("[actuator]\nscrew_pitch = nan\n", "screw_pitch")])
def test_a_bad_config_table_is_refused_naming_it(tmp_path, capsys, track200, text, needle):
    rc, _, err = run(capsys, "simulate", "--track", str(track200), "--controller", "lqr", "--config",
                     _cfg(tmp_path, text))
    line = one_line_error(err)
    assert rc == 2 and needle in line and "c.toml" in line


@pytest.mark.parametrize("text,extra,table", [("[controller]\nrho4 = 1e-10\n", [], "[controller]"),
                                              ("[actuator]\nscrew_pitch = 7e-4\n", ["--actuator", "electromechanical"],
                                               "[actuator]")])
def test_a_sweep_refuses_a_table_it_would_not_read(tmp_path, capsys, track200, text, extra, table):
    rc, _, err = run(capsys, "sweep", "rho1=0.01:0.02:2", "--track", str(track200), "--config", _cfg(tmp_path, text),
                     *extra)
    line = one_line_error(err)
    assert rc == 2 and table in line and "sweep" in line


def _optimize(capsys, track200, *extra):
    return run(capsys, "optimize", "--tracks", str(track200), "--validate", "none", "--maxiter", "6", "--quiet",
               *extra)


@pytest.mark.parametrize("extra,needle", [
    (["--vary", "rho4", "--objective", "yca:-1"], "--objective: term 'yca': weight of 'yca' must be finite and > 0"),
    (["--vary", "rho4", "--objective", "yca:0,psic:1"], "--objective: term 'yca': weight of 'yca'"),
    (["--vary", "rho", "--bounds", "k_t=0.1:1"], "--bounds: a bound for 'k_t', but k_t is not varied"),
    (["--vary", "rho1,rho1"], "--vary: design variable 'rho1' given twice"),
    (["--vary", "rho4", "--budget", "nan"], "--budget"),
])
def test_optimize_refuses_what_it_used_to_ignore(capsys, track200, extra, needle):
    """--objective yca:-1 maximised the ride and --bounds k_t=... with --vary rho was ignored at 32e2feb."""
    rc, _, err = _optimize(capsys, track200, *extra)
    line = one_line_error(err)
    assert rc == 2 and needle in line


def test_optimize_starts_from_the_controller_table(tmp_path, capsys, track200):
    cfg = _cfg(tmp_path, "[controller]\nrho1 = 0.02\n")
    rc, out, err = _optimize(capsys, track200, "--vary", "rho4", "--config", cfg, "--json")
    assert rc == 0, err
    assert json.loads(out)["design"]["rho1"] == 0.02  # held at the config's value (rho4 is free)


@pytest.mark.parametrize("extra,needle", [(["--band", "80:3"], "--band"), (["--band", "0:70"], "--band"),
                                          (["--band", "-3:70"], "--band"), (["--points", "1"], "--points"),
                                          (["--points", "49"], "--points")])
def test_spectral_refuses_a_bad_band_or_too_few_points(capsys, extra, needle):
    """--band 80:3 was accepted, --band 0:70 exited 1 (ZeroDivisionError) and --points 1 gave y_ca 0.00 and
    W nan at 32e2feb."""
    rc, _, err = run(capsys, "spectral", "--controller", "lqr", *extra)
    line = one_line_error(err)
    assert rc == 2 and needle in line
