"""--out folders through the CLI: one run at a time (exit 2 naming the folder while another run holds it),
an earlier run refused unless --force (optimize, sweep, reproduce), and --force transactional: an
interrupted (130) or failing (3) forced run leaves the old files byte for byte; a finished one replaces
the whole set. Checkpoints are validated on --resume (exit 2 naming checkpoint.json)."""

import fcntl
import json
import math
import os
import stat
import subprocess
import sys

import pytest

import railsusp_jax as rs
from railsusp_jax.cli import main
from railsusp_jax.track import write_track

LOCK = ".railsusp.lock"


def run(capsys, *args):
    rc = main([str(a) for a in args])
    out = capsys.readouterr()
    return rc, out.out, out.err


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip() and not ln.lstrip().startswith("iter")]
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith("railsusp: "), err
    return lines[0]


def snapshot(folder):
    """Every entry but the lock file (bytes of files)."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else "dir")
            for p in sorted(folder.rglob("*")) if p.name != LOCK}


@pytest.fixture(scope="module")
def track200(tmp_path_factory):
    """The track of tests/cli/test_bad_inputs.py (the same compiled programs)."""
    f = tmp_path_factory.mktemp("tracks") / "s200.csv"
    write_track(f, rs.bundled_track("section1").crop(0.0, 200.0))
    return f


def optimize_args(track, out, *more):
    return ["optimize", "--tracks", track, "--vary", "rho4", "--validate", "none", "--out", out, "--maxiter", "4",
            "--json", *more]


def sweep_args(track, out, *more):
    return ["sweep", "rho4=2e-11:6e-11:3", "--track", track, "--out", out, "--json", *more]


@pytest.fixture(scope="module")
def finished_opt(track200, tmp_path_factory):
    out = tmp_path_factory.mktemp("opt") / "run"
    assert main([str(a) for a in optimize_args(track200, out)]) == 0
    return out


@pytest.fixture
def old_opt(finished_opt, tmp_path):
    import shutil
    out = tmp_path / "run"
    shutil.copytree(finished_opt, out)
    return out


def hold(folder):
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


@pytest.mark.parametrize("command", ["optimize", "sweep", "design-map", "reproduce"])
def test_a_second_run_into_a_folder_in_use_is_refused(capsys, tmp_path, track200, command):
    out = tmp_path / "busy"
    args = {"optimize": optimize_args(track200, out), "sweep": sweep_args(track200, out),
            "design-map": optimize_args(track200, out, "--design-map", "mu=0:0.1:2"),
            "reproduce": ["reproduce", "--out", out, "--only", "table1"]}[command]
    fd = hold(out)
    try:
        rc, stdout, err = run(capsys, *args)
    finally:
        os.close(fd)
    line = one_line(err)
    assert rc == 2 and str(out) in line and "another run" in line and stdout == ""
    assert sorted(os.listdir(out)) == [LOCK]


def test_sweep_twice_is_refused_unless_force(capsys, tmp_path, track200):
    out = tmp_path / "sw"
    assert run(capsys, *sweep_args(track200, out))[0] == 0
    before = snapshot(out)
    rc, stdout, err = run(capsys, *sweep_args(track200, out))
    line = one_line(err)
    assert rc == 2 and str(out) in line and "--force" in line and stdout == ""
    assert snapshot(out) == before
    rc, stdout, _ = run(capsys, "sweep", "rho4=3e-11:5e-11:2", "--track", track200, "--out", out, "--json",
                        "--force")
    assert rc == 0
    res = json.loads((out / "sweep.json").read_text())
    assert res == json.loads(stdout) and len(res["rows"]) == 2
    assert sorted(n for n in os.listdir(out) if n.startswith(".")) == [LOCK]


class _InterruptAt:
    """sys.stderr that raises ``exc`` when the CLI's progress line of iteration ``k`` is printed (the
    progress callback runs after the iteration's checkpoint is written)."""

    def __init__(self, k, exc):
        self.needle, self.exc, self.text = f"iter {k:3d}:", exc, []

    def write(self, s):
        if self.needle in s:
            raise self.exc
        self.text.append(s)
        return len(s)

    def flush(self):
        pass


@pytest.mark.parametrize("exc,code", [(KeyboardInterrupt, 130), (RuntimeError("simulated solver failure"), 3)])
def test_an_interrupted_or_failing_forced_optimize_leaves_the_old_run(capsys, monkeypatch, old_opt, track200,
                                                                      exc, code):
    before = snapshot(old_opt)
    assert json.loads((old_opt / "checkpoint.json").read_text())["finished"]
    fake = _InterruptAt(2, exc)
    monkeypatch.setattr(sys, "stderr", fake)
    rc = main([str(a) for a in optimize_args(track200, old_opt, "--force")])
    monkeypatch.undo()
    assert rc == code, "".join(fake.text)
    assert snapshot(old_opt) == before  # optimize.json, history.csv, convergence.png, the old checkpoint
    if code == 130:
        assert "left as it was" in "".join(fake.text)


def test_a_forced_optimize_replaces_the_whole_set(capsys, old_opt, track200):
    old = {n: (old_opt / n).read_bytes() for n in ("optimize.json", "checkpoint.json", "history.csv")}
    rc, stdout, _ = run(capsys, *optimize_args(track200, old_opt, "--force", "--maxiter", "2"))
    assert rc == 0
    res = json.loads(stdout)
    assert json.loads((old_opt / "optimize.json").read_text())["history"] == res["history"]
    ck = json.loads((old_opt / "checkpoint.json").read_text())
    assert ck["finished"] and len(ck["history"]) == len(res["history"])
    assert all((old_opt / n).read_bytes() != b for n, b in old.items())
    assert sorted(n for n in os.listdir(old_opt) if n.startswith(".")) == [LOCK]


def test_force_with_resume_is_refused(capsys, old_opt, track200):
    before = snapshot(old_opt)
    rc, _, err = run(capsys, *optimize_args(track200, old_opt, "--force", "--resume"))
    line = one_line(err)
    assert rc == 2 and "--resume" in line and "--force" in line
    assert snapshot(old_opt) == before


def test_reproduce_refuses_an_earlier_report_unless_force(capsys, tmp_path):
    out = tmp_path / "rep"
    out.mkdir()
    (out / "report.md").write_text("# an earlier reproduction\n")
    rc, _, err = run(capsys, "reproduce", "--out", out, "--only", "table1")
    line = one_line(err)
    assert rc == 2 and "--force" in line and str(out) in line
    assert (out / "report.md").read_text() == "# an earlier reproduction\n"


def test_two_commands_share_a_folder_and_force_keeps_the_other(capsys, tmp_path, track200):
    out = tmp_path / "both"
    assert run(capsys, *sweep_args(track200, out))[0] == 0
    sweep = snapshot(out)
    assert run(capsys, *optimize_args(track200, out, "--maxiter", "2"))[0] == 0
    assert run(capsys, *optimize_args(track200, out, "--maxiter", "2", "--force"))[0] == 0
    assert {k: v for k, v in snapshot(out).items() if k in sweep} == sweep


@pytest.mark.parametrize("make,needle", [
    (lambda p: p.write_text("x"), "a file, not a folder"),
    (lambda p: p.symlink_to(p.parent / "gone"), "broken symbolic link"),
])
def test_out_that_is_not_a_folder(capsys, tmp_path, track200, make, needle):
    out = tmp_path / "o"
    make(out)
    rc, _, err = run(capsys, *sweep_args(track200, out))
    line = one_line(err)
    assert rc == 2 and needle in line and str(out) in line


@pytest.mark.parametrize("name", ["", "  "])
def test_an_empty_out_is_refused(capsys, tmp_path, track200, monkeypatch, name):
    monkeypatch.chdir(tmp_path)
    rc, _, err = run(capsys, *sweep_args(track200, name))
    assert rc == 2 and "--out: an empty name" in one_line(err) and os.listdir(tmp_path) == []


def test_out_inside_a_read_only_folder(capsys, tmp_path, track200):
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(stat.S_IRUSR | stat.S_IXUSR)
    where = ro
    if os.access(ro, os.W_OK):  # root: permission bits do not bind; sysfs refuses new folders
        if not (os.path.ismount("/sys") and os.path.isdir("/sys/kernel")):
            pytest.skip("no read-only folder available to this user")
        where = type(tmp_path)("/sys/kernel")
    try:
        rc, _, err = run(capsys, *sweep_args(track200, where / "railsusp-out"))
    finally:
        ro.chmod(stat.S_IRWXU)
    line = one_line(err)
    assert rc == 2 and str(where / "railsusp-out") in line and "cannot write" in line
    assert not (where / "railsusp-out").exists()


def test_out_symlinked_to_another_runs_folder_is_that_folder(capsys, old_opt, tmp_path, track200):
    link = tmp_path / "link"
    link.symlink_to(old_opt)
    before = snapshot(old_opt)
    rc, _, err = run(capsys, *optimize_args(track200, link))
    assert rc == 2 and "finished optimisation" in one_line(err)
    fd = hold(old_opt)
    try:
        rc, _, err = run(capsys, *optimize_args(track200, link, "--force"))
    finally:
        os.close(fd)
    assert rc == 2 and "another run" in one_line(err)
    assert snapshot(old_opt) == before


def test_resume_without_a_checkpoint(capsys, tmp_path, track200):
    rc, _, err = run(capsys, *optimize_args(track200, tmp_path / "empty", "--resume"))
    line = one_line(err)
    assert rc == 2 and "checkpoint.json" in line


@pytest.mark.parametrize("name,change", [
    ("x of the wrong length", lambda ck: ck.update(x=ck["x"] + [1.0])),
    ("x NaN", lambda ck: ck.update(x=[math.nan] * len(ck["x"]))),
    ("x a string", lambda ck: ck.update(x="abc")),
    ("x outside the bounds", lambda ck: ck.update(x=[v + 50.0 for v in ck["x"]])),
    ("a bogus history", lambda ck: ck.update(history=[{"iteration": "zero"}])),
    ("a history with NaN", lambda ck: ck["history"][0].update(objective=math.nan)),
])
def test_resume_refuses_a_corrupt_checkpoint_naming_it(capsys, old_opt, track200, name, change):
    path = old_opt / "checkpoint.json"
    ck = json.loads(path.read_text())
    change(ck)
    path.write_text(json.dumps(ck))
    rc, _, err = run(capsys, *optimize_args(track200, old_opt, "--resume"))
    line = one_line(err)
    assert rc == 2 and str(path) in line


@pytest.mark.parametrize("mode", [["--ensemble", "german-low:realisations=2:length=300"],
                                  ["--domain", "spectral"]])
def test_resume_of_a_run_without_checkpoints_is_refused(capsys, tmp_path, mode):
    rc, _, err = run(capsys, "optimize", *mode, "--out", tmp_path / "o", "--resume")
    line = one_line(err)
    assert rc == 2 and "--resume" in line and "not supported" in line


#: sitecustomize of the next test: SIGINT to the process itself once iteration 1 is checkpointed
SIGINT_AT_ITERATION_1 = r'''
import importlib.abc, importlib.util, os, signal, sys


class Hook(importlib.abc.MetaPathFinder):
    def find_spec(self, fullname, path=None, target=None):
        if fullname != "railsusp_jax.design._evaluator":
            return None
        sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            record = module.Recorder.record

            def recorded(self, *a, **k):
                e = record(self, *a, **k)
                if e["iteration"] == 1 and self.checkpoint is not None:
                    os.kill(os.getpid(), signal.SIGINT)
                return e
            module.Recorder.record = recorded

        spec.loader.exec_module = exec_module
        return spec


sys.meta_path.insert(0, Hook())
'''


def test_ctrl_c_in_a_forced_optimize_leaves_the_old_run(capsys, tmp_path, old_opt, track200):
    """A real SIGINT to ``railsusp optimize --force`` (the console script's handler ends the process at once):
    the old files stay byte for byte; the next run into the folder removes the killed run's staging folder."""
    site = tmp_path / "site"
    site.mkdir()
    (site / "sitecustomize.py").write_text(SIGINT_AT_ITERATION_1)
    before = snapshot(old_opt)
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH")) if p)}
    r = subprocess.run([sys.executable, "-m", "railsusp_jax.cli", *map(str, optimize_args(track200, old_opt,
                                                                                          "--force"))],
                       env=env, capture_output=True, text=True, timeout=300)
    assert r.returncode == 130, r.stderr[-2000:]
    after = snapshot(old_opt)
    assert {k: v for k, v in after.items() if not k.startswith(".railsusp-new-")} == before
    rc, _, err = run(capsys, *optimize_args(track200, old_opt))
    assert rc == 2 and "finished optimisation" in one_line(err)
    assert snapshot(old_opt) == before and sorted(n for n in os.listdir(old_opt) if n.startswith(".")) == [LOCK]


def test_a_failing_optimize_leaves_an_unfinished_checkpoint(capsys, tmp_path, track200):
    """One SLSQP iteration ends infeasible (exit 3): its checkpoint must not say finished."""
    out = tmp_path / "run"
    rc, _, err = run(capsys, *optimize_args(track200, out, "--maxiter", "1"))
    assert rc == 3 and "did not converge" in one_line(err)
    ck = json.loads((out / "checkpoint.json").read_text())
    assert ck["finished"] is False and len(ck["history"]) >= 2
