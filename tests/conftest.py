"""Shared fixtures. Helpers shared by tests live in tests/_helpers.py (``from tests._helpers import ...``):
tests/ is a package, so test files of the same name in different folders do not clash."""

import atexit
import os
import shutil
import tempfile

import jax
import pytest

# Tests that call the CLI in-process switch on its compilation and program caches for the
# whole session; keep them in a fresh folder (a cold cache, as on CI) rather than ~/.cache.
if "RAILSUSP_CACHE_DIR" not in os.environ:
    os.environ["RAILSUSP_CACHE_DIR"] = tempfile.mkdtemp(prefix="railsusp-test-cache-")
    atexit.register(shutil.rmtree, os.environ["RAILSUSP_CACHE_DIR"], ignore_errors=True)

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
