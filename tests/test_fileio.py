"""Outputs honour the umask (railsusp_jax._fileio.atomic_write): a file gets 0o666 less the umask, as open()
would give it, not a forced 0644 (docs/reliability.md, "The cache folder and the files written")."""

import os
import stat

import numpy as np
import pytest

from railsusp_jax import _fileio
from railsusp_jax.cli import main
from railsusp_jax.track import make_track, write_track

UMASKS = [(0o077, 0o600), (0o022, 0o644), (0o002, 0o664), (0o027, 0o640)]


def _mode(p) -> int:
    return stat.S_IMODE(os.stat(p).st_mode)


def _with_umask(umask, fn):
    old = os.umask(umask)
    try:
        return fn()
    finally:
        os.umask(old)


@pytest.mark.parametrize("umask,mode", UMASKS, ids=[f"{u:04o}" for u, _ in UMASKS])
def test_atomic_write_honours_the_umask(tmp_path, umask, mode):
    text, js = tmp_path / "out.txt", tmp_path / "out.json"
    _with_umask(umask, lambda: (_fileio.atomic_write_text(text, "x\n"), _fileio.save_json(js, {"a": 1})))
    assert (_mode(text), _mode(js)) == (mode, mode)
    assert text.read_text() == "x\n" and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


@pytest.mark.parametrize("umask,mode", UMASKS[:2], ids=[f"{u:04o}" for u, _ in UMASKS[:2]])
def test_track_files_honour_the_umask(tmp_path, umask, mode):
    t = make_track(np.arange(0.0, 100.0, 0.25), 1e-3 * np.sin(np.arange(400) / 10.0), name="t")
    _with_umask(umask, lambda: write_track(tmp_path / "lib.csv", t))
    rc = _with_umask(umask, lambda: main(["track", "synth", "--length", "200", "--out", str(tmp_path / "cli.csv")]))
    assert rc == 0
    assert (_mode(tmp_path / "lib.csv"), _mode(tmp_path / "cli.csv")) == (mode, mode)


def test_the_umask_is_read_without_proc_too(monkeypatch):
    def no_proc(*a, **k):
        raise OSError(2, "No such file or directory")
    monkeypatch.setattr(_fileio, "open", no_proc, raising=False)  # shadows the builtin inside _fileio only
    assert _with_umask(0o027, lambda: (_fileio._umask(), _fileio._umask())) == (0o027, 0o027)
