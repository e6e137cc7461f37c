"""Program artefacts on disk (railsusp_jax._programs): jax.export's own serialisation and a JSON
skeleton behind a magic line and a checksum, no pickle; classes only by the rule of the module
docstring (an already imported equinox.Module of railsusp_jax with the same fields); a bad file
is reported and rebuilt; the cache is an explicit ProgramCache object whose folder is refused unless it is
the user's and nobody else can write it (the guard against planted files)."""

import hashlib
import json
import os
import pickle
import re
import sys
import warnings
from pathlib import Path

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest

from railsusp_jax import _programs
from railsusp_jax._programs import Program, ProgramCache, set_default_cache
from railsusp_jax.simulate import Simulation
from railsusp_jax.track import Track

PACKAGE = Path(_programs.__file__).resolve().parent
MAGIC = b"railsusp_jax program v1"

CALLS: list = []  # one entry per trace of the Python function


def _rich(x, *, label="t"):
    CALLS.append(label)
    track = Track(x, 2.0 * x, 0.25, label, (("source", "test"), ("n", 3), ("tags", ["a", None, True])))
    sim = Simulation(jnp.outer(x, x), x[:2], jnp.asarray(0.01), ("a", "b", "c"))
    return {"pair": (jnp.sum(x), None), "list": [x * 2.0, {"inner": x[0]}], "none": None,
            "track": track, "sim": sim}


def _check(out, x):
    assert type(out) is dict and list(out) == ["pair", "list", "none", "track", "sim"]
    assert type(out["pair"]) is tuple and out["pair"][1] is None
    np.testing.assert_allclose(out["pair"][0], float(np.sum(x)), rtol=1e-15)
    assert type(out["list"]) is list and type(out["list"][1]) is dict
    np.testing.assert_allclose(out["list"][0], 2.0 * x, rtol=1e-15)
    np.testing.assert_allclose(out["list"][1]["inner"], x[0], rtol=1e-15)
    assert out["none"] is None
    t = out["track"]
    assert type(t) is Track and t.n_valid is None
    np.testing.assert_allclose(t.distance, x, rtol=1e-15)
    np.testing.assert_allclose(t.lateral, 2.0 * x, rtol=1e-15)
    assert (t.spacing, t.name) == (0.25, "t") and type(t.spacing) is float
    assert t.provenance == (("source", "test"), ("n", 3), ("tags", ["a", None, True]))
    assert all(type(p) is tuple for p in t.provenance) and type(t.provenance[2][1]) is list
    s = out["sim"]
    assert type(s) is Simulation and s.outputs == ("a", "b", "c") and type(s.outputs) is tuple
    assert s.mask is None and s.speed is None
    np.testing.assert_allclose(s.y, np.outer(x, x), rtol=1e-15)
    np.testing.assert_allclose(s["b"], x[1] * x, rtol=1e-15)
    np.testing.assert_allclose(s.dt, 0.01, rtol=1e-15)


@pytest.fixture
def cache(tmp_path):
    old = set_default_cache(ProgramCache(tmp_path))
    yield tmp_path
    assert set_default_cache(old).directory == tmp_path


def _artefact(directory, name) -> Path:
    (path,) = (Path(directory) / "programs").glob(f"{name}-*.jaxexport")
    return path


def _unpack(data: bytes):
    """(meta, blob): the format read independently of the package."""
    magic, digest, rest = data.split(b"\n", 2)
    assert magic == MAGIC
    assert hashlib.sha256(rest).hexdigest().encode() == digest
    length, rest = rest.split(b"\n", 1)
    return json.loads(rest[: int(length)]), rest[int(length):]


def _pack(meta: dict, blob: bytes) -> bytes:
    js = json.dumps(meta).encode()
    rest = b"%d\n" % len(js) + js + blob
    return MAGIC + b"\n" + hashlib.sha256(rest).hexdigest().encode() + b"\n" + rest


def _module_nodes(node):
    """The module nodes of a JSON skeleton."""
    if node[0] == "module":
        yield node
        for p in node[3].values():
            if p[0] != "static":
                yield from _module_nodes(p)
    elif node[0] == "dict":
        for p in node[1].values():
            yield from _module_nodes(p)
    elif node[0] in ("list", "tuple"):
        for p in node[1]:
            yield from _module_nodes(p)


X = jnp.array([1.0, 2.0, 3.0])


def _exported(name):
    """A program exported to the current cache: (path, number of traces so far)."""
    out = Program(name, _rich)(X)
    _check(out, np.asarray(X))
    return _artefact(_programs.DEFAULT_CACHE.directory, name), len(CALLS)


# --- (a) no pickle ----------------------------------------------------------------------------

def test_no_pickle_in_the_package():
    hits = [str(f.relative_to(PACKAGE)) for f in sorted(PACKAGE.rglob("*.py")) if "pickle" in f.read_text()]
    assert not hits, f"pickle in {hits}"
    assert "pickle" not in vars(_programs) and not hasattr(_programs, "_STATE")


# --- (b) round trip ---------------------------------------------------------------------------

def test_round_trip_from_disk_without_tracing(cache):
    path, n = _exported("rt-rich")
    meta, blob = _unpack(path.read_bytes())
    assert meta["name"] == "rt-rich" and path.name == f"rt-rich-{meta['key']}.jaxexport"
    classes = {(m[1], m[2]) for m in _module_nodes(meta["output"])}
    assert classes == {(Track.__module__, "Track"), (Simulation.__module__, "Simulation")}
    assert jax.export.deserialize(bytearray(blob)).out_avals  # the blob is jax.export's own
    fresh = Program("rt-rich", _rich)  # another process: empty memo
    assert not fresh._memo
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = fresh(X)
    assert len(CALLS) == n, "the fresh program traced the function instead of loading the artefact"
    _check(out, np.asarray(X))
    _check(fresh(X), np.asarray(X))  # from its memo now
    assert len(CALLS) == n


def test_memo_is_keyed_by_the_cache_directory(tmp_path):
    a, b = tmp_path / "a", tmp_path / "b"
    old = set_default_cache(ProgramCache(a))
    try:
        prog = Program("rt-switch", _rich)
        prog(X)
        assert _artefact(a, "rt-switch").exists()
        set_default_cache(ProgramCache(b))
        _check(prog(X), np.asarray(X))
        assert _artefact(b, "rt-switch").exists(), "served from the memo of another cache"
        set_default_cache(ProgramCache(None))
        n = len(CALLS)
        _check(prog(X), np.asarray(X))
        assert len(CALLS) == n + 1  # in-process: traced (jit), nothing read from a or b
    finally:
        set_default_cache(old)


class _LocalModule(eqx.Module):  # a class outside railsusp_jax: fine in-process, never on disk
    a: jnp.ndarray
    tag: str = eqx.field(static=True)


@pytest.mark.parametrize("fn", [
    lambda x: {1: x},  # a dict key JSON has no place for
    lambda x: _LocalModule(x, "local"),  # a class outside the rule
    lambda x: Track(x, x, 0.5, "t", (("k", b"bytes"),)),  # a static value JSON cannot hold
    lambda x: Track(x, x, 0.5, "t", frozenset({"k"})),  # nor this one
], ids=["int-key", "local-class", "bytes-static", "frozenset-static"])
def test_outputs_json_cannot_describe_stay_in_process(cache, fn):
    prog = Program("rt-nojson", fn)
    out = prog(X)
    assert not list(cache.rglob("rt-nojson-*")), "exported an output the JSON skeleton cannot describe"
    ref = fn(X)
    assert type(out) is type(ref)
    for o, r in zip(jax.tree_util.tree_leaves(out), jax.tree_util.tree_leaves(ref)):
        np.testing.assert_allclose(o, r, rtol=1e-15)
    assert jax.tree_util.tree_structure(out) == jax.tree_util.tree_structure(ref)


# --- (c) planted files ------------------------------------------------------------------------

def _unimported_package_module():
    for f in sorted(PACKAGE.rglob("*.py")):
        parts = f.relative_to(PACKAGE.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        if name not in sys.modules:
            return name
    pytest.skip("every railsusp_jax module is imported")


def _plant_class(module, qualname):
    def mutate(meta):
        node = next(m for m in _module_nodes(meta["output"]) if m[2] == "Track")
        node[1], node[2] = module, qualname
    return mutate


def _plant_fields(meta):
    node = next(m for m in _module_nodes(meta["output"]) if m[2] == "Track")
    node[3]["__class__"] = node[3].pop("name")


def _plant_static(meta):
    node = next(m for m in _module_nodes(meta["output"]) if m[2] == "Track")
    node[3]["lateral"] = ["static", 1.0]


PLANTS = {
    "os.system": (_plant_class("os", "system"), "outside railsusp_jax"),
    "builtins.eval": (_plant_class("builtins", "eval"), "outside railsusp_jax"),
    "stdlib-not-imported": (_plant_class("tabnanny", "NannyNag"), "outside railsusp_jax"),
    "package-not-imported": (None, "is not imported"),
    "package-non-module-class": (_plant_class("railsusp_jax._programs", "ProgramCache"), "not an equinox.Module"),
    "package-attribute-path": (_plant_class("railsusp_jax.track._track", "Track.__init__.__globals__"),
                               "not an equinox.Module"),
    "package-alias": (_plant_class("railsusp_jax.track", "Track"), "another name"),
    "field-names": (_plant_fields, "fields of"),
    "static-field": (_plant_static, "fields of"),
}


@pytest.mark.parametrize("plant", list(PLANTS))
def test_planted_file_is_refused_reported_and_rebuilt(cache, plant):
    mutate, why = PLANTS[plant]
    watched = None
    if plant == "package-not-imported":
        watched = _unimported_package_module()
        mutate = _plant_class(watched, "Planted")
    elif plant == "stdlib-not-imported":
        watched = "tabnanny"
        if watched in sys.modules:
            pytest.skip("tabnanny is imported")
    path, n = _exported(f"rt-plant-{plant}")
    meta, blob = _unpack(path.read_bytes())
    mutate(meta)
    path.write_bytes(_pack(meta, blob))  # a valid digest: only the content is wrong
    with pytest.warns(RuntimeWarning, match=re.escape(str(path)) + ".*" + re.escape(why) + ".*rebuilt"):
        out = Program(path.name.rsplit("-", 1)[0], _rich)(X)
    _check(out, np.asarray(X))
    assert len(CALLS) == n + 1  # rebuilt from the function
    if watched is not None:
        assert watched not in sys.modules, f"{watched} was imported because a file named it"
    meta, _ = _unpack(path.read_bytes())  # rewritten: the real classes again
    assert {m[2] for m in _module_nodes(meta["output"])} == {"Track", "Simulation"}


# --- (d) corruption ---------------------------------------------------------------------------

@pytest.mark.parametrize("where", ["blob", "json", "magic", "digest", "truncated", "empty"])
def test_corrupted_file_is_reported_and_rebuilt(cache, where):
    path, n = _exported(f"rt-corrupt-{where}")
    data = bytearray(path.read_bytes())
    if where == "blob":
        data[-10] ^= 0x01
    elif where == "json":
        data[data.index(b'"output"') + 3] ^= 0x20
    elif where == "magic":
        data[2] ^= 0x20
    elif where == "digest":
        data[len(MAGIC) + 5] = ord("0") if data[len(MAGIC) + 5] != ord("0") else ord("1")
    elif where == "truncated":
        data = data[: len(data) // 2]
    else:
        data = bytearray()
    path.write_bytes(bytes(data))
    name = path.name.rsplit("-", 1)[0]
    with pytest.warns(RuntimeWarning, match=re.escape(str(path)) + ".*rebuilt"):
        _check(Program(name, _rich)(X), np.asarray(X))
    assert len(CALLS) == n + 1
    _unpack(path.read_bytes())  # valid again
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        _check(Program(name, _rich)(X), np.asarray(X))  # and read back without a warning
    assert len(CALLS) == n + 1


def test_tampered_json_with_a_valid_digest_is_caught_by_the_signature_check(cache):
    path, n = _exported("rt-tamper")
    meta, blob = _unpack(path.read_bytes())
    meta["output"][1]["pair"][1][1] = ["array"]  # None -> a leaf: one more than the export returns
    path.write_bytes(_pack(meta, blob))
    with pytest.warns(RuntimeWarning, match=re.escape(str(path)) + ".*signature.*rebuilt"):
        _check(Program("rt-tamper", _rich)(X), np.asarray(X))
    assert len(CALLS) == n + 1


def test_json_nested_too_deep_is_reported_and_rebuilt(cache):
    path, n = _exported("rt-deep")
    _, blob = _unpack(path.read_bytes())
    js = b"[" * 100_000 + b"]" * 100_000  # a RecursionError in json.loads
    rest = b"%d\n" % len(js) + js + blob
    path.write_bytes(MAGIC + b"\n" + hashlib.sha256(rest).hexdigest().encode() + b"\n" + rest)
    with pytest.warns(RuntimeWarning, match=re.escape(str(path)) + ".*RecursionError.*rebuilt"):
        _check(Program("rt-deep", _rich)(X), np.asarray(X))
    assert len(CALLS) == n + 1
    _unpack(path.read_bytes())


# --- (e) the old pickle format ----------------------------------------------------------------

RAN: list = []


def _ran():
    RAN.append(1)
    return 0


class _Payload:
    def __reduce__(self):  # what a planted pickle would run on pickle.loads
        return (_ran, ())


def test_old_pickle_file_is_reported_rebuilt_and_never_unpickled(cache):
    path, n = _exported("rt-pickle")
    path.write_bytes(pickle.dumps((b"blob", _Payload(), ("leaf",))))
    assert pickle.loads(path.read_bytes()) and RAN == [1]  # the payload does run when unpickled
    RAN.clear()
    with pytest.warns(RuntimeWarning, match=re.escape(str(path)) + ".*magic.*rebuilt"):
        _check(Program("rt-pickle", _rich)(X), np.asarray(X))
    assert RAN == [] and len(CALLS) == n + 1
    _unpack(path.read_bytes())
    assert "pickle" not in vars(_programs)


# --- the cache object -------------------------------------------------------------------------

def test_program_cache_holds_its_state():
    c = ProgramCache()
    assert c.directory is None and c.options == {} and c.source is None
    assert c.supported_options({"xla_railsusp_other_no_such_option": True}) == {}
    assert c.options == {("xla_railsusp_other_no_such_option", True): False}
    assert ("xla_railsusp_other_no_such_option", True) not in _programs.DEFAULT_CACHE.options
    assert len(c.source_hash()) == 64 and c.source == c.source_hash()
    assert ProgramCache("x").directory == Path("x")
    with pytest.raises(TypeError):
        set_default_cache("/tmp/somewhere")
    old = set_default_cache(c)
    try:
        assert _programs.DEFAULT_CACHE is c
    finally:
        assert set_default_cache(old) is c


# --- (f) the cache folder -----------------------------------------------------------------------
# The guard against planted files (the checksum only detects corruption): a folder that is not the
# user's or that group or others can write is refused before anything in it is read.

def _mode(p) -> int:
    return os.stat(p).st_mode & 0o7777


def _use(directory):
    """A fresh program's call with ``ProgramCache(directory)`` as the default cache."""
    old = set_default_cache(ProgramCache(directory))
    try:
        return Program("rt-folder", _rich)(X)
    finally:
        set_default_cache(old)


@pytest.mark.parametrize("where,mode", [("folder", 0o777), ("folder", 0o720), ("folder", 0o702), ("folder", 0o1777),
                                        ("programs", 0o777)], ids=["0777", "0720", "0702", "sticky", "programs-0777"])
def test_a_folder_writable_by_others_is_refused(tmp_path, where, mode):
    d = tmp_path / "cache"
    _use(d)  # a good cache first: the artefact is there
    (artefact,) = (d / "programs").glob("rt-folder-*.jaxexport")
    artefact.write_bytes(pickle.dumps(_Payload()))  # what someone who can write there plants
    bad = d if where == "folder" else d / "programs"
    os.chmod(bad, mode)
    n = len(CALLS)
    for _ in range(2):  # refused on every use, not once
        with pytest.raises(ValueError, match=re.escape(f"{bad} is writable by") + ".*" + re.escape(f"chmod 700 {bad}")):
            _use(d)
    assert RAN == [] and len(CALLS) == n and _mode(bad) == mode  # nothing read, nothing built, no chmod
    assert ProgramCache(d).directory == d  # constructing it checks nothing


def test_a_folder_owned_by_someone_else_is_refused(tmp_path, monkeypatch):
    d = tmp_path / "cache"
    d.mkdir(mode=0o700)
    me = os.geteuid()
    monkeypatch.setattr(os, "geteuid", lambda: me + 1)
    with pytest.raises(_programs.CacheFolderError, match=re.escape(f"cache folder {d} is owned by user id {me}")):
        _use(d)
    assert not (d / "programs").exists()


def test_a_symlink_owned_by_someone_else_is_refused(tmp_path, monkeypatch):
    real = tmp_path / "real"
    real.mkdir(mode=0o700)
    link = tmp_path / "link"
    link.symlink_to(real)
    _use(link)  # a link of the user's to a folder of the user's: fine
    me = os.geteuid()
    lstat = os.lstat

    def foreign_link(p, *a, **k):  # the link (not the folder it names) belongs to user me + 1
        st = lstat(p, *a, **k)
        return os.stat_result((st[0], *st[1:4], me + 1, *st[5:])) if Path(p) == link else st
    monkeypatch.setattr(os, "lstat", foreign_link)
    with pytest.raises(ValueError, match=re.escape(f"{link} is a symbolic link owned by user id {me + 1}")):
        _use(link)


@pytest.mark.parametrize("umask", [0o022, 0o000, 0o077])
def test_missing_folders_are_created_0700(tmp_path, umask):
    d = tmp_path / "a" / "b" / "cache"
    old = os.umask(umask)
    try:
        _check(_use(d), np.asarray(X))
    finally:
        os.umask(old)
    assert _mode(d) == 0o700 and _mode(d / "programs") == 0o700
    assert _mode(tmp_path / "a") == 0o777 & ~umask  # parents: the usual mode
    (artefact,) = (d / "programs").glob("rt-folder-*.jaxexport")
    assert _mode(artefact) == 0o666 & ~umask


def test_a_file_in_the_folders_place_is_refused(tmp_path):
    (tmp_path / "cache").write_text("x\n")
    with pytest.raises(ValueError, match=re.escape(f"cache folder {tmp_path / 'cache'} is not a folder")):
        _use(tmp_path / "cache")
    (tmp_path / "ok" / "programs").parent.mkdir(mode=0o700)
    (tmp_path / "ok" / "programs").write_text("x\n")
    with pytest.raises(ValueError, match=re.escape(f"programs folder {tmp_path / 'ok' / 'programs'} is not a folder")):
        _use(tmp_path / "ok")


def test_a_folder_that_cannot_be_made_warns_and_runs_in_process(tmp_path):
    (tmp_path / "file").write_text("x\n")
    n = len(CALLS)
    with pytest.warns(RuntimeWarning, match="cache folder cannot be used.*runs in-process"):
        _check(_use(tmp_path / "file" / "cache"), np.asarray(X))
    assert len(CALLS) == n + 1


def test_an_artefact_that_cannot_be_written_warns_and_runs_in_process(cache, monkeypatch):
    def read_only(path, write, suffix=".tmp"):
        raise OSError(30, "Read-only file system", str(path))
    monkeypatch.setattr(_programs, "atomic_write", read_only)
    with pytest.warns(RuntimeWarning, match="rt-readonly-.*not written \\(Read-only file system\\)"):
        _check(Program("rt-readonly", _rich)(X), np.asarray(X))
    assert not list((cache / "programs").glob("rt-readonly-*"))


# --- (g) odd files in the artefact's place ------------------------------------------------------

def _plant_odd(path, kind):
    path.unlink()
    if kind == "directory":
        path.mkdir()
    elif kind == "fifo":
        os.mkfifo(path)  # reading it would block for ever
    elif kind == "symlink-to-device":
        path.symlink_to("/dev/zero")  # reading it would never end
    elif kind == "dangling-symlink":
        path.symlink_to(path.parent / "nowhere")
    elif kind == "huge":
        with open(path, "wb") as f:
            f.truncate(_programs.MAX_ARTEFACT_BYTES + 1)  # sparse: no disk space, no read


ODD = {"directory": "not a regular file", "fifo": "not a regular file", "symlink-to-device": "not a regular file",
       "dangling-symlink": "unreadable", "huge": "too large"}


@pytest.mark.parametrize("kind", list(ODD))
def test_an_odd_file_is_reported_never_read_and_the_program_rebuilt(cache, kind):
    path, n = _exported(f"rt-odd-{kind}")
    _plant_odd(path, kind)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        _check(Program(f"rt-odd-{kind}", _rich)(X), np.asarray(X))
    got = [str(w.message) for w in caught if str(path) in str(w.message)]
    assert got and got[0].startswith(f"{path}: {ODD[kind]}") and got[0].endswith("rebuilt"), got
    assert len(CALLS) == n + 1
    if kind == "directory":  # the folder stays: the program runs in-process, and says so
        assert len(got) == 2 and "not written" in got[1] and path.is_dir()
    else:  # replaced (a link itself, not what it names) by a good artefact
        assert len(got) == 1 and path.is_file() and not path.is_symlink()
        _unpack(path.read_bytes())
