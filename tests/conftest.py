"""Shared fixtures. Helpers shared by tests live in tests/_helpers.py (``from tests._helpers import ...``):
tests/ is a package, so test files of the same name in different folders do not clash.

The tier runs in two processes (``-n 2``, pytest-xdist: the README's command) that share one cold
compilation cache folder, and compiles with XLA's CPU elemental emitters like the CLI's programs
(railsusp_jax._programs.BASE_COMPILER_OPTIONS; docs/performance.md, section 7): the flag is put in
XLA_FLAGS only after a child process has shown that this XLA knows it (XLA aborts on an unknown one)."""

import atexit
import os
import shutil
import subprocess
import sys
import tempfile

from railsusp_jax._programs import BASE_COMPILER_OPTIONS  # imports jax but starts no backend


def _with_fast_compile_flag():
    """XLA_FLAGS plus the programs' options, if a child process with them runs a jitted function."""
    flags = os.environ.get("XLA_FLAGS", "")
    if any(k in flags for k in BASE_COMPILER_OPTIONS) or os.environ.get("RAILSUSP_TEST_XLA_PROBED"):
        return
    os.environ["RAILSUSP_TEST_XLA_PROBED"] = "1"  # once per run: the worker processes inherit the result
    trial = " ".join([flags, *(f"--{k}={str(v).lower()}" for k, v in BASE_COMPILER_OPTIONS.items())]).strip()
    probe = "import jax; jax.jit(lambda x: x + 1)(1.0).block_until_ready()"
    try:
        ok = subprocess.run([sys.executable, "-c", probe], env=dict(os.environ, XLA_FLAGS=trial, JAX_PLATFORMS="cpu"),
                            capture_output=True, timeout=120).returncode == 0
    except (OSError, subprocess.TimeoutExpired):
        ok = False
    if ok:
        os.environ["XLA_FLAGS"] = trial


_with_fast_compile_flag()

import jax  # noqa: E402
import pytest  # noqa: E402

# Tests that call the CLI in-process switch on its compilation and program caches for the
# whole session; keep them in a fresh folder (a cold cache, as on CI) rather than ~/.cache.
# The folder is made once per run (xdist workers inherit the variable) and holds JAX's
# compilation cache from the start, so the two workers compile a shared program once.
if "RAILSUSP_CACHE_DIR" not in os.environ:
    os.environ["RAILSUSP_CACHE_DIR"] = tempfile.mkdtemp(prefix="railsusp-test-cache-")
    atexit.register(shutil.rmtree, os.environ["RAILSUSP_CACHE_DIR"], ignore_errors=True)
if os.environ["RAILSUSP_CACHE_DIR"].lower() != "off":
    jax.config.update("jax_compilation_cache_dir", os.environ["RAILSUSP_CACHE_DIR"])  # where the CLI puts it
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)

jax.config.update("jax_enable_x64", True)

import railsusp_jax as rs  # noqa: E402


@pytest.fixture(scope="session")
def params():
    return rs.VehicleParams()


@pytest.fixture(scope="session")
def section1():
    return rs.bundled_track("section1")


@pytest.fixture(scope="session")
def short_track(section1):
    """First 400 m of section1 (keeps diffrax/lsim cross-checks fast; still has every delay)."""
    from railsusp_jax.track import make_track
    n = 1601
    return make_track(section1.distance[:n], section1.lateral[:n], name="section1-400m",
                      provenance=dict(section1.provenance))
