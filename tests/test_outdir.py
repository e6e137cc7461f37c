"""Output folders (railsusp_jax._outdir): one run at a time (a lock the kernel releases), and a forced run
replaces an earlier one only when it succeeds - interrupted, failing or out of disk space it leaves the
old files byte for byte; a killed run's leftovers are cleaned up (or its finished move completed) by the
next run. Deterministic: the test holds the lock itself; interrupts are raised by a callback at a fixed
iteration."""

import errno
import fcntl
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

import railsusp_jax as rs
from railsusp_jax import _outdir
from railsusp_jax._outdir import LOCK_NAME, output_folder
from railsusp_jax.design import SLSQP, AugmentedLagrangian, CoDesignProblem, IdealActuator, OptimizationError, Store
from railsusp_jax.studies import _codesign, _design_map, _ensemble, _reproduce, run_codesign


def snapshot(folder: Path) -> dict:
    """Every entry under ``folder`` but the lock file: bytes of files, targets of links."""
    out = {}
    for p in sorted(folder.rglob("*")):
        rel = str(p.relative_to(folder))
        if p.name == LOCK_NAME:
            continue
        out[rel] = ("link", os.readlink(p)) if p.is_symlink() else (p.read_bytes() if p.is_file() else "dir")
    return out


@pytest.fixture(scope="module")
def problem():
    """The problem of tests/cli/test_bad_inputs.py (its compiled programs are shared through the cache)."""
    t = rs.bundled_track("section1").crop(0.0, 200.0)
    return CoDesignProblem((t,), rs.VehicleParams(), "rho4", actuator=IdealActuator(eta=0.35), store=Store(mu=0.0))


@pytest.fixture(scope="module")
def finished_run(problem, tmp_path_factory):
    """A finished optimisation folder (copied by each test that changes it)."""
    out = tmp_path_factory.mktemp("finished") / "run"
    run_codesign(problem, SLSQP(maxiter=3, strict=False), validate=[], out=out)
    return out


@pytest.fixture
def old_run(finished_run, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(finished_run, out, symlinks=True)
    return out


def hold(folder: Path):
    """Take the folder's lock as another run would (the caller closes the descriptor)."""
    folder.mkdir(parents=True, exist_ok=True)
    fd = os.open(folder / LOCK_NAME, os.O_RDWR | os.O_CREAT)
    fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    return fd


def _ran(*a, **k):
    raise AssertionError("the study ran in a folder another run holds")


@pytest.mark.parametrize("study", ["codesign", "design_map", "ensemble", "spectral", "reproduce"])
def test_a_folder_in_use_is_refused_at_once(problem, tmp_path, monkeypatch, study):
    out = tmp_path / "busy"
    fd = hold(out)
    try:
        for mod in (_codesign, _design_map, _ensemble):
            monkeypatch.setattr(mod, "optimize", _ran)
        monkeypatch.setattr(_reproduce, "load_experiment", _ran)
        call = {"codesign": lambda: run_codesign(problem, validate=[], out=out),
                "design_map": lambda: _design_map.run_design_map(problem, [0.35], [0.0, 0.1], out=out),
                "ensemble": lambda: _ensemble.run_ensemble(_ensemble.TrackClass(realisations=2, length_m=300.0),
                                                           validation=1, out=out),
                "spectral": lambda: _ensemble.run_spectral_design(rs.design.SpectralProblem(), out=out),
                "reproduce": lambda: _reproduce.main(out=str(out), only=["table1"])}[study]
        with pytest.raises(ValueError, match=r"in use.*another run") as e:
            call()
        assert str(out) in str(e.value)
    finally:
        os.close(fd)
    assert sorted(os.listdir(out)) == [LOCK_NAME]


def test_the_lock_is_held_for_the_whole_run(problem, tmp_path):
    out = tmp_path / "run"
    seen = []

    def try_lock(entry):
        fd = os.open(out / LOCK_NAME, os.O_RDWR)
        try:
            with pytest.raises(BlockingIOError):
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        finally:
            os.close(fd)
        seen.append(entry["iteration"])

    run_codesign(problem, SLSQP(maxiter=3, strict=False), validate=[], out=out, callbacks=[try_lock])
    assert seen and (out / "optimize.json").exists()
    fd = hold(out)  # released at the end
    os.close(fd)


@pytest.mark.parametrize("failure", [KeyboardInterrupt, OptimizationError, RuntimeError])
def test_an_interrupted_or_failing_forced_run_leaves_the_old_run(problem, old_run, failure):
    before = snapshot(old_run)
    assert json.loads((old_run / "checkpoint.json").read_text())["finished"]

    def fail_at_2(entry):
        if entry["iteration"] == 2:
            raise failure("at iteration 2")

    with pytest.raises(failure):
        run_codesign(problem, SLSQP(maxiter=5, strict=False), validate=[], out=old_run, force=True,
                     callbacks=[fail_at_2])
    assert snapshot(old_run) == before  # optimize.json, history.csv, the figure and the old checkpoint; no staging


def test_a_forced_run_out_of_disk_space_leaves_the_old_run(problem, old_run, monkeypatch):
    before = snapshot(old_run)

    def full(res, path):
        raise OSError(errno.ENOSPC, "No space left on device", str(path))
    monkeypatch.setattr(_codesign, "plot_convergence", full)  # optimize.json and history.csv already staged
    with pytest.raises(OSError, match="No space"):
        run_codesign(problem, SLSQP(maxiter=3, strict=False), validate=[], out=old_run, force=True)
    assert snapshot(old_run) == before


def test_a_forced_run_replaces_the_set_and_keeps_other_files(problem, old_run, tmp_path):
    elsewhere = tmp_path / "target.json"
    elsewhere.write_text("not to be touched\n")
    (old_run / "optimize.json").unlink()
    (old_run / "optimize.json").symlink_to(elsewhere)  # replaced, never followed
    (old_run / "notes.txt").write_text("mine\n")  # not the run's: kept
    (old_run / "sweep.json").write_text("{}\n")  # another command's file: kept
    old_ck = (old_run / "checkpoint.json").read_bytes()
    res = run_codesign(problem, SLSQP(maxiter=2, strict=False), validate=[], out=old_run, force=True)
    assert elsewhere.read_text() == "not to be touched\n"
    assert not (old_run / "optimize.json").is_symlink()
    assert json.loads((old_run / "optimize.json").read_text())["x"] == res["x"]
    assert (old_run / "checkpoint.json").read_bytes() != old_ck
    assert (old_run / "notes.txt").read_text() == "mine\n" and (old_run / "sweep.json").exists()
    assert sorted(n for n in os.listdir(old_run) if n.startswith(".")) == [LOCK_NAME]


def test_a_refused_folder_is_untouched(problem, old_run):
    before = snapshot(old_run)
    with pytest.raises(ValueError, match="finished optimisation"):
        run_codesign(problem, validate=[], out=old_run)
    with pytest.raises(ValueError, match="resume: cannot be combined with force"):
        run_codesign(problem, validate=[], out=old_run, force=True, resume=True)
    assert snapshot(old_run) == before


def _fails_unfinished(problem, solver, out):
    with pytest.raises(OptimizationError):
        run_codesign(problem, solver, validate=[], out=out)
    ck = json.loads((out / "checkpoint.json").read_text())
    assert ck["finished"] is False and len(ck["history"]) >= 1


def test_a_failed_run_is_never_marked_finished(problem, tmp_path):
    """A solve that ends stalled under ``strict`` (or infeasible) raises after recording its last iterate:
    that checkpoint is unfinished."""
    _fails_unfinished(problem, SLSQP(maxiter=1, strict=True), tmp_path)


@pytest.mark.slow  # compiles the augmented Lagrangian's outer iteration (about a minute on 2 cores)
def test_a_failed_augmented_lagrangian_run_is_never_marked_finished(problem, tmp_path):
    _fails_unfinished(problem, AugmentedLagrangian(outer=1, inner=1), tmp_path)


def test_a_lock_left_by_a_killed_process_does_not_block(problem, tmp_path):
    out = tmp_path / "run"
    code = ("import fcntl, os, signal, sys; os.makedirs(sys.argv[1], exist_ok=True); "
            "fd = os.open(os.path.join(sys.argv[1], '.railsusp.lock'), os.O_RDWR | os.O_CREAT); "
            "fcntl.flock(fd, fcntl.LOCK_EX); os.kill(os.getpid(), signal.SIGKILL)")
    assert subprocess.run([sys.executable, "-c", code, str(out)]).returncode == -9
    assert (out / LOCK_NAME).exists()
    run_codesign(problem, SLSQP(maxiter=2, strict=False), validate=[], out=out)
    assert (out / "optimize.json").exists()


# the transaction itself, without an optimisation

FILES = ("a.json", "b.csv", "fig.png")


def write_set(folder: Path, tag: str, names=FILES):
    for n in names:
        (folder / n).write_text(f"{tag} {n}\n")


def test_leftovers_of_a_killed_forced_run_are_removed(tmp_path):
    out = tmp_path / "o"
    out.mkdir()
    write_set(out, "old")
    junk = out / ".railsusp-new-123-abcd"
    junk.mkdir()
    (junk / "a.json").write_text("half\n")
    (out / ".railsusp-old-77-ffff").mkdir()
    with output_folder(out, entries=FILES, what="test run", force=True) as where:
        write_set(where, "new")
    assert sorted(os.listdir(out)) == sorted([LOCK_NAME, *FILES])
    assert (out / "a.json").read_text() == "new a.json\n"


def killed_move(out: Path, monkeypatch, cut: int) -> list:
    """A forced run of a two-file set over the old three-file set whose process dies at the ``cut``-th
    rename of its move (0: before the complete run is marked committed; 6 renames in all); the renames done."""
    real, calls = os.rename, []

    def dying(a, b):
        if len(calls) == cut:
            raise SystemExit("killed")
        calls.append(Path(b).name)
        real(a, b)
    monkeypatch.setattr(_outdir.os, "rename", dying)
    try:
        with output_folder(out, entries=FILES, what="test run", force=True) as where:
            write_set(where, "new", FILES[:2])  # the new run has no figure: the old one goes too
    except SystemExit:
        pass
    monkeypatch.setattr(_outdir.os, "rename", real)
    return calls


@pytest.mark.parametrize("cut", range(7))
def test_recovery_completes_a_committed_move_or_drops_an_uncommitted_one(tmp_path, monkeypatch, cut):
    out = tmp_path / "o"
    out.mkdir()
    write_set(out, "old")
    (out / "notes.txt").write_text("mine\n")
    assert len(killed_move(out, monkeypatch, cut)) == min(cut, 6)
    _outdir.recover(out)
    tags = {n: (out / n).read_text().split()[0] for n in FILES if (out / n).exists()}
    assert tags == ({n: "old" for n in FILES} if cut == 0 else {n: "new" for n in FILES[:2]})
    assert (out / "notes.txt").read_text() == "mine\n"
    assert sorted(n for n in os.listdir(out) if n.startswith(".")) == [LOCK_NAME]


@pytest.mark.parametrize("cut", [0, 3])
def test_the_next_run_recovers_first(tmp_path, monkeypatch, cut):
    """The next run (here not forced) sees the recovered folder: the old set or the committed new one."""
    out = tmp_path / "o"
    out.mkdir()
    write_set(out, "old")
    killed_move(out, monkeypatch, cut)
    with pytest.raises(ValueError, match=r"holds a finished test run \(a.json\)"):
        with output_folder(out, entries=FILES, what="test run", finished="a.json"):
            pass
    assert (out / "a.json").read_text().split()[0] == ("old" if cut == 0 else "new")
    assert sorted(n for n in os.listdir(out) if n.startswith(".")) == [LOCK_NAME]


@pytest.mark.parametrize("make,needle", [
    (lambda p: p.write_text("x"), "a file, not a folder"),
    (lambda p: p.symlink_to(p.parent / "nowhere"), "broken symbolic link"),
])
def test_out_that_is_not_a_folder(tmp_path, make, needle):
    out = tmp_path / "o"
    make(out)
    with pytest.raises(ValueError, match=needle):
        with output_folder(out, entries=FILES, what="test run"):
            pass


def test_out_symlinked_to_a_busy_folder_is_refused(tmp_path):
    real = tmp_path / "real"
    fd = hold(real)
    link = tmp_path / "link"
    link.symlink_to(real)
    try:
        with pytest.raises(ValueError, match="in use"):
            with output_folder(link, entries=FILES, what="test run"):
                pass
    finally:
        os.close(fd)


def test_a_planted_lock_link_is_not_followed(tmp_path):
    """OUT/.railsusp.lock planted as a link to another file: refused, and the file is not truncated."""
    out = tmp_path / "o"
    out.mkdir()
    victim = tmp_path / "victim.txt"
    victim.write_text("precious\n")
    (out / LOCK_NAME).symlink_to(victim)
    with pytest.raises(OSError, match="cannot write the output folder"):
        with output_folder(out, entries=FILES, what="test run"):
            pass
    assert victim.read_text() == "precious\n"
