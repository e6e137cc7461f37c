"""Atomic file output: write to a temp file in the target folder, then rename. The file gets the
mode ``open()`` would give it (0o666 less the umask), not the temp file's 0600."""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import threading
import tomllib
from pathlib import Path
from typing import Callable


def _umask() -> int:
    """The process's umask, read without changing it where Linux says it (/proc/self/status), else
    by setting and restoring it."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    old = os.umask(0o077)
    os.umask(old)
    return old


class _Interrupts:
    """Signals against files being replaced. The library leaves Python's default alone (a
    KeyboardInterrupt inside :func:`atomic_write` removes its temp file). The ``railsusp`` command
    (railsusp_jax.cli._entry) sets ``stop`` and passes every SIGINT, SIGTERM and SIGHUP to
    :meth:`deliver`: outside :func:`uninterrupted` sections ``stop(signum)`` ends the process at once;
    inside, the signal is held and ``stop`` is called when the outermost section ends."""

    def __init__(self):
        self.lock = threading.RLock()  # re-entrant: the main thread's signal handler takes it too
        self.depth = 0  #: open uninterrupted() sections
        self.held = None  #: the first signal that arrived inside one
        self.stop = None  #: what ends the process (None: the library, nothing is held)
        self.cleanups = []  #: called by ``stop`` before it ends the process (cleanup_on_interrupt)

    def deliver(self, signum: int) -> None:
        with self.lock:
            if self.stop is None:
                return
            if self.depth:
                self.held = self.held or signum
                return
            self.stop(signum)


INTERRUPTS = _Interrupts()


@contextlib.contextmanager
def uninterrupted():
    """A section that the command line's signal handling does not cut short (a file's write and
    rename): a signal arriving inside ends the process when the outermost section ends."""
    with INTERRUPTS.lock:
        INTERRUPTS.depth += 1
    try:
        yield
    finally:
        with INTERRUPTS.lock:
            INTERRUPTS.depth -= 1
            if not INTERRUPTS.depth and INTERRUPTS.held and INTERRUPTS.stop is not None:
                INTERRUPTS.stop(INTERRUPTS.held)


@contextlib.contextmanager
def cleanup_on_interrupt(fn: Callable[[], None]):
    """Within the block, a command ended by a signal calls ``fn()`` first (e.g. removes a staging folder)."""
    with INTERRUPTS.lock:
        INTERRUPTS.cleanups.append(fn)
    try:
        yield
    finally:
        with INTERRUPTS.lock:
            INTERRUPTS.cleanups.remove(fn)


def atomic_write(path, write: Callable[[str], None], suffix: str = ".tmp") -> Path:
    """Call ``write(tmp_path)``, then rename onto ``path``; nothing half-written is left behind, and
    the command line's Ctrl-C waits for the rename (:func:`uninterrupted`)."""
    with uninterrupted():  # from before the temp file exists until it is renamed or removed
        return _replace(path, write, suffix)


def _replace(path, write: Callable[[str], None], suffix: str) -> Path:
    path = Path(path)
    if path.is_dir():
        raise IsADirectoryError(21, "is a directory (give a file name)", str(path))
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    except OSError as e:
        raise type(e)(e.errno, f"cannot write {path.name} here ({e.strerror})", str(path.parent)) from None
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp made it 0600: the mode open() would have given
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path, text: str) -> Path:
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text))


def save_json(path, obj) -> Path:
    return atomic_write_text(path, json.dumps(obj, indent=2) + "\n")


def read_toml(path, what: str) -> dict:
    """The TOML document of ``path``; a ValueError naming the file (``what``: "route file", ...) where it cannot
    be read or is not TOML."""
    path = Path(path)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise ValueError(f"{path}: cannot read the {what} ({e})") from None
    except tomllib.TOMLDecodeError as e:
        raise ValueError(f"{path}: not TOML ({e})") from None
