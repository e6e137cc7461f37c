"""The ``railsusp`` command as a process: the console script and ``python -m railsusp_jax.cli`` call
:func:`main`, which takes over SIGINT, SIGTERM and SIGHUP before JAX is imported, runs the command
(:func:`railsusp_jax.cli.main`) and ends the process.

A signal ends the command at once with one line on stderr (``railsusp: interrupted ...``) and exit
status 128 + its number (130 for Ctrl-C, 143 for SIGTERM, 129 for SIGHUP), whatever the process is
doing: importing, compiling, running, writing. Two paths deliver it to
``railsusp_jax._fileio.INTERRUPTS``: the Python handler in the main thread and a thread woken by
:func:`signal.set_wakeup_fd` (the main thread may be inside XLA for seconds; a KeyboardInterrupt
there could be swallowed by a callback such as JAX's gc hook). While a file is being written and
renamed (``railsusp_jax._fileio.uninterrupted``; JAX's compilation-cache writes too) the signal is
held until the rename is done. The process ends by ``os._exit`` after flushing stdout and stderr:
every output is written by rename, every lock is an ``flock`` that the kernel releases, and
interpreter and XLA teardown have nothing to save. A signal the parent set to be ignored (``nohup``,
a background job) stays ignored. The library keeps Python's default (KeyboardInterrupt); this
module only acts when :func:`main` is called.

This module imports nothing but the standard library's signal plumbing: the signals are taken
before anything else (``railsusp_jax._fileio``, the command modules, JAX) is loaded."""

from __future__ import annotations

import functools
import importlib
import os
import signal
import sys
import threading

SIGNALS = tuple(getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n))
FLUSH_WAIT_S = 2.0  #: the longest wait for stdout to take what is buffered (a reader that stopped reading)
_FILEIO = "railsusp_jax._fileio"  # loaded by main() once the signals are taken
_debug = False
_STOPPING = threading.Lock()


def _interrupts():
    """``railsusp_jax._fileio.INTERRUPTS``, or None before main() has loaded it (no file is open then)."""
    module = sys.modules.get(_FILEIO)
    return getattr(module, "INTERRUPTS", None)


def _flush() -> None:
    """Flush stdout and stderr, in a helper thread given :data:`FLUSH_WAIT_S`: a write blocked on a full
    pipe holds the stream's lock."""
    def run():
        for f in (sys.stdout, sys.stderr):
            try:
                f.flush()
            except (OSError, ValueError, RuntimeError):  # a closed pipe or stream; a re-entrant write
                pass

    t = threading.Thread(target=run, name="railsusp-flush", daemon=True)
    t.start()
    t.join(FLUSH_WAIT_S)


def _say(text: str) -> None:
    try:
        os.write(2, f"railsusp: {text}\n".encode(errors="replace"))
    except OSError:  # no stderr (a closed terminal after SIGHUP)
        pass


def _stop(signum: int) -> None:
    """End the process for ``signum`` (called with INTERRUPTS.lock held: no file is being replaced). The
    first call goes on, any other returns (the handler and the watcher thread may both get a signal)."""
    if not _STOPPING.acquire(blocking=False):
        return
    interrupts = _interrupts()
    for fn in list(interrupts.cleanups if interrupts else ()):
        try:
            fn()
        except Exception:  # noqa: BLE001  (best effort: the next run cleans up what is left)
            pass
    _flush()
    if _debug:
        import traceback

        frame = sys._current_frames().get(threading.main_thread().ident)
        ours = (__file__, getattr(sys.modules.get(_FILEIO), "__file__", None))  # the handler's own frames
        stack = [f for f in traceback.extract_stack(frame) if f.filename not in ours]
        _say("--debug: the main thread was at\n" + "".join(traceback.format_list(stack)).rstrip())
    _say(("interrupted" if signum == signal.SIGINT else f"interrupted by {signal.Signals(signum).name}")
         + " (nothing half-written: outputs are written atomically)")
    os._exit(128 + signum)


def _deliver(signum: int) -> None:
    interrupts = _interrupts()
    if interrupts is None or interrupts.stop is None:  # before main() loaded _fileio: nothing is written yet
        _stop(signum)
    else:
        interrupts.deliver(signum)


def _on_signal(signum, frame) -> None:
    _deliver(signum)


def _watch(fd: int) -> None:
    while True:
        try:
            data = os.read(fd, 64)
        except InterruptedError:
            continue
        except OSError:
            return
        if not data:
            return
        for signum in data:  # one byte per signal that has a Python handler: ours and any other's
            if signum in SIGNALS:
                _deliver(signum)


def take_signals(debug: bool = False) -> None:
    """Route :data:`SIGNALS` (those not ignored) to :func:`_stop`; main thread only."""
    global _debug
    _debug = debug
    r, w = os.pipe()
    os.set_blocking(w, False)
    signal.set_wakeup_fd(w, warn_on_full_buffer=False)
    for s in SIGNALS:
        if signal.getsignal(s) is not signal.SIG_IGN:
            signal.signal(s, _on_signal)
    threading.Thread(target=_watch, args=(r,), name="railsusp-signals", daemon=True).start()  # reads what came


def _hold_signals_in_jax_cache_writes(uninterrupted) -> None:
    """JAX writes a compilation-cache entry in place (open, then write): a process ended between the two
    leaves an empty entry, which JAX never replaces and warns about in every later run. Its write becomes
    an uninterrupted() section (where this JAX has no ``put_executable_and_time``, nothing changes)."""
    cc = sys.modules.get("jax._src.compilation_cache")
    real = getattr(cc, "put_executable_and_time", None)
    if real is None or getattr(real, "railsusp_held", False):
        return

    @functools.wraps(real)
    def put(*args, **kwargs):
        with uninterrupted():
            return real(*args, **kwargs)

    put.railsusp_held = True
    cc.put_executable_and_time = put


def _finish(rc: int) -> None:
    """End the process with ``rc`` once stdout and stderr are flushed (a reader that closed the pipe,
    ``| head``, is not an error)."""
    jax = sys.modules.get("jax")
    if jax is not None:  # what JAX's own atexit does that matters (each a no-op where nothing was started)
        try:
            jax.effects_barrier()  # ordered callbacks finish
        except Exception:  # noqa: BLE001
            pass
        try:
            jax.distributed.shutdown()  # a multi-process run (sweep --coordinator) leaves in order
        except Exception:  # noqa: BLE001
            pass
    _flush()
    interrupts = _interrupts()
    if interrupts is not None:
        interrupts.lock.acquire()  # not while a signal's stop is under way (that one ends the process)
    os._exit(rc)


def main(argv: list[str] | None = None):
    """The ``railsusp`` console script: signals first, then the command; never returns."""
    argv = sys.argv[1:] if argv is None else list(argv)
    debug = "--debug" in argv
    take_signals(debug)
    try:
        fileio = importlib.import_module(_FILEIO)
        fileio.INTERRUPTS.stop = _stop
        command = importlib.import_module("._main", __package__)
        _hold_signals_in_jax_cache_writes(fileio.uninterrupted)
        rc = command.main_with_cli_warnings(argv)
    except SystemExit as exc:
        rc = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
    except Exception as exc:  # noqa: BLE001  (the command catches its own: this is the import failing)
        if debug:
            raise
        _say(f"internal error: cannot load the command line: {type(exc).__name__}: {exc}")
        rc = 1
    _finish(rc)
