"""``railsusp reproduce``: run the registered experiments of ``experiments/``.

Each experiment module defines ``NAME``, ``TITLE`` and ``run(out_dir, quick, progress)``
returning ``{"markdown": str, "data": dict}``; it writes its own CSV/JSON/PNG files
into ``out_dir``. ``report.md`` collects the markdown of all experiments, our
numbers beside the paper's. Files are written atomically (temp + rename).
"""

from __future__ import annotations

import importlib.util
import sys
import time
from pathlib import Path

from .fileio import atomic_write_text, save_json  # noqa: F401  (re-exported for experiments)
from .track import track_dir

EXPERIMENTS_DIR = track_dir().parent / "experiments"
#: run order (dependency order of the paper's sections)
REGISTRY = ["table1", "table2", "fig3", "fig4", "fig6", "fig7", "section6", "comfort_spectral", "optimised"]


def load_experiment(name: str):
    f = EXPERIMENTS_DIR / f"{name}.py"
    if not f.exists():
        raise ValueError(f"experiment {name!r} not found at {f}")
    if str(EXPERIMENTS_DIR.parent) not in sys.path:
        sys.path.insert(0, str(EXPERIMENTS_DIR.parent))
    spec = importlib.util.spec_from_file_location(f"experiments.{name}", f)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def available() -> list[str]:
    return [n for n in REGISTRY if (EXPERIMENTS_DIR / f"{n}.py").exists()]


def main(out: str = "reproduce_out", quick: bool = False, only: list[str] | None = None) -> int:
    out_dir = Path(out)
    names = available()
    if only:
        bad = sorted(set(only) - set(names))
        if bad:
            raise ValueError(f"unknown experiment(s) {bad}; available: {names}")
        names = [n for n in names if n in only]
    sections = [
        "# railsusp_jax reproduction report\n",
        "Paper: Wang, Mei, Zhang, Li, *Self-powered Active Lateral Secondary Suspension for Railway Vehicles*.\n",
        "**Tracks are synthetic stand-ins** for the paper's non-public measured Paddington-Bristol sections "
        "(see `tracks/`): agreement is judged on ratios and trends, not on absolute energies.\n",
        f"Mode: {'quick (reduced grids)' if quick else 'full'}.\n",
    ]
    summary = {}
    t_all = time.time()
    for k, name in enumerate(names, 1):
        mod = load_experiment(name)
        t0 = time.time()
        print(f"[{k}/{len(names)}] {name}: {mod.TITLE} ...", file=sys.stderr, flush=True)

        def progress(msg, _name=name):
            print(f"    {_name}: {msg}", file=sys.stderr, flush=True)

        res = mod.run(out_dir / name, quick=quick, progress=progress)
        dt = time.time() - t0
        print(f"[{k}/{len(names)}] {name}: done in {dt:.1f} s", file=sys.stderr, flush=True)
        sections.append(f"\n## {mod.TITLE}\n\n{res['markdown']}\n\n_({name}: {dt:.1f} s; files in `{name}/`)_\n")
        summary[name] = {"seconds": dt, **res.get("summary", {})}
    atomic_write_text(out_dir / "report.md", "\n".join(sections))
    save_json(out_dir / "summary.json", summary)
    print(f"report: {out_dir / 'report.md'} ({time.time() - t_all:.1f} s)", file=sys.stderr)
    return 0
