"""JAX's persistent compilation cache for the command line.

Compiling the Riccati solve and the FOH scan costs seconds, running them
milliseconds. The CLI stores compiled programs in ``$RAILSUSP_CACHE_DIR``
(default ``~/.cache/railsusp_jax/jax``) so that a second run of the same shapes
starts from the cache, and exported programs (``railsusp_jax._programs``) in its
``programs`` folder, so that it does not trace them either. ``RAILSUSP_CACHE_DIR=off``
disables both.
"""

from __future__ import annotations

import os
from pathlib import Path

import jax

from .. import _programs


def enable_compilation_cache() -> str | None:
    d = os.environ.get("RAILSUSP_CACHE_DIR", str(Path.home() / ".cache" / "railsusp_jax" / "jax"))
    if d.lower() == "off":
        return None
    try:
        Path(d).mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    jax.config.update("jax_compilation_cache_dir", d)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    if _programs.DEFAULT_CACHE.directory != Path(d):  # the same folder: keep its source hash and probes
        _programs.set_default_cache(_programs.ProgramCache(d))
    return d
