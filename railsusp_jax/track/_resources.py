"""Memory estimates before large allocations: the limit (the machine's available memory, or an
override) and the refusal, raised before anything is allocated.

The limit is, in this order: the ``max_memory`` argument (bytes), ``$RAILSUSP_MAX_MEMORY`` (GB,
1 GB = 1e9 bytes), ``MemAvailable`` of ``/proc/meminfo`` (Linux), ``os.sysconf`` available pages
times the page size, or :data:`FALLBACK_LIMIT_BYTES` where the system reports none of them.
"""

from __future__ import annotations

import math
import os

MEMORY_ENV = "RAILSUSP_MAX_MEMORY"
#: the documented cap where the operating system reports no available memory (4 GB)
FALLBACK_LIMIT_BYTES = 4e9


class MemoryEstimateError(ValueError):
    """A job whose estimated memory exceeds the limit (``need`` and ``limit`` in bytes)."""

    def __init__(self, what: str, need: float, limit: float, source: str, override: str):
        self.what, self.need, self.limit, self.source = what, float(need), float(limit), source
        super().__init__(f"{what} would need about {gigabytes(need)} of memory, more than the {gigabytes(limit)} "
                         f"limit ({source}); make the job smaller, or raise the limit with {override}")

    def reworded(self, override: str) -> "MemoryEstimateError":
        """The same refusal naming another way to raise the limit (e.g. a command-line option)."""
        return MemoryEstimateError(self.what, self.need, self.limit, self.source, override)


def gigabytes(nbytes: float) -> str:
    """'12.3 GB' (1 GB = 1e9 bytes; three significant digits; below 0.1 GB in MB, from 1000 GB in TB)."""
    if not math.isfinite(nbytes):
        return "an unbounded amount"
    if nbytes >= 1e12:
        return f"{nbytes / 1e12:.3g} TB"
    return f"{nbytes / 1e9:.3g} GB" if nbytes >= 1e8 else f"{nbytes / 1e6:.3g} MB"


def available_memory() -> tuple[float, str]:
    """(bytes the machine can still give this process, where that figure comes from)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0, "MemAvailable in /proc/meminfo"
    except (OSError, ValueError, IndexError):
        pass
    try:
        pages = os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
        if pages > 0:
            return float(pages), "available physical pages (os.sysconf)"
    except (AttributeError, ValueError, OSError):
        pass
    return FALLBACK_LIMIT_BYTES, "the default cap: the system reports no available memory"


def memory_limit(max_memory: float | None = None) -> tuple[float, str]:
    """(limit in bytes, where it comes from): ``max_memory``, else $RAILSUSP_MAX_MEMORY, else the machine's."""
    if max_memory is not None:
        if not (isinstance(max_memory, (int, float)) and math.isfinite(max_memory) and max_memory > 0):
            raise ValueError(f"max_memory: a size in bytes > 0, got {max_memory!r}")
        return float(max_memory), "the given maximum"
    env = os.environ.get(MEMORY_ENV, "").strip()
    if env:
        try:
            gb = float(env)
        except ValueError:
            gb = math.nan
        if not (math.isfinite(gb) and gb > 0):
            raise ValueError(f"${MEMORY_ENV}: expected a size in GB (a number > 0), got {env!r}")
        return gb * 1e9, f"${MEMORY_ENV}"
    return available_memory()


def require_memory(need: float, what: str, max_memory: float | None = None,
                   override: str = f"${MEMORY_ENV} (GB) or the max_memory argument (bytes)") -> None:
    """Refuse (:class:`MemoryEstimateError`) a job estimated to need more than the limit."""
    limit, source = memory_limit(max_memory)
    if not need <= limit:
        raise MemoryEstimateError(what, need, limit, source, override)
