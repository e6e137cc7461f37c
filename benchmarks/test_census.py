"""Test-id census (#29 item 3): every test id of a tier and the assertions of every test file, to compare two
commits ("nothing dropped").

    .venv/bin/python benchmarks/test_census.py [--tier "not slow"] --json OUT.json      # this checkout
    .venv/bin/python benchmarks/test_census.py --compare BEFORE.json AFTER.json

The ids come from ``pytest --collect-only -q -m TIER`` (run from the checkout's root, so a worktree of another
commit is censused with its own tests and package: ``PYTHONPATH=<worktree>``); the assertions are counted in each
test file's syntax tree: ``assert`` statements, ``pytest.raises`` / ``pytest.warns`` / ``pytest.approx`` uses and
``np.testing.assert_*`` calls. ``--compare`` lists the ids removed and added and the files whose count of
assertions fell; it exits 1 where an id was removed (each needs a named replacement in the issue's note).
"""

from __future__ import annotations

import argparse
import ast
import json
import subprocess
import sys
from pathlib import Path

ROOT = Path.cwd()


def assertions(path: Path) -> int:
    """Assertions in one test file (its syntax tree)."""
    n = 0
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Assert):
            n += 1
        elif isinstance(node, ast.Call):
            f = node.func
            name = f.attr if isinstance(f, ast.Attribute) else getattr(f, "id", "")
            if name in ("raises", "warns", "approx") or name.startswith("assert_"):
                n += 1
    return n


def census(tier: str) -> dict:
    out = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-m", tier, "-p", "no:cacheprovider"],
                         capture_output=True, text=True, cwd=ROOT)
    ids = sorted(line for line in out.stdout.splitlines() if "::" in line)
    files = sorted({i.split("::")[0] for i in ids})
    return {"tier": tier, "ids": ids, "assertions": {f: assertions(ROOT / f) for f in files}}


def compare(before: dict, after: dict) -> int:
    removed = sorted(set(before["ids"]) - set(after["ids"]))
    added = sorted(set(after["ids"]) - set(before["ids"]))
    fell = {f: (n, after["assertions"].get(f, 0)) for f, n in before["assertions"].items()
            if after["assertions"].get(f, 0) < n}
    print(f"test ids: {len(before['ids'])} -> {len(after['ids'])} ({len(removed)} removed, {len(added)} added)")
    for i in removed:
        print(f"  removed {i}")
    for i in added:
        print(f"  added   {i}")
    print(f"assertions: {sum(before['assertions'].values())} -> {sum(after['assertions'].values())}")
    for f, (a, b) in fell.items():
        print(f"  fewer in {f}: {a} -> {b}")
    return 1 if removed else 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tier", default="not slow", help='pytest -m expression (default "not slow")')
    ap.add_argument("--json", type=Path, help="write this checkout's census here")
    ap.add_argument("--compare", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    a = ap.parse_args(argv)
    if a.compare:
        return compare(*(json.loads(p.read_text()) for p in a.compare))
    c = census(a.tier)
    text = json.dumps(c, indent=1)
    if a.json:
        a.json.write_text(text)
    print(f"{len(c['ids'])} test ids, {sum(c['assertions'].values())} assertions in {len(c['assertions'])} files",
          file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
