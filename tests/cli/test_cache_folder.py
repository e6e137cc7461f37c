"""The CLI's cache folder ($RAILSUSP_CACHE_DIR: JAX's compilation cache, native code, and exported programs):
made 0700, refused (exit 2, one line naming it and the fix) when it is not a folder, not the user's, or writable
by group or others; a planted file is never executed: refused with its folder, or reported and rebuilt
(docs/reliability.md, "The cache folder and the files written")."""

import os
import pickle
import stat
import warnings
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax import _programs
from railsusp_jax.cli import main
from railsusp_jax.cli._cache import enable_compilation_cache

CHEAP = ["track", "info", "section1"]  # every command checks the folder; this one computes next to nothing


@pytest.fixture
def caches(monkeypatch):
    """Put back what enable_compilation_cache changes (JAX's settings and the default program cache)."""
    keys = ("jax_compilation_cache_dir", "jax_persistent_cache_min_compile_time_secs",
            "jax_persistent_cache_min_entry_size_bytes")
    saved = {k: getattr(jax.config, k) for k in keys}
    default = getattr(_programs, "DEFAULT_CACHE", None)
    yield monkeypatch
    for k, v in saved.items():
        jax.config.update(k, v)
    if default is not None:
        _programs.set_default_cache(default)


def run(capsys, *args):
    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def one_line(err: str) -> str:
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert "Traceback" not in err and len(lines) == 1 and lines[0].startswith("railsusp: "), err
    return lines[0]


def _mode(p) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


# --- refused folders ----------------------------------------------------------------------------

@pytest.mark.parametrize("mode,who", [(0o777, "group and others"), (0o770, "group"), (0o703, "others"),
                                      (0o1777, "group and others")], ids=["0777", "0770", "0703", "sticky-1777"])
def test_a_folder_writable_by_others_is_refused(caches, capsys, tmp_path, mode, who):
    d = tmp_path / "shared"
    d.mkdir()
    os.chmod(d, mode)
    caches.setenv("RAILSUSP_CACHE_DIR", str(d))
    rc, out, err = run(capsys, *CHEAP)
    line = one_line(err)
    assert rc == 2 and out == ""
    assert f"cache folder {d} is writable by {who}" in line
    assert f"chmod 700 {d}" in line and "RAILSUSP_CACHE_DIR" in line and "off" in line
    assert _mode(d) == mode, "chmod-ed a folder the user made"
    assert not (d / "programs").exists()


def test_a_folder_owned_by_someone_else_is_refused(caches, capsys, tmp_path):
    d = tmp_path / "theirs"
    d.mkdir(mode=0o700)
    me = os.geteuid()
    caches.setattr(os, "geteuid", lambda: me + 1)  # the folder (ours) now belongs to "someone else"
    caches.setenv("RAILSUSP_CACHE_DIR", str(d))
    rc, _, err = run(capsys, *CHEAP)
    line = one_line(err)
    assert rc == 2 and f"cache folder {d} is owned by user id {me}, not by you (user id {me + 1})" in line
    assert "use a folder of your own" in line


def test_a_programs_folder_writable_by_others_is_refused(caches, capsys, tmp_path):
    d = tmp_path / "cache"
    (d / "programs").mkdir(parents=True)
    os.chmod(d, 0o700)
    os.chmod(d / "programs", 0o777)
    caches.setenv("RAILSUSP_CACHE_DIR", str(d))
    rc, _, err = run(capsys, *CHEAP)
    assert rc == 2 and f"programs folder {d / 'programs'} is writable by group and others" in one_line(err)


@pytest.mark.parametrize("kind", ["file", "symlink-to-shared"])
def test_a_cache_path_that_is_no_private_folder_is_refused(caches, capsys, tmp_path, kind):
    d = tmp_path / "cache"
    if kind == "file":
        d.write_text("not a folder\n")
        why = "is not a folder; refused, since compiled code is loaded from it (files planted there would run as " \
              "you): move it away, or use another folder"
    else:
        shared = tmp_path / "shared"
        shared.mkdir()
        os.chmod(shared, 0o777)
        d.symlink_to(shared)
        why = "is writable by group and others"  # the folder the link names is checked
    caches.setenv("RAILSUSP_CACHE_DIR", str(d))
    rc, _, err = run(capsys, *CHEAP)
    assert rc == 2 and f"cache folder {d} {why}" in one_line(err)


# --- created folders ----------------------------------------------------------------------------

@pytest.mark.parametrize("umask", [0o022, 0o000, 0o077])
def test_the_default_folder_is_created_0700_whatever_the_umask(caches, capsys, tmp_path, umask):
    caches.setenv("HOME", str(tmp_path))
    caches.delenv("RAILSUSP_CACHE_DIR", raising=False)
    old = os.umask(umask)
    try:
        rc, _, err = run(capsys, *CHEAP)
    finally:
        os.umask(old)
    assert rc == 0, err
    d = tmp_path / ".cache" / "railsusp_jax" / "jax"
    assert _mode(d) == 0o700 and _mode(d / "programs") == 0o700
    assert jax.config.jax_compilation_cache_dir == str(d)


@pytest.mark.parametrize("value", ["", "rel/cache", "~/tilde"])
def test_empty_relative_and_tilde_values(caches, capsys, tmp_path, value):
    caches.setenv("HOME", str(tmp_path / "home"))
    caches.chdir(tmp_path)
    caches.setenv("RAILSUSP_CACHE_DIR", value)
    rc, _, err = run(capsys, *CHEAP)
    assert rc == 0, err
    want = {"": tmp_path / "home" / ".cache" / "railsusp_jax" / "jax", "rel/cache": tmp_path / "rel" / "cache",
            "~/tilde": tmp_path / "home" / "tilde"}[value]
    assert jax.config.jax_compilation_cache_dir == str(want) and _mode(want) == 0o700
    assert [p.name for p in tmp_path.iterdir()] == [want.relative_to(tmp_path).parts[0]]  # nothing else made


@pytest.mark.parametrize("value", ["off", "OFF", " Off "])
def test_off_in_any_case_disables_the_caches(caches, tmp_path, value):
    caches.chdir(tmp_path)
    caches.setenv("RAILSUSP_CACHE_DIR", value)
    before = getattr(_programs, "DEFAULT_CACHE", None)
    assert enable_compilation_cache() is None
    assert getattr(_programs, "DEFAULT_CACHE", None) is before and list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kind", ["under-a-file", "dangling-symlink", "no-home"])
def test_a_folder_that_cannot_be_made_warns_and_runs_without_the_cache(caches, capsys, tmp_path, kind):
    if kind == "under-a-file":
        (tmp_path / "file").write_text("x\n")
        caches.setenv("RAILSUSP_CACHE_DIR", str(tmp_path / "file" / "cache"))
    elif kind == "dangling-symlink":
        (tmp_path / "link").symlink_to(tmp_path / "nowhere")
        caches.setenv("RAILSUSP_CACHE_DIR", str(tmp_path / "link"))
    else:
        caches.delenv("RAILSUSP_CACHE_DIR", raising=False)

        def no_home(cls=None):
            raise RuntimeError("Could not determine home directory.")
        caches.setattr(Path, "home", classmethod(no_home))
    before = getattr(_programs, "DEFAULT_CACHE", None)
    rc, out, err = run(capsys, *CHEAP)
    assert rc == 0 and "section1" in out
    line = one_line(err)
    assert line.startswith("railsusp: warning: ") and "running without the compilation cache" in line
    assert getattr(_programs, "DEFAULT_CACHE", None) is before


# --- planted files ------------------------------------------------------------------------------

class _Plant:
    """What an attacker's pickle does when it is loaded: here, create a marker file."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (open, (self.marker, "w"))


def _double(x):
    return x * 2.0


def _cached_program(d):
    """Export a small program into the cache folder ``d`` (as the CLI enables it); its file."""
    assert enable_compilation_cache() == str(d)
    np.testing.assert_array_equal(_programs.Program("h25-plant", _double)(jnp.arange(3.0)), [0.0, 2.0, 4.0])
    (path,) = (d / "programs").glob("h25-plant-*.jaxexport")
    return path


def test_planted_file_in_a_shared_folder_is_never_loaded(caches, tmp_path):
    """The issue's reproduction: a file planted in a world-writable cache folder ran code (at 32e2feb)."""
    d, marker = tmp_path / "cache", tmp_path / "PWNED"
    caches.setenv("RAILSUSP_CACHE_DIR", str(d))
    path = _cached_program(d)
    os.chmod(d, 0o777)  # the folder is shared; someone plants a file with the right name
    path.write_bytes(pickle.dumps(_Plant(marker)))
    refusals = []
    for step in (enable_compilation_cache,  # the CLI's check, then the library's own (a fresh process's program)
                 lambda: _programs.Program("h25-plant", _double)(jnp.arange(3.0))):
        try:
            step()
        except ValueError as e:
            refusals.append(str(e))
    assert not marker.exists(), "the planted file ran"
    assert len(refusals) == 2 and all(f"cache folder {d} is writable by group and others" in r for r in refusals)


def test_planted_file_in_a_private_folder_is_reported_rebuilt_and_never_executed(caches, tmp_path):
    d, marker = tmp_path / "cache", tmp_path / "PWNED"
    caches.setenv("RAILSUSP_CACHE_DIR", str(d))
    path = _cached_program(d)
    path.write_bytes(pickle.dumps(_Plant(marker)))
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = _programs.Program("h25-plant", _double)(jnp.arange(3.0))
    assert not marker.exists(), "the planted file ran"
    assert [(w.category, str(w.message)) for w in caught if str(path) in str(w.message)] == \
        [(RuntimeWarning, f"{path}: not a railsusp_jax program file (bad magic line); rebuilt")]
    np.testing.assert_array_equal(out, [0.0, 2.0, 4.0])
    assert path.read_bytes().startswith(b"railsusp_jax program v1\n")  # rebuilt
