"""``railsusp reproduce``: run the registered experiments.

The experiments live in the repository's top-level ``experiments/`` folder, shipped in
the wheel as ``railsusp_jax._data.experiments`` (so an installed package finds them from
any directory). Each experiment module defines ``NAME``, ``TITLE`` and
``run(out_dir, quick, progress)`` returning ``{"markdown": str, "data": dict, "summary": dict}``
(an experiment whose ``run`` also takes ``summaries`` receives the summaries of those run before
it: the predictions table); it writes its own CSV/JSON/PNG files into ``out_dir``. ``report.md`` collects the markdown
of all experiments, our numbers beside the paper's. Files are written atomically; a folder holding an
earlier reproduction is refused unless ``force`` (which replaces it only when the new one finishes).
"""

from __future__ import annotations

import importlib
import importlib.resources
import inspect
import sys
import time
from pathlib import Path

from .._outdir import output_folder
from ._report import atomic_write_text, save_json

EXPERIMENTS_PACKAGE = "railsusp_jax._data.experiments"
#: run order (dependency order of the paper's sections)
REGISTRY = ["tracks", "table1", "table2", "fig3", "fig4", "fig6", "fig7", "section6", "comfort_spectral", "optimised",
            "journey", "robust_journeys", "predictions"]


def load_experiment(name: str):
    if name not in available():
        raise ValueError(f"experiment {name!r} not found; available: {available()}")
    return importlib.import_module(f"{EXPERIMENTS_PACKAGE}.{name}")


def available() -> list[str]:
    files = importlib.resources.files(EXPERIMENTS_PACKAGE)
    return [n for n in REGISTRY if files.joinpath(f"{n}.py").is_file()]


#: the entries of the output folder (one folder per experiment): one run at a time; ``force`` replaces
#: an earlier reproduction only when the new one finishes (:mod:`railsusp_jax._outdir`)
REPRODUCE_FILES = ("report.md", "summary.json", *REGISTRY)


def main(out: str = "reproduce_out", quick: bool = False, only: list[str] | None = None, force: bool = False,
         inputs: dict | None = None) -> int:
    """Run the experiments ``only`` (default all) into ``out``; ``inputs``: the command's inputs echo, kept as
    summary.json's ``"inputs"``."""
    names = available()
    if only:
        bad = sorted(set(only) - set(names))
        if bad:
            raise ValueError(f"unknown experiment(s) {bad}; available: {names}")
        names = [n for n in names if n in only]
    t_all = time.time()
    with output_folder(out, entries=REPRODUCE_FILES, what="reproduction", force=force,
                       finished="report.md") as out_dir:
        _run_all(out_dir, names, quick, inputs)
    print(f"report: {Path(out) / 'report.md'} ({time.time() - t_all:.1f} s)", file=sys.stderr)
    return 0


def _run_all(out_dir: Path, names: list[str], quick: bool, inputs: dict | None = None) -> None:
    sections = [
        "# railsusp_jax reproduction report\n",
        "Paper: Wang, Mei, Zhang, Li, *Self-powered Active Lateral Secondary Suspension for Railway Vehicles*.\n",
        "**Tracks are synthetic stand-ins** for the paper's non-public measured Paddington-Bristol sections, "
        "calibrated to the paper's passive ride (Table I) and self-powering threshold (Table II) - see the "
        "first section; everything else (Tables III-IV, Figs 3-9) is a prediction, summarised in the last "
        "section beside the paper.\n",
        f"Mode: {'quick (reduced grids)' if quick else 'full'}.\n",
    ]
    summary = {}
    for k, name in enumerate(names, 1):
        mod = load_experiment(name)
        t0 = time.time()
        print(f"[{k}/{len(names)}] {name}: {mod.TITLE} ...", file=sys.stderr, flush=True)

        def progress(msg, _name=name):
            print(f"    {_name}: {msg}", file=sys.stderr, flush=True)

        kwargs = {"summaries": summary} if "summaries" in inspect.signature(mod.run).parameters else {}
        res = mod.run(out_dir / name, quick=quick, progress=progress, **kwargs)
        dt = time.time() - t0
        print(f"[{k}/{len(names)}] {name}: done in {dt:.1f} s", file=sys.stderr, flush=True)
        sections.append(f"\n## {mod.TITLE}\n\n{res['markdown']}\n\n_({name}: {dt:.1f} s; files in `{name}/`)_\n")
        summary[name] = {"seconds": dt, **res.get("summary", {})}
    atomic_write_text(out_dir / "report.md", "\n".join(sections))
    if inputs is not None:
        summary["inputs"] = inputs
    save_json(out_dir / "summary.json", summary)
