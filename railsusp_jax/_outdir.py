"""Output folders: one run at a time, and a forced run replaces an earlier one only when it finishes.

A run that writes a folder holds an exclusive ``fcntl.flock`` on ``OUT/.railsusp.lock`` for its whole
duration; the kernel releases it when the process ends in any way (SIGKILL and ``os._exit`` included),
so a lock file left behind never blocks. A second run into a folder that is in use is refused at once.

A folder holding an earlier run's files (``entries``) is refused unless ``force`` (start over) or
``resume`` (continue in place: the checkpoint is the transaction there). A forced run is built in a
hidden staging folder inside OUT (``.railsusp-new-*``) and moved into place only when it succeeds; an
interrupted or failing forced run leaves OUT exactly as it was. The move is journaled: the complete
staging folder is renamed ``.railsusp-commit-*`` (with a manifest of what it replaces), the old entries
go to ``.railsusp-old-*``, the new ones into OUT, then the old ones are deleted. Entries that are not
the run's (other commands' files, the user's) are never touched. The next run into the folder finishes
a move that was cut short and deletes what a killed run left (staging folders, old entries).
Replacing renames entries: a symbolic link among them is replaced, never followed.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import fnmatch
import functools
import inspect
import json
import os
import secrets
import shutil
from pathlib import Path

LOCK_NAME = ".railsusp.lock"
_NEW, _COMMIT, _OLD = ".railsusp-new-", ".railsusp-commit-", ".railsusp-old-"
_MANIFEST = ".railsusp-manifest.json"


def _exists(p: Path) -> bool:
    return p.exists() or p.is_symlink()


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    elif _exists(p):
        p.unlink()


def earlier_entries(out, entries) -> list[str]:
    """The names in ``out`` that belong to a run with these ``entries`` (names or glob patterns)."""
    out = Path(out)
    if not out.is_dir():
        return []
    return sorted(n for n in os.listdir(out) if not n.startswith(".railsusp")
                  and any(fnmatch.fnmatchcase(n, e) for e in entries))


def _folder(out) -> Path:
    if not str(out).strip():
        raise ValueError("out: an empty name; give a folder")
    return Path(out)


def _check_target(out: Path, *, what: str, force: bool, resume: bool, unfinished) -> None:
    """What can be refused before the folder is touched."""
    if resume and force:
        raise ValueError("resume: cannot be combined with force=True (resume continues the run in the folder, "
                         "force starts it over)")
    if resume and unfinished is None:
        raise ValueError(f"resume: a {what} has no checkpoint to continue")
    if _exists(out) and not out.is_dir():
        raise ValueError(f"out: {out} is " + ("a broken symbolic link" if not out.exists() else "a file, not a folder"))
    if resume and not out.exists():
        raise ValueError(f"resume: no checkpoint at {out / unfinished}")


def check_folder(out, *, entries, what: str, force: bool = False, resume: bool = False, finished=None,
                 unfinished=None) -> list[str]:
    """The earlier run's entries in ``out`` (to be replaced), or a ValueError: ``out`` holding an earlier
    run is refused unless ``force`` or (where the run has a checkpoint, ``unfinished``) ``resume``."""
    out = _folder(out)
    _check_target(out, what=what, force=force, resume=resume, unfinished=unfinished)
    present = earlier_entries(out, entries)
    if resume and unfinished not in present:
        raise ValueError(f"resume: no checkpoint at {out / unfinished}")
    if not present or force or resume:
        return present
    if finished in present:
        cont = ", resume=True continues it" if unfinished is not None else ""
        raise ValueError(f"out: {out} holds a finished {what} ({finished}); force=True overwrites it{cont}")
    if unfinished in present:
        raise ValueError(f"out: {out} holds an unfinished {what} ({unfinished}); resume=True continues it, "
                         "force=True starts over")
    raise ValueError(f"out: {out} holds files of an earlier {what} ({', '.join(present)}); force=True replaces them")


@contextlib.contextmanager
def folder_lock(out):
    """Hold the exclusive lock of folder ``out`` (created if missing); a ValueError if another run holds it."""
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
        fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o666)
    except OSError as e:
        raise type(e)(e.errno, f"cannot write the output folder here ({e.strerror})", str(out)) from None
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as e:
            if e.errno not in (errno.EWOULDBLOCK, errno.EACCES):
                raise
            holder = os.pread(fd, 32, 0).decode(errors="replace").strip()
            who = f"another run (process {holder})" if holder.isdigit() else "another run"
            raise ValueError(f"out: {out} is in use: {who} holds {out / LOCK_NAME}; wait for it to finish or "
                             "choose another folder") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield out
    finally:
        os.close(fd)  # releases the lock


def _roll_forward(out: Path, commit: Path) -> None:
    """Finish the move of a complete run (``commit``) into ``out``; safe to repeat after any interruption."""
    manifest = json.loads((commit / _MANIFEST).read_text())
    old = out / (_OLD + commit.name[len(_COMMIT):])
    old.mkdir(exist_ok=True)
    for name in manifest["remove"]:
        if _exists(out / name):
            os.rename(out / name, old / name)
    for name in manifest["new"]:
        if not _exists(commit / name):
            continue  # moved before an interruption
        if _exists(out / name):
            _remove(old / name)
            os.rename(out / name, old / name)
        os.rename(commit / name, out / name)
    shutil.rmtree(old)
    (commit / _MANIFEST).unlink()
    commit.rmdir()


def recover(out) -> None:
    """Finish the moves that were cut short and delete what killed runs left in ``out`` (hold its lock)."""
    out = Path(out)
    for name in sorted(os.listdir(out)):
        if name.startswith(_COMMIT) and (out / name / _MANIFEST).exists():
            _roll_forward(out, out / name)
    for name in sorted(os.listdir(out)):
        if name.startswith((_NEW, _OLD, _COMMIT)):
            _remove(out / name)


def _commit(out: Path, staging: Path, present: list[str]) -> None:
    commit = out / (_COMMIT + staging.name[len(_NEW):])
    try:
        new = sorted(n for n in os.listdir(staging) if n != _MANIFEST)
        (staging / _MANIFEST).write_text(json.dumps({"new": new, "remove": [n for n in present if n not in new]}))
        os.rename(staging, commit)
    except OSError as e:
        shutil.rmtree(staging, ignore_errors=True)
        raise type(e)(e.errno, f"the finished run could not be moved into place ({e.strerror}); the earlier run "
                      "is left as it was", str(out)) from None
    try:
        try:
            _roll_forward(out, commit)
        except KeyboardInterrupt:  # the run is complete: finish the move (it can be repeated), then stop
            _roll_forward(out, commit)
            raise
    except OSError as e:
        raise type(e)(e.errno, f"the finished run could not be moved into place ({e.strerror}); the next run "
                      "into this folder completes the move", str(out)) from None


@contextlib.contextmanager
def output_folder(out, *, entries, what: str, force: bool = False, resume: bool = False, finished=None,
                  unfinished=None, stage: bool = True):
    """The folder a run writes into, locked for the run (None when ``out`` is None).

    ``entries``: the names (or glob patterns) of the files the run writes; ``finished``/``unfinished``: the
    entry marking a finished run / a checkpoint (``resume`` continues it, in place). Without ``force``, a
    folder holding any of ``entries`` is refused. With ``force`` the run writes into a staging folder that
    replaces the earlier entries when the block ends without an exception, and is deleted otherwise
    (``stage=False``: in place, for runs whose parts are written by several processes)."""
    if out is None:
        if resume:
            raise ValueError("resume: needs out (the folder holding checkpoint.json)")
        yield None
        return
    out = _folder(out)
    _check_target(out, what=what, force=force, resume=resume, unfinished=unfinished)
    with folder_lock(out):
        recover(out)  # first: what a killed run left decides what the folder holds
        present = check_folder(out, entries=entries, what=what, force=force, resume=resume, finished=finished,
                               unfinished=unfinished)
        if not (force and stage):
            yield out
            return
        staging = out / f"{_NEW}{os.getpid()}-{secrets.token_hex(4)}"
        staging.mkdir()
        try:
            yield staging
        except BaseException:
            shutil.rmtree(staging, ignore_errors=True)
            raise
        _commit(out, staging, present)


def writes_folder(*, entries, what: str, finished=None, unfinished=None):
    """Decorator of a study with parameters ``out`` and ``force`` (and ``resume``): the study runs inside
    :func:`output_folder` and writes into the folder it is given (``out`` or the staging folder)."""
    def decorate(fn):
        sig = inspect.signature(fn)

        @functools.wraps(fn)
        def run(*args, **kwargs):
            bound = sig.bind(*args, **kwargs)
            bound.apply_defaults()
            a = bound.arguments
            with output_folder(a["out"], entries=entries, what=what, force=a.get("force", False),
                               resume=a.get("resume", False), finished=finished, unfinished=unfinished) as where:
                a["out"] = where
                return fn(*bound.args, **bound.kwargs)

        return run

    return decorate
