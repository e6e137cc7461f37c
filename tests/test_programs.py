"""Programs (railsusp_jax._programs): the disk-cached path gives the same results as jit and
composes with the caller's transformations (CI once failed: an exported program has no
batching rule, and an in-process CLI test had switched the cache on for the whole session)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax import _programs
from railsusp_jax._programs import Program, ProgramCache, set_default_cache


def _f(x, y, *, power=2):
    return {"s": jnp.sum(x ** power) * y, "v": [x * y, None]}


@pytest.fixture
def cache_on(tmp_path):
    old = set_default_cache(ProgramCache(tmp_path))
    yield tmp_path
    set_default_cache(old)


def test_exported_equals_jit_and_is_written(cache_on):
    prog = Program("test-f", _f)
    x = jnp.arange(3.0)
    out = prog(x, 2.0, power=3)
    assert list((cache_on / "programs").glob("test-f-*.jaxexport"))
    fresh = Program("test-f", _f)  # another process: loads the artefact
    again = fresh(x, 2.0, power=3)
    ref = _f(x, 2.0, power=3)
    for o in (out, again):
        np.testing.assert_allclose(o["s"], ref["s"], rtol=1e-15)
        np.testing.assert_allclose(o["v"][0], ref["v"][0], rtol=1e-15)
        assert o["v"][1] is None


@pytest.mark.parametrize("cached", [False, True])
def test_grad_vmap_jacrev_through_a_program(cached, tmp_path):
    old = set_default_cache(ProgramCache(tmp_path if cached else None))
    try:
        prog = Program("test-g", _f)
        x = jnp.array([1.0, 2.0, 3.0])
        prog(x, 2.0)  # a concrete call first (exports when cached)
        g = jax.grad(lambda x: prog(x, 2.0)["s"])(x)
        np.testing.assert_allclose(g, 4.0 * x, rtol=1e-15)
        v = jax.vmap(lambda y: prog(x, y)["s"])(jnp.array([1.0, 3.0]))
        np.testing.assert_allclose(v, [14.0, 42.0], rtol=1e-15)
        J = jax.jit(jax.jacrev(lambda x: prog(x, 2.0)["v"][0]))(x)
        np.testing.assert_allclose(J, 2.0 * np.eye(3), rtol=1e-15)
    finally:
        set_default_cache(old)


@pytest.mark.parametrize("cached", [False, True])
def test_compiler_options_unknown_to_this_xla_are_left_out(cached, tmp_path):
    """Programs compile with BASE_COMPILER_OPTIONS and their own; an option this jax/XLA does not
    know (a newer XLA may drop one) is left out instead of failing the program."""
    bogus = {"xla_railsusp_no_such_option": True}
    assert _programs.supported_options(bogus) == {}
    known = _programs.supported_options({"xla_backend_optimization_level": 0})
    assert known == {"xla_backend_optimization_level": 0}
    with pytest.raises(Exception, match="No such compile option"):
        jax.jit(lambda z: z + 1, compiler_options=bogus).lower(1.0).compile()
    old = set_default_cache(ProgramCache(tmp_path if cached else None))
    try:
        prog = Program("test-options", _f, compiler_options={**bogus, "xla_backend_optimization_level": 0})
        assert set(prog.compiler_options) >= {"xla_railsusp_no_such_option", *_programs.BASE_COMPILER_OPTIONS}
        out = prog(jnp.arange(3.0), 2.0)
    finally:
        set_default_cache(old)
    np.testing.assert_allclose(out["s"], 10.0, rtol=1e-15)
