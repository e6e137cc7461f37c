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

Where programs are cached is explicit state: a :class:`ProgramCache` (its directory or None,
the compiler-option probes, the source hash). Programs use :data:`DEFAULT_CACHE`, which
:func:`set_default_cache` replaces (the CLI sets ``ProgramCache(<cache dir>)``; read it as
``_programs.DEFAULT_CACHE``, not through a ``from`` import, which would keep the old one).

Artefact file (``<cache>/programs/<name>-<key>.jaxexport``), nothing of which is Python::

    railsusp_jax program v1\\n        magic line
    <sha256 hex of the rest>\\n       the rest: everything after this line
    <n>\\n                            byte length of the JSON skeleton
    <n bytes of JSON>                 {"format", "name", "key", "output": skeleton}
    <jax.export serialisation>        exp.serialize(), read with jax.export.deserialize

The skeleton describes the output tree in plain JSON (tagged lists): ``["array"]`` (a leaf),
``["none"]``, ``["dict", {str: node}]``, ``["list", [node]]``, ``["tuple", [node]]`` and
``["module", module_name, qualname, {field: node | ["static", value]}]``. The leaves are the
exported function's flat outputs in the order the skeleton is walked (encoding and decoding walk
it the same way), so no treedef is stored. Static field values are str, int, float, bool, None
and lists and tuples of those (a tuple is stored as ``{"tuple": [...]}`` to come back a tuple).
An output with anything else (a dict with other keys, another container or static value, a
module class outside the rule below) is not exported: the program stays in-process (``jax.jit``),
as for a function ``jax.export`` cannot export.

Class rule (no hand-kept list): a module node is rebuilt only if its module name is
``railsusp_jax`` or starts with ``railsusp_jax.``, that module is *already imported* (looked up in
``sys.modules``, never imported because a file names it), its attribute path ``qualname`` leads to
a class defined there under that name, the class is a subclass of ``equinox.Module``, and the
skeleton's field names (and which of them are static) equal the class's dataclass fields. The
instance is then made with ``object.__new__`` and its fields set; no constructor, ``__reduce__``
or other code named by the file runs.

A file that fails any check (a regular file of at most :data:`MAX_ARTEFACT_BYTES`, magic line,
checksum, header, JSON, name/key, class rule, fields, deserialisation, signature) is reported with a
``RuntimeWarning`` naming the file and what failed, and rebuilt. The checksum only detects
corruption (anyone who can write the file can write a matching digest); the guard against planted
files is the cache folder's ownership and permission check, and the fact that nothing read from the
file is executed as Python.

The folder check (:func:`private_folder`): a :class:`ProgramCache` folder and its ``programs``
folder are checked on first use and at every later load or build (each program signature once
per process, before any file is read; not at construction: ``ProgramCache(d)`` touches nothing).
A missing folder is created (missing parents with the usual modes, the folder itself 0700 whatever
the umask); an existing one is refused with a :class:`CacheFolderError` (a ``ValueError`` naming
the folder and the fix) when it is not a folder, is not owned by the current user, is writable by
group or others (sticky or not), or is a symbolic link owned by someone other than the user or
root. An existing folder is never chmod-ed: a folder the user made is theirs to change. JAX's
compilation cache (native code) lives in the same folder, so the CLI checks it before enabling
either. A folder that cannot be created (or stat-ed) or an artefact that cannot be written
(read-only file system, no space) is reported with a ``RuntimeWarning`` and the program runs
in-process. Where ``os.geteuid`` does not exist (Windows) only the is-a-folder part applies.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import os
import stat
import sys
import warnings
from pathlib import Path

import equinox as eqx
import jax
import numpy as np

from ._fileio import atomic_write

#: XLA options of every Program (where this jaxlib knows them): the CPU backend's elemental emitters
#: compile these programs (hundreds of small fusions around LAPACK calls) 1.5-2.5x faster than its
#: MLIR fusion emitters; results agree to round-off (bitwise at the points compared, not everywhere:
#: docs/performance.md, section 7)
BASE_COMPILER_OPTIONS = {"xla_cpu_use_fusion_emitters": False}

#: first line of every artefact file
MAGIC = b"railsusp_jax program v1"
_FORMAT = 1
_PACKAGE = __name__.partition(".")[0]  # "railsusp_jax"
#: the largest artefact file read (the largest written so far is ~0.1 MB); a larger one is reported and rebuilt
MAX_ARTEFACT_BYTES = 256 * 2**20


class CacheFolderError(ValueError):
    """A cache folder refused by :func:`private_folder` (the message names it and says the fix)."""


def _folder_problem(path: Path) -> tuple[str, str] | None:
    """(why, fix) where ``path`` (which exists) is no private cache folder, else None."""
    st = os.stat(path)  # a symbolic link: the folder it names is checked (and the link's owner below)
    if not stat.S_ISDIR(st.st_mode):
        return "is not a folder", "move it away, or use another folder"
    if not hasattr(os, "geteuid"):
        return None
    uid = os.geteuid()
    if st.st_uid != uid:
        return f"is owned by user id {st.st_uid}, not by you (user id {uid})", "use a folder of your own"
    if st.st_mode & 0o022:
        who = " and ".join(w for bit, w in ((0o020, "group"), (0o002, "others")) if st.st_mode & bit)
        return f"is writable by {who} (mode {stat.S_IMODE(st.st_mode):04o})", f"chmod 700 {path}, or use another folder"
    link = os.lstat(path)
    if stat.S_ISLNK(link.st_mode) and link.st_uid not in (uid, 0):
        return f"is a symbolic link owned by user id {link.st_uid}", "use a folder of your own"
    return None


def private_folder(path, what: str = "cache folder") -> Path:
    """``path`` as a folder that only the current user can write (the module docstring's folder
    check): created if missing (missing parents with the usual modes, ``path`` itself 0700), an
    existing one checked and never changed. Raises :class:`CacheFolderError` for a refused folder,
    ``OSError`` where it cannot be created."""
    path = Path(path)
    if not os.path.lexists(path):
        try:
            path.mkdir(parents=True, mode=0o700)
        except FileExistsError:  # made meanwhile by another process: checked like any existing folder
            pass
        else:
            os.chmod(path, 0o700)  # mkdir's mode is masked by the umask
    problem = _folder_problem(path)
    if problem is not None:
        raise CacheFolderError(f"{what} {path} {problem[0]}; refused, since compiled code is loaded from it "
                               f"(files planted there would run as you): {problem[1]}")
    return path


class ProgramCache:
    """Where :class:`Program` s keep their exported artefacts (``directory / "programs"``; None:
    in-process only), with the results of the compiler-option probes and the package's source
    hash (both computed once per cache object, on first use)."""

    def __init__(self, directory=None):
        self.directory: Path | None = None if directory is None else Path(directory)
        #: (option, value) -> whether this jax/XLA accepts it
        self.options: dict = {}
        #: sha256 of the jax version and the package source (None until first needed)
        self.source: str | None = None

    def __repr__(self):
        return f"ProgramCache({None if self.directory is None else str(self.directory)!r})"

    def programs_folder(self) -> Path | None:
        """``directory / "programs"`` after :func:`private_folder` of both (None without a directory);
        raises :class:`CacheFolderError` (refused) or ``OSError`` (cannot be created)."""
        if self.directory is None:
            return None
        private_folder(self.directory)
        return private_folder(self.directory / "programs", "cache folder's programs folder")

    def supported_options(self, options: dict) -> dict:
        """The entries of ``options`` that this jax/XLA accepts (each probed once with a tiny
        compile: an option a newer XLA dropped is left out instead of failing every program)."""
        out = {}
        for k, v in options.items():
            ok = self.options.get((k, v))
            if ok is None:
                try:
                    jax.jit(lambda z: z + 1, compiler_options={k: v}).lower(np.float64(0.0)).compile()
                    ok = True
                except Exception:  # "No such compile option" or a bad value
                    ok = False
                self.options[(k, v)] = ok
            if ok:
                out[k] = v
        return out

    def source_hash(self) -> str:
        if self.source is None:
            h = hashlib.sha256(f"{jax.__version__}".encode())
            for f in sorted(Path(__file__).resolve().parent.rglob("*.py")):
                h.update(f.name.encode())
                h.update(f.read_bytes())
            self.source = h.hexdigest()
        return self.source


#: the cache every Program uses (in-process only until :func:`set_default_cache` replaces it)
DEFAULT_CACHE = ProgramCache()


def set_default_cache(cache: ProgramCache) -> ProgramCache:
    """Make ``cache`` the one every :class:`Program` uses; returns the previous one (to restore)."""
    global DEFAULT_CACHE
    if not isinstance(cache, ProgramCache):
        raise TypeError(f"set_default_cache: expected a ProgramCache, got {type(cache).__name__}")
    old, DEFAULT_CACHE = DEFAULT_CACHE, cache
    return old


def supported_options(options: dict, cache: ProgramCache | None = None) -> dict:
    """:meth:`ProgramCache.supported_options` of ``cache`` (default: :data:`DEFAULT_CACHE`)."""
    return (DEFAULT_CACHE if cache is None else cache).supported_options(options)


# --- output skeleton ---------------------------------------------------------------------------
# In memory a skeleton is the JSON form with the live class in module nodes:
# ["module", cls, {field: node | ["static", value]}]; or ["pytree", treedef] for any other
# container (in-process only).


class _NotJSON(Exception):
    """An output (or a static value in it) that the JSON skeleton cannot describe."""


class _BadArtefact(Exception):
    """An artefact file that fails a check (the message says which)."""


def _is_array_leaf(obj) -> bool:
    return isinstance(obj, (jax.Array, np.ndarray, np.generic, bool, int, float, complex))


def _encode(obj, leaves: list):
    """The skeleton of ``obj``; its array leaves are appended to ``leaves`` in walk order."""
    if obj is None:
        return ["none"]
    if isinstance(obj, eqx.Module):
        parts = {}
        for f in dataclasses.fields(obj):
            v = getattr(obj, f.name)
            parts[f.name] = ["static", v] if f.metadata.get("static", False) else _encode(v, leaves)
        return ["module", type(obj), parts]
    if type(obj) is dict:
        return ["dict", {k: _encode(v, leaves) for k, v in obj.items()}]
    if type(obj) in (list, tuple):
        return [type(obj).__name__, [_encode(v, leaves) for v in obj]]
    if _is_array_leaf(obj):
        leaves.append(obj)
        return ["array"]
    sub, treedef = jax.tree_util.tree_flatten(obj)
    if len(sub) == 1 and sub[0] is obj:  # a leaf of another kind (jit decides whether it can return it)
        leaves.append(obj)
        return ["array"]
    leaves.extend(sub)  # another pytree (a namedtuple, an OrderedDict, ...): rebuilt by jax
    return ["pytree", treedef]


def _decode(skel, leaves):
    """The output described by ``skel``, its leaves taken from the iterator ``leaves``."""
    kind = skel[0]
    if kind == "array":
        return next(leaves)
    if kind == "none":
        return None
    if kind == "dict":
        return {k: _decode(s, leaves) for k, s in skel[1].items()}
    if kind == "list":
        return [_decode(s, leaves) for s in skel[1]]
    if kind == "tuple":
        return tuple(_decode(s, leaves) for s in skel[1])
    if kind == "module":
        obj = object.__new__(skel[1])
        for name, part in skel[2].items():
            object.__setattr__(obj, name, part[1] if part[0] == "static" else _decode(part, leaves))
        return obj
    if kind == "pytree":
        return jax.tree_util.tree_unflatten(skel[1], [next(leaves) for _ in range(skel[1].num_leaves)])
    raise AssertionError(kind)


def _static_to_json(v):
    if v is None or type(v) in (str, int, float, bool):
        return v
    if type(v) is list:
        return [_static_to_json(x) for x in v]
    if type(v) is tuple:
        return {"tuple": [_static_to_json(x) for x in v]}
    raise _NotJSON(f"static value of type {type(v).__name__}")


def _static_from_json(v):
    if v is None or type(v) in (str, int, float, bool):
        return v
    if type(v) is list:
        return [_static_from_json(x) for x in v]
    if type(v) is dict and set(v) == {"tuple"} and type(v["tuple"]) is list:
        return tuple(_static_from_json(x) for x in v["tuple"])
    raise _BadArtefact(f"bad static value {v!r}")


def _allowed_class(module_name, qualname):
    """The class the rule of the module docstring allows for (module_name, qualname), else a
    message saying why not; never imports anything."""
    what = f"{module_name}.{qualname}" if type(module_name) is str and type(qualname) is str \
        else repr((module_name, qualname))
    if type(module_name) is not str or type(qualname) is not str:
        return None, f"class {what} is not named by strings"
    if module_name != _PACKAGE and not module_name.startswith(_PACKAGE + "."):
        return None, f"class {what} is outside {_PACKAGE}"
    mod = sys.modules.get(module_name)
    if mod is None:
        return None, f"class {what}: module {module_name} is not imported"
    obj = mod
    for part in qualname.split("."):
        if not part.isidentifier():
            return None, f"class {what} is not a plain attribute path"
        obj = getattr(obj, part, None)
    if not (isinstance(obj, type) and issubclass(obj, eqx.Module)):
        return None, f"{what} is not an equinox.Module class"
    if obj.__module__ != module_name or obj.__qualname__ != qualname:
        return None, f"{what} is another name of {obj.__module__}.{obj.__qualname__}"
    return obj, None


def _to_json(skel):
    """The JSON form of an in-memory skeleton (raises _NotJSON where there is none)."""
    kind = skel[0]
    if kind in ("array", "none"):
        return [kind]
    if kind == "dict":
        if not all(type(k) is str for k in skel[1]):
            raise _NotJSON("dict with keys other than str")
        return ["dict", {k: _to_json(s) for k, s in skel[1].items()}]
    if kind in ("list", "tuple"):
        return [kind, [_to_json(s) for s in skel[1]]]
    if kind == "module":
        cls = skel[1]
        if _allowed_class(cls.__module__, cls.__qualname__)[0] is not cls:
            raise _NotJSON(f"class {cls.__module__}.{cls.__qualname__} outside the class rule")
        return ["module", cls.__module__, cls.__qualname__,
                {name: ["static", _static_to_json(part[1])] if part[0] == "static" else _to_json(part)
                 for name, part in skel[2].items()}]
    raise _NotJSON(f"output container {skel[1]}")


def _from_json(node) -> tuple:
    """(in-memory skeleton, number of leaves) of a JSON skeleton; raises _BadArtefact."""
    if type(node) is not list or not node or type(node[0]) is not str:
        raise _BadArtefact(f"bad skeleton node {str(node)[:60]}")
    kind, n = node[0], len(node)
    if kind in ("array", "none") and n == 1:
        return [kind], int(kind == "array")
    if kind == "dict" and n == 2 and type(node[1]) is dict:
        items = {k: _from_json(s) for k, s in node[1].items()}
        return ["dict", {k: s for k, (s, _) in items.items()}], sum(c for _, c in items.values())
    if kind in ("list", "tuple") and n == 2 and type(node[1]) is list:
        items = [_from_json(s) for s in node[1]]
        return [kind, [s for s, _ in items]], sum(c for _, c in items)
    if kind == "module" and n == 4 and type(node[3]) is dict:
        cls, why = _allowed_class(node[1], node[2])
        if cls is None:
            raise _BadArtefact(f"refused {why}")
        fields = {f.name: bool(f.metadata.get("static", False)) for f in dataclasses.fields(cls)}
        stored = {k: type(p) is list and len(p) == 2 and p[0] == "static" for k, p in node[3].items()}
        if stored != fields:
            raise _BadArtefact(f"fields of {node[1]}.{node[2]} differ from the class "
                               f"(file: {sorted(stored)}, class: {sorted(fields)}, or their static ones)")
        parts, count = {}, 0
        for k, p in node[3].items():
            if fields[k]:
                parts[k] = ["static", _static_from_json(p[1])]
            else:
                parts[k], c = _from_json(p)
                count += c
        return ["module", cls, parts], count
    raise _BadArtefact(f"bad skeleton node {str(node)[:60]}")


# --- artefact files ----------------------------------------------------------------------------


def _pack(meta: dict, blob: bytes) -> bytes:
    js = json.dumps(meta, separators=(",", ":")).encode()
    rest = b"%d\n" % len(js) + js + bytes(blob)
    return MAGIC + b"\n" + hashlib.sha256(rest).hexdigest().encode() + b"\n" + rest


def _unpack(data: bytes) -> tuple:
    """(meta, blob) of an artefact file's bytes; raises _BadArtefact."""
    magic, _, data = data.partition(b"\n")
    if magic != MAGIC:
        raise _BadArtefact("not a railsusp_jax program file (bad magic line)")
    digest, _, rest = data.partition(b"\n")
    if hashlib.sha256(rest).hexdigest().encode() != digest:
        raise _BadArtefact("checksum mismatch (corrupted file)")
    length, _, rest = rest.partition(b"\n")
    if not length.isdigit() or int(length) > len(rest):
        raise _BadArtefact("bad skeleton length line")
    try:
        meta = json.loads(rest[: int(length)].decode())
    except (UnicodeDecodeError, ValueError) as e:
        raise _BadArtefact(f"unreadable JSON skeleton ({e})") from None
    if type(meta) is not dict:
        raise _BadArtefact("JSON skeleton is not an object")
    return meta, rest[int(length):]


class Program:
    """``fn(*args, **static)`` compiled once per argument signature and, with a program cache
    directory (:data:`DEFAULT_CACHE`), exported to disk so that later processes skip tracing.
    ``static`` keyword values (hashable: str, int, None, tuples) are compile-time constants."""

    def __init__(self, name: str, fn, compiler_options: dict | None = None):
        self.name, self.fn = name, fn
        #: XLA options of this program on top of :data:`BASE_COMPILER_OPTIONS` (e.g.
        #: ``{"xla_backend_optimization_level": 0}``: a program that runs for a few dozen calls
        #: compiles ~2x faster at a small cost per call)
        self.compiler_options = {**BASE_COMPILER_OPTIONS, **(compiler_options or {})}
        #: (cache directory, signature) -> (callable, skeleton)
        self._memo: dict = {}
        self._traced: dict = {}

    def _flat_fn(self, treedef, static, box):
        def flat(*leaves):
            out: list = []
            box["skel"] = _encode(self.fn(*jax.tree_util.tree_unflatten(treedef, leaves), **static), out)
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
        cache = DEFAULT_CACHE
        # keyed by the directory too: what was loaded from (or kept out of) one cache is not
        # served once the default cache is another folder
        entry_key = (None if cache.directory is None else str(cache.directory), memo_key)
        entry = self._memo.get(entry_key)
        if entry is None:
            key = hashlib.sha256(repr((self.name, cache.source_hash(), str(treedef),
                                       [(s, str(d)) for s, d in avals],
                                       sorted(static.items()))).encode()).hexdigest()[:32]
            entry = self._memo[entry_key] = self._load_or_build(cache, key, leaves, treedef, static)
        call, skel = entry
        return _decode(skel, iter(call(*leaves)))

    def _read(self, cache: ProgramCache, path: Path, key: str, leaves):
        """(call, skeleton) of a valid artefact at ``path``; raises _BadArtefact."""
        try:
            st = os.stat(path)
            if not stat.S_ISREG(st.st_mode):
                raise _BadArtefact("not a regular file")
            if st.st_size > MAX_ARTEFACT_BYTES:
                raise _BadArtefact(f"too large ({st.st_size} bytes; an artefact has at most {MAX_ARTEFACT_BYTES})")
            data = path.read_bytes()
        except OSError as e:
            raise _BadArtefact(f"unreadable ({e.strerror or e})") from None
        meta, blob = _unpack(data)
        if meta.get("format") != _FORMAT or meta.get("name") != self.name or meta.get("key") != key:
            raise _BadArtefact("format, program name or key differ from the file name's")
        skel, n_leaves = _from_json(meta.get("output"))
        try:
            exp = jax.export.deserialize(bytearray(blob))
        except Exception as e:
            raise _BadArtefact(f"jax.export.deserialize failed ({type(e).__name__}: {e})") from None
        if [(tuple(a.shape), np.dtype(a.dtype)) for a in exp.in_avals] != \
                [(tuple(v.shape), jax.dtypes.canonicalize_dtype(v.dtype)) for v in leaves] \
                or len(exp.out_avals) != n_leaves:
            raise _BadArtefact("exported signature differs from the call's or the skeleton's")
        return self._jit(exp.call, cache), skel

    def _load_or_build(self, cache: ProgramCache, key, leaves, treedef, static):
        try:
            folder = cache.programs_folder()  # refused (CacheFolderError) before anything in it is read
        except OSError as e:
            warnings.warn(f"{e.filename or cache.directory}: cache folder cannot be used ({e.strerror or e}); "
                          f"the program runs in-process", RuntimeWarning, stacklevel=3)
            folder = None
        path = None if folder is None else folder / f"{self.name}-{key}.jaxexport"
        if path is not None and os.path.lexists(path):
            try:
                return self._read(cache, path, key, leaves)
            except _BadArtefact as e:
                warnings.warn(f"{path}: {e}; rebuilt", RuntimeWarning, stacklevel=3)
            except Exception as e:  # anything else a bad file can provoke (e.g. JSON nested too deep)
                warnings.warn(f"{path}: unreadable ({type(e).__name__}: {e}); rebuilt", RuntimeWarning, stacklevel=3)
        box: dict = {}
        jitted = self._jit(self._flat_fn(treedef, static, box), cache)
        if path is None:
            jax.eval_shape(jitted, *leaves)
            return jitted, box["skel"]
        try:
            exp = jax.export.export(jitted)(*[jax.ShapeDtypeStruct(v.shape, v.dtype) for v in leaves])
        except Exception:  # not exportable (e.g. host callbacks): stay in-process
            jax.eval_shape(jitted, *leaves)
            return jitted, box["skel"]
        try:
            meta = {"format": _FORMAT, "name": self.name, "key": key, "output": _to_json(box["skel"])}
        except _NotJSON:  # an output the JSON skeleton cannot describe: stay in-process
            return jitted, box["skel"]
        data = _pack(meta, exp.serialize())
        try:
            atomic_write(path, lambda tmp: Path(tmp).write_bytes(data))
        except OSError as e:  # a read-only or full file system, a folder in the file's place: not cached
            warnings.warn(f"{path}: not written ({e.strerror or e}); the program runs in-process",
                          RuntimeWarning, stacklevel=3)
        return self._jit(exp.call, cache), box["skel"]

    def _jit(self, fn, cache: ProgramCache | None):
        options = supported_options(self.compiler_options, cache)
        return jax.jit(fn, compiler_options=options) if options else jax.jit(fn)

