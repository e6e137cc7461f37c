"""Compilation census (#29 item 1): every XLA compilation of one job - which program, its argument shapes, seconds.

    .venv/bin/python benchmarks/compiles.py [--json OUT.json] [--top 25] -- railsusp reproduce --quick --out DIR
    .venv/bin/python benchmarks/compiles.py [--json OUT.json] -- pytest -q -m "not slow" tests/design

The job runs in this process (``railsusp ...`` through ``railsusp_jax.cli.main``; ``pytest ...`` through
``pytest.main``, one process, no xdist: each compilation is attributed to the test file that triggered it) with
JAX's compile log on (``jax_log_compiles``), read from JAX's own log records: "Compiling NAME with global shapes
and types ..." and "Finished XLA compilation of NAME in S sec". A persistent-cache hit is not an XLA
compilation and is counted apart (JAX's monitoring event ``/jax/compilation_cache/cache_hits`` inside the timed
compile); tracing and lowering seconds are summed from their own log records. Set
``RAILSUSP_CACHE_DIR`` to a new folder for a cold census.

The report: totals (compilations, compile seconds, wall seconds), then per program (the jitted function's name)
its compilations, distinct shape signatures and seconds, largest first (a compilation inside a call of one of
the package's ``Program`` s is named with it: ``jit(call) in Program 'codesign_jacobian'``); for pytest also per
test file.
"""

from __future__ import annotations

import argparse
import collections
import json
import logging
import re
import sys
import time

COMPILING = re.compile(r"Compiling (?P<name>\S+) with global shapes and types (?P<shapes>.*?)\. Argument mapping")
FINISHED = re.compile(r"Finished XLA compilation of (?P<name>\S+) in (?P<s>[0-9.eE+-]+) sec")
TRACED = re.compile(r"Finished tracing (?P<name>\S+) for jit in (?P<s>[0-9.eE+-]+) sec")
LOWERED = re.compile(r"Finished jaxpr to MLIR module conversion (?P<name>\S+) in (?P<s>[0-9.eE+-]+) sec")


class Census(logging.Handler):
    """Collects (program, shapes, seconds, where) of every XLA compilation from JAX's log records."""

    def __init__(self):
        super().__init__(level=logging.DEBUG)
        self.rows, self.pending, self.where, self.hit_pending, self.inside = [], [], "-", False, []
        self.tracing_s = self.lowering_s = 0.0

    def emit(self, record):
        msg = record.getMessage()
        m = COMPILING.search(msg)
        if m:  # lowering: the compilation that follows in this thread is this module's
            self.pending.append(m["shapes"])
            return
        for rx, attr in ((TRACED, "tracing_s"), (LOWERED, "lowering_s")):
            m = rx.search(msg)
            if m:
                setattr(self, attr, getattr(self, attr) + float(m["s"]))
                return
        m = FINISHED.search(msg)
        if m:
            name = m["name"] if not self.inside else f"{m['name']} in Program {self.inside[-1]!r}"
            self.rows.append({"program": name, "shapes": self.pending.pop() if self.pending else "?",
                              "seconds": float(m["s"]), "where": self.where, "cache_hit": self.hit_pending})
            self.hit_pending = False

    def hit(self, event, *args, **kwargs):
        if event == "/jax/compilation_cache/cache_hits":  # inside the timed compile_or_get_cached
            self.hit_pending = True


def install() -> Census:
    import jax
    from jax import monitoring

    census = Census()
    jax.config.update("jax_log_compiles", True)
    for name in ("jax._src.interpreters.pxla", "jax._src.dispatch", "jax._src.compiler"):
        log = logging.getLogger(name)
        log.addHandler(census)
        log.setLevel(logging.DEBUG)
        log.propagate = False  # the census reads them; the job's stderr is not flooded
    monitoring.register_event_listener(census.hit)
    from railsusp_jax import _programs

    call = _programs.Program.__call__

    def labelled(self, *args, **static):  # names the package's Program whose call compiles
        census.inside.append(self.name)
        try:
            return call(self, *args, **static)
        finally:
            census.inside.pop()

    _programs.Program.__call__ = labelled
    return census


class _Where:
    """A pytest plugin that tells the census which test file runs."""

    def __init__(self, census):
        self.census = census

    def pytest_runtest_setup(self, item):
        self.census.where = item.nodeid.split("::")[0]


def run_job(argv: list, census: Census) -> int:
    if argv and argv[0] == "railsusp":
        from railsusp_jax.cli import main

        return main(argv[1:])
    if argv and argv[0] == "pytest":
        import pytest

        return int(pytest.main(["-p", "no:xdist", *argv[1:]], plugins=[_Where(census)]))
    raise SystemExit(f"compiles.py: the job is `railsusp ...` or `pytest ...`, got {' '.join(argv)!r}")


def summary(census: Census, wall: float, rc: int, argv: list) -> dict:
    per = collections.defaultdict(lambda: {"compilations": 0, "seconds": 0.0, "shapes": set()})
    files = collections.defaultdict(lambda: {"compilations": 0, "seconds": 0.0})
    compiled = [r for r in census.rows if not r["cache_hit"]]
    for r in compiled:
        p = per[r["program"]]
        p["compilations"] += 1
        p["seconds"] += r["seconds"]
        p["shapes"].add(r["shapes"])
        files[r["where"]]["compilations"] += 1
        files[r["where"]]["seconds"] += r["seconds"]
    programs = sorted(({"program": k, "compilations": v["compilations"], "distinct_shapes": len(v["shapes"]),
                        "seconds": v["seconds"]} for k, v in per.items()), key=lambda d: -d["seconds"])
    hits = [r for r in census.rows if r["cache_hit"]]
    return {"job": " ".join(argv), "rc": rc, "wall_s": wall, "compilations": len(compiled),
            "compile_s": sum(r["seconds"] for r in compiled), "tracing_s": census.tracing_s,
            "lowering_s": census.lowering_s, "persistent_cache_hits": len(hits),
            "cache_hit_s": sum(r["seconds"] for r in hits), "programs": programs,
            "files": sorted(({"file": k, **v} for k, v in files.items()), key=lambda d: -d["seconds"])}


def table(res: dict, top: int) -> str:
    out = [f"job: {res['job']} (rc {res['rc']})",
           f"wall {res['wall_s']:.1f} s; {res['compilations']} XLA compilations, {res['compile_s']:.1f} s; tracing "
           f"{res['tracing_s']:.1f} s, lowering {res['lowering_s']:.1f} s; {res['persistent_cache_hits']} "
           f"persistent-cache hits ({res['cache_hit_s']:.1f} s)", "",
           "| program | compilations | distinct shapes | seconds |", "|---|---|---|---|"]
    out += [f"| `{p['program']}` | {p['compilations']} | {p['distinct_shapes']} | {p['seconds']:.1f} |"
            for p in res["programs"][:top]]
    if len(res["files"]) > 1:
        out += ["", "| test file | compilations | seconds |", "|---|---|---|"]
        out += [f"| {f['file']} | {f['compilations']} | {f['seconds']:.1f} |" for f in res["files"][:top]]
    return "\n".join(out)


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--" not in argv:
        raise SystemExit(__doc__)
    i = argv.index("--")
    ap = argparse.ArgumentParser(description="compilation census of one job")
    ap.add_argument("--json", default=None, help="write the census as JSON here")
    ap.add_argument("--top", type=int, default=25, help="rows of each table")
    args = ap.parse_args(argv[:i])
    job = argv[i + 1:]
    census = install()
    t0 = time.perf_counter()
    try:
        rc = run_job(job, census)
    except KeyboardInterrupt:
        print("compiles.py: interrupted", file=sys.stderr)
        return 130
    res = summary(census, time.perf_counter() - t0, rc, job)
    print(table(res, args.top), file=sys.stderr)
    if args.json:
        with open(args.json, "w", encoding="utf-8") as f:
            json.dump(res, f, indent=1)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
