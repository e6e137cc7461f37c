"""JAX's persistent compilation cache for the command line.

Compiling the Riccati solve and the FOH scan costs seconds, running them
milliseconds. The CLI stores compiled programs in ``$RAILSUSP_CACHE_DIR``
(default ``~/.cache/railsusp_jax/jax``) so that a second run of the same shapes
starts from the cache, and exported programs (``railsusp_jax._programs``) in its
``programs`` folder, so that it does not trace them either. ``RAILSUSP_CACHE_DIR=off``
(any case) disables both; unset or empty means the default; ``~`` is expanded and a
relative path is taken from the current folder.

Both hold code that is loaded and run (JAX's cache native code), so the folder and its
``programs`` folder pass ``_programs.private_folder`` before either cache is enabled:
missing ones are created 0700; an existing one that is not a folder, not owned by the user
or writable by group or others is refused (exit 2, one line naming it and the fix) and
never chmod-ed. A folder that cannot be created (read-only file system, no home folder)
is reported in one warning line and the command runs without the caches.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import jax

from .. import _programs
from ._text import for_terminal


def cache_folder() -> Path | None:
    """The folder ``$RAILSUSP_CACHE_DIR`` names, absolute (None: ``off``); raises RuntimeError where
    the default is wanted and there is no home folder."""
    d = os.environ.get("RAILSUSP_CACHE_DIR", "")
    if d.strip().lower() == "off":
        return None
    if not d:
        return Path.home() / ".cache" / "railsusp_jax" / "jax"
    return Path(d).expanduser().absolute()


def _warn(text: str) -> None:
    print(for_terminal(f"railsusp: warning: {text}; running without the compilation cache (set "
                       f"RAILSUSP_CACHE_DIR to a folder of yours, or to off)", lines=False), file=sys.stderr,
          flush=True)


def enable_compilation_cache() -> str | None:
    """Point JAX's compilation cache and the program cache at :func:`cache_folder` (checked); returns
    the folder, or None where the caches stay off. Raises ``_programs.CacheFolderError`` (a
    ValueError: exit 2) for a refused folder."""
    try:
        d = cache_folder()
    except RuntimeError as e:  # Path.home(): no HOME and no password entry
        _warn(f"no cache folder ({e})")
        return None
    if d is None:
        return None
    cache = _programs.DEFAULT_CACHE if _programs.DEFAULT_CACHE.directory == d else _programs.ProgramCache(d)
    try:
        cache.programs_folder()
    except _programs.CacheFolderError as e:
        raise _programs.CacheFolderError(f"{e} (RAILSUSP_CACHE_DIR names it: set it to another folder, or to "
                                         f"off)") from None
    except OSError as e:
        _warn(f"cache folder {d} cannot be used ({e.strerror or e})")
        return None
    jax.config.update("jax_compilation_cache_dir", str(d))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    jax.config.update("jax_persistent_cache_min_entry_size_bytes", 0)
    if cache is not _programs.DEFAULT_CACHE:  # the same folder: keep its source hash and probes
        _programs.set_default_cache(cache)
    return str(d)
