"""Multi-process / multi-host sweeps on JAX's distributed runtime.

Launch recipe (one command per process, same arguments, any hosts that reach the
coordinator; here two processes on one machine):

    railsusp sweep rho4=1e-11:1e-10:16:log --track section1 --out OUT \\
        --coordinator 127.0.0.1:12355 --num-processes 2 --process-id 0 &
    railsusp sweep rho4=1e-11:1e-10:16:log --track section1 --out OUT \\
        --coordinator 127.0.0.1:12355 --num-processes 2 --process-id 1

``jax.distributed.initialize`` connects the processes; each evaluates every
``num_processes``-th simulated design (its ``jax.process_index()`` slice) on its local
devices (sharded over them when there are several) and writes ``OUT/part-<i>.json``;
process 0 waits for all parts and writes the merged ``sweep.json`` / ``sweep.csv``.
OUT must be a folder every process can write (a shared file system across hosts).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import jax

from .._fileio import save_json


def initialize(coordinator: str, num_processes: int, process_id: int) -> tuple[int, int]:
    jax.distributed.initialize(coordinator_address=coordinator, num_processes=num_processes,
                               process_id=process_id)
    return jax.process_index(), jax.process_count()


def write_part(out_dir, index: int, result: dict) -> Path:
    return save_json(Path(out_dir) / f"part-{index}.json", result)


def merge_parts(out_dir, count: int, timeout_s: float = 600.0) -> dict:
    """Wait for part-0..count-1 and merge their rows (sorted by design index)."""
    out_dir = Path(out_dir)
    t0 = time.time()
    files = [out_dir / f"part-{i}.json" for i in range(count)]
    while not all(f.exists() for f in files):
        if time.time() - t0 > timeout_s:
            missing = [str(f) for f in files if not f.exists()]
            raise TimeoutError(f"distributed sweep: parts missing after {timeout_s:.0f} s: {missing}")
        time.sleep(0.2)
    parts = [json.loads(f.read_text()) for f in files]
    merged = dict(parts[0])
    merged["rows"] = sorted((r for p in parts for r in p["rows"]),
                            key=lambda r: (r["design_index"], r.get("eta", 0), r.get("mu", 0)))
    merged["simulated_designs"] = sum(p["simulated_designs"] for p in parts)
    merged["processes"] = count
    return merged
