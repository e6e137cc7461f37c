"""Bad and unusual inputs: a one-line message naming the input, a documented exit code
(2 bad input, 3 numerical failure, 130 interrupted), never a traceback, nothing overwritten."""

import json
import math
import os
import stat

import pytest

import railsusp_jax as rs
from railsusp_jax.cli import main
from railsusp_jax.track import make_track, write_track


def run(capsys, *args):
    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def one_line_error(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.lstrip().startswith("iter")]
    assert "Traceback" not in err
    assert len(lines) == 1 and lines[0].startswith("railsusp: "), err
    return lines[0]


@pytest.mark.parametrize("args,needle", [
    (["simulate", "--track", "section1", "--speed", "-50"], "speed"),
    (["simulate", "--track", "section1", "--speed", "nan"], "--speed"),
    (["simulate", "--track", "section1", "--controller", "lqr", "--eta", "1.5"], "--eta"),
    (["simulate", "--track", "section1", "--controller", "lqr", "--mu", "nan"], "--mu"),
    (["simulate", "--track", "section1", "--controller", "lqr", "--mu", "-0.1"], "--mu"),
    (["simulate", "--track", "section1", "--controller", "lqr", "--rho", "-0.01", "0.4", "0.01", "4e-11"], "--rho"),
    (["simulate", "--track", "section1", "--controller", "lqr", "--rho", "nan", "0.4", "0.01", "4e-11"], "--rho"),
    (["simulate", "--track", "section1", "--controller", "lqr", "--rho", "0.01", "0.4", "0.01", "0"], "--rho"),
    (["simulate", "--track", "section1", "--controller", "lqr", "--substeps", "0"], "--substeps"),
    (["simulate", "--track", "section1", "--controller", "switching", "--hysteresis", "0"], "--hysteresis"),
    (["simulate", "--track", "stress", "--controller", "guarded", "--guard-margin", "-1"], "--guard-margin"),
    (["simulate", "--track", "stress", "--controller", "guarded", "--guard-width", "nan"], "--guard-width"),
    (["simulate", "--track", "nosuchtrack", "--controller", "guarded"], "nosuchtrack"),
    (["sweep", "speed=-50:-50:1", "--track", "section1", "--json"], "speed"),
    (["sweep", "car_body_mass=-100:-100:1", "--track", "section1", "--json"], "car_body_mass"),
    (["sweep", "rho4=0:0:1", "--track", "section1", "--json"], "rho4"),
    (["sweep", "eta=0.1:1.5:3", "--track", "section1", "--json"], "eta"),
    (["sweep", "rho4=1e-11:1e-10:0", "--track", "section1", "--json"], "rho4"),
    (["sweep", "rho4=1e-11:1e-10:16", "--track", "section1", "--chunk", "0", "--json"], "--chunk"),
    (["optimize", "--tracks", "section1", "--eta", "2"], "--eta"),
    (["optimize", "--tracks", "section1", "--maxiter", "0"], "--maxiter"),
    (["optimize", "--tracks", "section1", "--design-map", "eta=0.05:0.5"], "--design-map"),
    (["optimize", "--tracks", "section1", "--design-map", "eta=0.05:1.2:5"], "--design-map"),
    (["optimize", "--tracks", "section1", "--design-map", "nu=0:0.5:5"], "--design-map"),
    (["optimize", "--tracks", "section1", "--design-map", "mu=0.5:0.1:5"], "--design-map"),
    (["optimize", "--tracks", "section1", "--design-map", "mu=0:0.5:5", "--budget", "5"], "--budget"),
    (["optimize", "--tracks", "section1", "--design-map", "mu=0:0.5:5", "--map-nodes", "1"], "--map-nodes"),
    (["optimize", "--tracks", "section1", "--design-map", "mu=0:0.5:5", "--check-points", "-1"], "--check-points"),
    (["optimize", "--tracks", "section1", "--actuator", "electromechanical", "--vary", "rho4,k_t",
      "--design-map", "eta=0.1:0.3:3"], "eta"),
    (["optimize", "--ensemble", "german-low:realisations=1:length=100"], "--ensemble"),
    (["optimize", "--ensemble", "nosuch:realisations=4:length=100"], "--ensemble"),
    (["optimize", "--ensemble", "german-low:realisations=4:length=100", "--ensemble-constraint", "quantile:2"],
     "--ensemble-constraint"),
    (["optimize", "--ensemble", "german-low:realisations=4:length=100", "--validate-realisations", "0"],
     "--validate-realisations"),
    (["optimize", "--domain", "spectral", "--psd", "nosuch"], "--psd"),
    (["optimize", "--domain", "spectral", "--band", "80:3"], "--band"),
    (["optimize", "--domain", "spectral", "--points", "10"], "--points"),
    (["optimize", "--domain", "spectral", "--energy-margin", "-0.1"], "--energy-margin"),
    (["optimize", "--domain", "spectral", "--energy-margin", "1.5"], "--energy-margin"),
    (["optimize", "--tracks", "section1", "--energy-margin", "0.05"], "--energy-margin"),
    (["optimize", "--domain", "spectral", "--actuator", "electromechanical"], "spectral"),
])
def test_bad_values_exit_2_naming_the_input(capsys, args, needle):
    rc, out, err = run(capsys, *args)
    line = one_line_error(err)
    assert rc == 2 and needle in line, line
    assert out == ""


def test_passive_above_critical_speed_is_refused_with_the_critical_speed(capsys):
    rc, out, err = run(capsys, "simulate", "--track", "section1", "--speed", "130", "--json")
    line = one_line_error(err)
    assert rc == 3 and "unstable" in line and "critical speed" in line and "123.6" in line
    assert out == ""


def test_extreme_speed_is_refused(capsys):
    rc, _, err = run(capsys, "simulate", "--track", "section1", "--speed", "1e6", "--json")
    line = one_line_error(err)
    assert rc in (2, 3) and "speed" in line


def test_track_shorter_than_the_vehicle(tmp_path, capsys):
    f = tmp_path / "tiny.csv"
    write_track(f, make_track([0.0, 0.25, 0.5], [0.0, 1e-3, 0.0], name="tiny"))
    rc, _, err = run(capsys, "simulate", "--track", str(f), "--json")
    line = one_line_error(err)
    assert rc == 2 and "tiny" in line and "shorter than the vehicle" in line


def test_riccati_failure_exits_3(capsys, monkeypatch):
    from railsusp_jax.control import RiccatiError
    from railsusp_jax.cli import _simulate

    def boom(*a, **k):
        raise RiccatiError("Riccati residual 1e-3 above tolerance 1e-8")
    monkeypatch.setattr(_simulate, "run_case", boom)
    rc, _, err = run(capsys, "simulate", "--track", "section1", "--controller", "lqr")
    assert rc == 3 and "Riccati" in one_line_error(err)


@pytest.mark.parametrize("exc,code", [(KeyboardInterrupt(), 130), (FloatingPointError("nan in run"), 3),
                                      (PermissionError(13, "Permission denied", "/x/y.json"), 2),
                                      (RuntimeError("something unexpected"), 1)])
def test_every_exception_class_ends_in_one_line(capsys, monkeypatch, exc, code):
    from railsusp_jax.cli import _modes

    def boom(args):
        raise exc
    monkeypatch.setattr(_modes, "run", boom)
    rc, _, err = run(capsys, "modes")
    line = one_line_error(err)
    assert rc == code
    if code == 1:
        assert "--debug" in line


def test_debug_shows_the_traceback(capsys, monkeypatch):
    from railsusp_jax.cli import _modes

    def boom(args):
        raise RuntimeError("something unexpected")
    monkeypatch.setattr(_modes, "run", boom)
    with pytest.raises(RuntimeError):
        main(["--debug", "modes"])


def test_unwritable_and_directory_outputs(tmp_path, capsys):
    d = tmp_path / "ro"
    d.mkdir()
    os.chmod(d, stat.S_IRUSR | stat.S_IXUSR)
    try:
        if os.access(d, os.W_OK):  # running as root: permission bits do not bind; sysfs refuses new files
            if not os.path.isdir("/sys") or os.access("/sys", os.W_OK) and _can_create("/sys"):
                pytest.skip("no read-only folder available to this user")
            d = type(tmp_path)("/sys")
        rc, _, err = run(capsys, "track", "synth", "--length", "300", "--out", str(d / "t.csv"))
        line = one_line_error(err)
        assert rc == 2 and str(d) in line and not (d / "t.csv").exists()
    finally:
        os.chmod(tmp_path / "ro", stat.S_IRWXU)


def _can_create(folder) -> bool:
    try:
        fd = os.open(os.path.join(folder, ".railsusp-probe"), os.O_CREAT | os.O_WRONLY)
    except OSError:
        return False
    os.close(fd)
    os.unlink(os.path.join(folder, ".railsusp-probe"))
    return True


def test_output_onto_a_directory(tmp_path, capsys):
    rc, _, err = run(capsys, "track", "synth", "--length", "300", "--out", str(tmp_path))
    line = one_line_error(err)
    assert rc == 2 and str(tmp_path) in line


def test_json_output_is_strict(capsys):
    rc, out, _ = run(capsys, "simulate", "--track", "section1", "--controller", "lqr", "--json")
    assert rc == 0
    json.loads(out, parse_constant=lambda c: pytest.fail(f"non-strict JSON token {c}"))


def test_constructors_validate():
    with pytest.raises(ValueError, match="car_body_mass"):
        rs.VehicleParams(car_body_mass=-1.0)
    with pytest.raises(ValueError, match="speed"):
        rs.VehicleParams().replace(speed=math.nan)


@pytest.fixture(scope="module")
def track200(tmp_path_factory):
    t = rs.bundled_track("section1").crop(0.0, 200.0)
    f = tmp_path_factory.mktemp("tracks") / "s200.csv"
    write_track(f, t)
    return f


def test_finished_optimisation_is_not_overwritten(tmp_path, capsys, track200):
    out = tmp_path / "opt"
    args = ["optimize", "--tracks", str(track200), "--vary", "rho4", "--validate", "none", "--out", str(out), "--json"]
    rc, _, _ = run(capsys, *args)
    assert rc == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    rc, _, err = run(capsys, *args)
    line = one_line_error(err)
    assert rc == 2 and "--force" in line and str(out) in line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before
    rc, _, _ = run(capsys, *args, "--force")
    assert rc == 0


@pytest.mark.parametrize("change,field", [(["--speed", "45"], "vehicle"), (["--mu", "0.05"], "mu"),
                                          (["--bounds", "rho4=1e-12:1e-9"], "bounds")])
def test_resume_refuses_a_changed_problem(tmp_path, capsys, track200, change, field):
    out = tmp_path / "opt"
    base = ["optimize", "--tracks", str(track200), "--vary", "rho4", "--validate", "none", "--out", str(out),
            "--maxiter", "2", "--json"]
    run(capsys, *base)
    rc, _, err = run(capsys, *base, "--resume", *change)
    line = one_line_error(err)
    assert rc == 2 and field in line and "checkpoint.json" in line


def test_resume_refuses_other_track_content_under_the_same_name(tmp_path, capsys, track200):
    out = tmp_path / "opt"
    base = ["optimize", "--vary", "rho4", "--validate", "none", "--out", str(out), "--maxiter", "2", "--json"]
    run(capsys, *base, "--tracks", str(track200))
    other = tmp_path / track200.name  # same file name, other content
    t = rs.bundled_track("section2").crop(0.0, 200.0)
    write_track(other, make_track(t.distance, t.lateral, name="s200"))
    rc, _, err = run(capsys, *base, "--tracks", str(other), "--resume")
    line = one_line_error(err)
    assert rc == 2 and "tracks" in line


def test_corrupt_checkpoint_is_refused_naming_the_file(tmp_path, capsys, track200):
    out = tmp_path / "opt"
    base = ["optimize", "--tracks", str(track200), "--vary", "rho4", "--validate", "none", "--out", str(out),
            "--maxiter", "2", "--json"]
    run(capsys, *base)
    (out / "checkpoint.json").write_text("{not json")
    rc, _, err = run(capsys, *base, "--resume")
    line = one_line_error(err)
    assert rc == 2 and "checkpoint.json" in line


def test_sweep_refuses_unstable_designs_naming_them(capsys):
    rc, out, err = run(capsys, "sweep", "speed=100:140:3", "--track", "section1", "--controller", "passive", "--json")
    line = one_line_error(err)
    assert rc == 3 and "speed = 140" in line and "unstable" in line and out == ""


@pytest.mark.parametrize("command,module,attr", [
    (["simulate", "--track", "section1"], "_simulate", "run_case"),
    (["sweep", "rho4=1e-11:1e-10:4", "--track", "section1", "--json"], "_sweep", "run_sweep"),
])
def test_ctrl_c_in_simulate_and_sweep_exits_130(capsys, monkeypatch, command, module, attr):
    import importlib
    mod = importlib.import_module(f"railsusp_jax.cli.{module}")

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(mod, attr, interrupted)
    rc, out, err = run(capsys, *command)
    assert rc == 130 and "interrupted" in one_line_error(err) and out == ""
