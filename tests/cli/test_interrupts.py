"""Ctrl-C (and SIGTERM) at any moment of a ``railsusp`` command: exit 128 + signal (130 for SIGINT) with
one line on stderr, no traceback, no swallowed KeyboardInterrupt, nothing half-written.

Each case runs the command as the console script does (the script pip writes from pyproject.toml's
[project.scripts], or ``python -m railsusp_jax.cli``) in a subprocess whose ``sitecustomize`` (written by
the test, first on PYTHONPATH) delivers the signal at a defined point: the start of ``import jax``, a
compile with the main thread stuck in native code, a gc callback, a file between its write and its
rename. No sleeps: the point is an import hook or a patched function."""

import importlib
import os
import re
import signal
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

import railsusp_jax as rs

ROOT = Path(__file__).resolve().parents[2]
TIMEOUT_S = 90  # a case that hangs (a signal nobody acts on) fails at this

SITE = r'''
"""Test hook of tests/cli/test_interrupts.py: a signal at the point $RAILSUSP_TEST_SIGNAL_AT."""
import importlib.abc, importlib.util, os, shutil, signal, sys, threading

POINT = os.environ.get("RAILSUSP_TEST_SIGNAL_AT", "")
SIG = getattr(signal, os.environ.get("RAILSUSP_TEST_SIGNAL", "SIGINT"))


def send(sig=SIG):
    os.kill(os.getpid(), sig)


class Hook(importlib.abc.MetaPathFinder):
    """``before()`` when the import of ``name`` starts; ``after(module)`` once it has run."""

    def __init__(self, name, before=None, after=None):
        self.name, self.before, self.after = name, before, after

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        sys.meta_path.remove(self)
        if self.before:
            self.before()
        if self.after is None:
            return None
        spec = importlib.util.find_spec(fullname)
        run = spec.loader.exec_module

        def exec_module(module):
            run(module)
            self.after(module)

        spec.loader.exec_module = exec_module
        return spec


def patch_compile(wrap):
    """After the CLI module is loaded (JAX is then): every XLA compile goes through wrap(real)."""
    def after(_):
        from jax._src import compiler
        compiler.compile_or_get_cached = wrap(compiler.compile_or_get_cached)
    sys.meta_path.insert(0, Hook("railsusp_jax.cli._main", after=after))


def stuck_in_native_code(real):
    """The main thread blocks in native code (as in a long XLA compile) and only then is the signal sent:
    it keeps the GIL (a long switch interval) until its wait releases it, which is when the sender runs."""
    def compile_(*a, **k):
        signal.pthread_sigmask(signal.SIG_BLOCK, {SIG})  # like XLA's own waits: the signal goes to another thread
        gate = threading.Condition()
        gate.acquire()
        sys.setswitchinterval(1e3)

        def sender():
            with gate:  # only once the main thread waits (Condition.wait releases the lock)
                send()

        threading.Thread(target=sender, daemon=True).start()
        gate.wait()  # never notified: only another thread can end the process now
    return compile_


def in_gc_callback(real):
    """The signal arrives while gc runs its callbacks (JAX's _xla_gc_callback is one): Python's
    KeyboardInterrupt is raised inside the callback, and gc prints and swallows it."""
    import gc
    armed = [True]

    def callback(phase, info):
        if phase == "start" and armed:
            armed.clear()
            send()

    def compile_(*a, **k):
        if armed:
            gc.callbacks.append(callback)
            gc.collect()
        return real(*a, **k)
    return compile_


def between_write_and_rename(module):
    """The target's write has finished, its rename is next: a signal, and a second one at the next
    os.replace or os.unlink (Ctrl-C pressed twice)."""
    real = module.atomic_write
    target = os.environ["RAILSUSP_TEST_TARGET"]
    twice = os.environ.get("RAILSUSP_TEST_TWICE") == "1"

    def second(fn):
        def call(*a, **k):
            os.replace, os.unlink = real_replace, real_unlink
            send()
            return fn(*a, **k)
        return call

    real_replace, real_unlink = os.replace, os.unlink

    def atomic_write(path, write, *a, **k):
        if os.path.basename(path) != os.path.basename(target):
            return real(path, write, *a, **k)

        def write_then_signal(tmp):
            write(tmp)
            shutil.copyfile(tmp, os.environ["RAILSUSP_TEST_EXPECT"])
            if twice:
                os.replace, os.unlink = second(real_replace), second(real_unlink)
            send()
        return real(path, write_then_signal, *a, **k)

    module.atomic_write = atomic_write


def in_jax_cache_write():
    """JAX writes a compilation-cache entry in place (Path.write_bytes): the signal half-way through."""
    import pathlib
    real = pathlib.Path.write_bytes

    def write_bytes(self, data):
        if not self.name.endswith("-cache") or pathlib.Path.write_bytes is real:
            return real(self, data)
        pathlib.Path.write_bytes = real
        with open(os.environ["RAILSUSP_TEST_EXPECT"], "w") as f:
            f.write(f"{self.name} {len(data)}")
        with open(self, "wb") as f:
            f.write(data[: len(data) // 2])
            f.flush()
            send()
            f.write(data[len(data) // 2:])
        return len(data)

    pathlib.Path.write_bytes = write_bytes


if POINT == "import-jax":
    sys.meta_path.insert(0, Hook("jax", before=send))
elif POINT == "compile-stuck":
    patch_compile(stuck_in_native_code)
elif POINT == "gc-callback":
    patch_compile(in_gc_callback)
elif POINT == "jax-cache":
    in_jax_cache_write()
elif POINT == "write":
    sys.meta_path.insert(0, Hook("railsusp_jax._fileio", after=between_write_and_rename))
'''


def _console_script(tmp_path) -> Path:
    """The script pip writes for pyproject.toml's ``railsusp`` entry point."""
    target = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]["railsusp"]
    module, func = target.split(":")
    script = tmp_path / "railsusp"
    script.write_text(f"import re\nimport sys\nfrom {module} import {func}\nif __name__ == '__main__':\n"
                      f"    sys.argv[0] = re.sub(r'(-script\\.pyw|\\.exe)?$', '', sys.argv[0])\n"
                      f"    sys.exit({func}())\n")
    return script


def _run(tmp_path, point, args, how="script", **env):
    site = tmp_path / "site"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(SITE)
    cmd = {"script": [sys.executable, str(_console_script(tmp_path))],
           "module": [sys.executable, "-m", "railsusp_jax.cli"],
           "main-module": [sys.executable, "-m", "railsusp_jax.cli._main"]}[how]
    path = os.pathsep.join(p for p in (str(site), os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "PYTHONPATH": path, "RAILSUSP_TEST_SIGNAL_AT": point, "RAILSUSP_CACHE_DIR": "off",
           "JAX_PLATFORMS": "cpu", **env}
    return subprocess.run([*cmd, *args], env=env, capture_output=True, text=True, timeout=TIMEOUT_S,
                          cwd=tmp_path)


def _assert_one_line(r, code=130, by=""):
    lines = r.stderr.strip().splitlines()
    assert r.returncode == code, f"rc {r.returncode}, stderr:\n{r.stderr[-3000:]}"
    assert len(lines) == 1 and re.fullmatch(rf"railsusp: interrupted{by} \(nothing half-written: .*\)", lines[0]), (
        r.stderr[-3000:])


@pytest.mark.parametrize("how", ["script", "module", "main-module"])
def test_sigint_while_jax_is_imported(tmp_path, how):
    """Before the command's code runs: the console script imports the package, which must not import JAX
    before the entry point has taken the signals (at 32e2feb: an ImportError/KeyboardInterrupt traceback)."""
    _assert_one_line(_run(tmp_path, "import-jax", ["modes"], how=how))


def test_sigint_while_the_main_thread_is_inside_xla(tmp_path):
    """The main thread in a native compile that takes seconds: the process ends at once anyway (at
    32e2feb it waited for the compile; here it would never end)."""
    _assert_one_line(_run(tmp_path, "compile-stuck", ["modes"]))


def test_sigint_in_a_gc_callback_is_not_swallowed(tmp_path):
    """At 32e2feb: 'Exception ignored in: <function ...>', a KeyboardInterrupt traceback, and exit 0."""
    r = _run(tmp_path, "gc-callback", ["modes"])
    _assert_one_line(r)
    assert r.stdout == ""


@pytest.mark.parametrize("sig,twice,code,by", [("SIGINT", "1", 130, ""), ("SIGTERM", "0", 143, " by SIGTERM")])
def test_signal_between_write_and_rename(tmp_path, sig, twice, code, by):
    """The rename completes, then the process ends: the file is the whole new one, no temp file is left (at
    32e2feb the second Ctrl-C, arriving in the cleanup, left the temp file; SIGTERM killed the process
    between the two)."""
    target, expect = tmp_path / "out" / "t.csv", tmp_path / "expected.csv"
    target.parent.mkdir()
    target.write_text("old contents\n")
    r = _run(tmp_path, "write", ["track", "synth", "--length", "1000", "--out", str(target)],
             RAILSUSP_TEST_SIGNAL=sig, RAILSUSP_TEST_TARGET=str(target), RAILSUSP_TEST_EXPECT=str(expect),
             RAILSUSP_TEST_TWICE=twice)
    _assert_one_line(r, code, by)
    assert sorted(p.name for p in target.parent.iterdir()) == ["t.csv"]
    assert target.read_bytes() in (b"old contents\n", expect.read_bytes())
    assert target.read_bytes() == expect.read_bytes()  # the signal waited for the rename
    assert r.stdout == ""  # the command did not go on to report success


def test_sigint_inside_a_jax_compilation_cache_write(tmp_path):
    """JAX writes its cache entries in place and never replaces one: at 32e2feb the KeyboardInterrupt left a
    half entry, and every later run warned 'Error reading persistent compilation cache entry'."""
    cache, expect = tmp_path / "cache", tmp_path / "expected"
    cache.mkdir(mode=0o700)
    r = _run(tmp_path, "jax-cache", ["modes"], RAILSUSP_CACHE_DIR=str(cache), RAILSUSP_TEST_EXPECT=str(expect))
    _assert_one_line(r)
    name, size = expect.read_text().split()
    assert (cache / name).stat().st_size == int(size)


def test_importing_the_package_imports_no_jax_and_keeps_float64(tmp_path):
    """The console script's imports before its signal handling (the package, railsusp_jax.cli, the entry
    module) load no JAX; JAX loaded afterwards is in float64."""
    code = ("import sys; import railsusp_jax, railsusp_jax.cli\n"
            "assert 'jax' not in sys.modules, 'jax imported'\n"
            "import railsusp_jax.cli._entry\n"
            "assert 'jax' not in sys.modules, 'jax imported'\n"
            "import jax.numpy as jnp\n"
            "assert jnp.ones(2).dtype == jnp.float64 and jnp.asarray(0.1).dtype == jnp.float64\n")
    env = {k: v for k, v in os.environ.items() if k != "JAX_ENABLE_X64"}
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=TIMEOUT_S, env=env,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]


def test_the_lazy_package_keeps_its_names():
    """``rs.simulate`` stays the function once the subpackage of that name is imported; every ``__all__``
    name resolves and is listed by dir()."""
    sub = importlib.import_module("railsusp_jax.simulate")
    assert rs.simulate is sub.simulate and callable(rs.simulate)
    assert all(getattr(rs, n) is not None for n in rs.__all__) and set(rs.__all__) <= set(dir(rs))
    assert rs.track.PSD_NAMES and rs.VehicleParams is importlib.import_module("railsusp_jax.model").VehicleParams


class _Stopped(Exception):
    pass


def test_a_signal_inside_a_write_is_held_until_the_outermost_section_ends(tmp_path, monkeypatch):
    """The mechanism in-process, with a stop that raises instead of ending the process."""
    from railsusp_jax._fileio import INTERRUPTS, atomic_write_text, uninterrupted

    stops = []

    def stop(signum):
        stops.append(signum)
        raise _Stopped

    monkeypatch.setattr(INTERRUPTS, "stop", stop)
    monkeypatch.setattr(INTERRUPTS, "held", None)  # and back to None afterwards
    target = tmp_path / "f.txt"
    with pytest.raises(_Stopped):
        with uninterrupted():
            INTERRUPTS.deliver(2)
            atomic_write_text(target, "new\n")  # an inner section: its end does not stop
            INTERRUPTS.deliver(15)
            assert stops == []
    assert stops == [2] and target.read_text() == "new\n" and os.listdir(tmp_path) == ["f.txt"]
    INTERRUPTS.held = None
    with pytest.raises(_Stopped):
        INTERRUPTS.deliver(15)  # outside a section: at once
    assert stops == [2, 15] and INTERRUPTS.depth == 0


def test_the_library_keeps_keyboardinterrupt(tmp_path):
    """Without the command line's handler (a notebook), Ctrl-C inside a write is Python's KeyboardInterrupt:
    the temp file is removed and the old file kept."""
    target = tmp_path / "f.txt"
    target.write_text("old\n")

    def interrupted(tmp):
        Path(tmp).write_text("half")
        raise KeyboardInterrupt

    from railsusp_jax._fileio import atomic_write

    importlib.import_module("railsusp_jax.cli._entry")  # importing the entry point takes no signal
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, interrupted)
    assert target.read_text() == "old\n" and os.listdir(tmp_path) == ["f.txt"]
