"""Compiled programs that outlive the process: ``jax.export`` artefacts on disk.

JAX's persistent compilation cache skips XLA compilation on a second run, but every
process still traces and lowers the Python function (0.5-1 s for a closed-loop case),
which dominates a command that computes for 20 ms. A :class:`Program` removes that too:
the first call with given argument shapes exports the function (StableHLO, serialised by
``jax.export``) to ``<cache>/programs``; later processes deserialise it and call it, so the
only remaining work is loading the compiled executable from the compilation cache.

The artefact is keyed on the program name, the package's source (a change to any module
invalidates every artefact), the jax/jaxlib versions, the argument tree, shapes, dtypes
and the static arguments. With no cache directory (library use, the default), a Program
is ``jax.jit`` of the same function: one path either way. Called with traced arguments
(inside a caller's ``jit``, ``grad`` or ``vmap``) a Program always runs the plain function,
so every transformation applies whether or not the disk cache is on.

A program's output may be any tree of arrays, dicts, lists, tuples, None and equinox
modules (results, systems); its skeleton (classes and static fields) is stored with the
artefact and the output rebuilt without tracing.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import pickle
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

from ._fileio import atomic_write

_STATE: dict = {"dir": None, "source": None, "options": {}}

#: XLA options of every Program (where this jaxlib knows them): the CPU backend's elemental emitters
#: compile these programs (hundreds of small fusions around LAPACK calls) 1.5-2.5x faster than its
#: MLIR fusion emitters; results agree to round-off (bitwise at the points compared, not everywhere:
#: docs/performance.md, section 7)
BASE_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}


def supported_options(options: dict) -> dict:
    """The entries of ``options`` that this jax/XLA accepts (each probed once with a tiny compile:
    an option a newer XLA dropped is left out instead of failing every program)."""
    out = {}
    for k, v in options.items():
        ok = _STATE["options"].get((k, v))
        if ok is None:
            try:
                jax.jit(lambda z: z + 1, compiler_options={k: v}).lower(np.float64(0.0)).compile()
                ok = True
            except Exception:  # "No such compile option" or a bad value
                ok = False
            _STATE["options"][(k, v)] = ok
        if ok:
            out[k] = v
    return out


def enable_program_cache(directory) -> Path | None:
    """Store exported programs under ``directory`` (None disables the disk cache)."""
    _STATE["dir"] = None if directory is None else Path(directory)
    return _STATE["dir"]


def _source_hash() -> str:
    if _STATE["source"] is None:
        h = hashlib.sha256(f"{jax.__version__}".encode())
        for f in sorted(Path(__file__).resolve().parent.rglob("*.py")):
            h.update(f.name.encode())
            h.update(f.read_bytes())
        _STATE["source"] = h.hexdigest()
    return _STATE["source"]


def _encode(obj):
    """(arrays, skeleton): arrays a tree of builtin containers, skeleton picklable."""
    if isinstance(obj, eqx.Module):
        arrays, parts = {}, {}
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            if f.metadata.get("static", False):
                parts[f.name] = ("static", v)
            else:
                arrays[f.name], parts[f.name] = _encode(v)
        return arrays, ("module", type(obj), parts)
    if isinstance(obj, dict):
        enc = {k: _encode(v) for k, v in obj.items()}
        return {k: a for k, (a, _) in enc.items()}, ("dict", {k: s for k, (_, s) in enc.items()})
    if isinstance(obj, (list, tuple)):
        enc = [_encode(v) for v in obj]
        return [a for a, _ in enc], ("seq", type(obj), [s for _, s in enc])
    if obj is None:
        return None, ("none",)
    return obj, ("leaf",)


def _decode(arrays, skel):
    kind = skel[0]
    if kind == "module":
        obj = object.__new__(skel[1])
        for name, part in skel[2].items():
            object.__setattr__(obj, name, part[1] if part[0] == "static" else _decode(arrays[name], part))
        return obj
    if kind == "dict":
        return {k: _decode(arrays[k], s) for k, s in skel[1].items()}
    if kind == "seq":
        return skel[1](_decode(a, s) for a, s in zip(arrays, skel[2]))
    return None if kind == "none" else arrays


class Program:
    """``fn(*args, **static)`` compiled once per argument signature and, with the program cache
    enabled, exported to disk so that later processes skip tracing. ``static`` keyword values
    (hashable: str, int, None, tuples) are compile-time constants."""

    def __init__(self, name: str, fn, compiler_options: dict | None = None):
        self.name, self.fn = name, fn
        #: XLA options of this program on top of :data:`BASE_COMPILER_OPTIONS` (e.g.
        #: ``{"xla_backend_optimization_level": 0}``: a program that runs for a few dozen calls
        #: compiles ~2x faster at a small cost per call)
        self.compiler_options = {**BASE_COMPILER_OPTIONS, **(compiler_options or {})}
        self._memo: dict = {}
        self._traced: dict = {}

    def _flat_fn(self, treedef, static, box):
        def flat(*leaves):
            arrays, skel = _encode(self.fn(*jax.tree_util.tree_unflatten(treedef, leaves), **static))
            out, out_tree = jax.tree_util.tree_flatten(arrays)
            box["out_tree"], box["info"] = out_tree, skel
            return out
        return flat

    def __call__(self, *args, **static):
        leaves, treedef = jax.tree_util.tree_flatten(args)
        leaves = [v if isinstance(v, (jax.Array, np.ndarray)) else np.asarray(v) for v in leaves]
        avals = tuple((v.shape, v.dtype) for v in leaves)
        memo_key = (treedef, avals, tuple(sorted(static.items())))
        try:
            hash(memo_key)
        except TypeError:  # unhashable static data (e.g. a dict in a static field): key by its text
            memo_key = repr((str(treedef), avals, sorted(static.items())))
        if any(isinstance(v, jax.core.Tracer) for v in leaves):
            # Inside a caller's jit/grad/vmap: an exported program has no batching or
            # differentiation rules, so compose the plain function (jitted once per signature).
            fn = self._traced.get(memo_key)
            if fn is None:
                fn = self._traced[memo_key] = jax.jit(functools.partial(self.fn, **static))  # caller's options
            return fn(*args)
        entry = self._memo.get(memo_key)
        if entry is None:
            key = hashlib.sha256(repr((self.name, _source_hash(), str(treedef), [(s, str(d)) for s, d in avals],
                                       sorted(static.items()))).encode()).hexdigest()[:32]
            entry = self._memo[memo_key] = self._load_or_build(key, leaves, treedef, static)
        call, out_tree, skel = entry
        return _decode(jax.tree_util.tree_unflatten(out_tree, call(*leaves)), skel)

    def _load_or_build(self, key, leaves, treedef, static):
        d = _STATE["dir"]
        path = None if d is None else d / "programs" / f"{self.name}-{key}.jaxexport"
        if path is not None and path.exists():
            try:
                blob, out_tree, info = pickle.loads(path.read_bytes())
                return self._jit(jax.export.deserialize(blob).call), out_tree, info
            except Exception:  # a stale or truncated artefact: rebuild it
                pass
        box: dict = {}
        jitted = self._jit(self._flat_fn(treedef, static, box))
        if path is None:
            jax.eval_shape(jitted, *leaves)
            return jitted, box["out_tree"], box["info"]
        try:
            exp = jax.export.export(jitted)(*[jax.ShapeDtypeStruct(v.shape, v.dtype) for v in leaves])
            data = pickle.dumps((exp.serialize(), box["out_tree"], box["info"]))
        except Exception:  # not exportable (e.g. host callbacks): stay in-process
            jax.eval_shape(jitted, *leaves)
            return jitted, box["out_tree"], box["info"]
        atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))
        return self._jit(exp.call), box["out_tree"], box["info"]

    def _jit(self, fn):
        options = supported_options(self.compiler_options)
        return jax.jit(fn, compiler_options=options) if options else jax.jit(fn)
