"""Output helpers of the studies: atomic CSV and PNG files, Markdown tables, strict JSON."""

from __future__ import annotations

import csv
import io
import math

from .._fileio import atomic_write, atomic_write_text, save_json

__all__ = ["write_csv", "save_figure", "md_table", "save_json", "atomic_write_text", "synthetic_note",
           "SYNTHETIC_NOTE", "finite_or_none"]

SYNTHETIC_NOTE = ("bundled tracks are synthetic stand-ins for the paper's (non-public) measured "
                  "Paddington-Bristol sections; compare ratios and trends, not absolute values")


def write_csv(path, header, rows):
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    for r in rows:
        w.writerow([f"{v:.10g}" if isinstance(v, float) else v for v in r])
    atomic_write_text(path, buf.getvalue())


def save_figure(fig, path):
    """Atomic PNG save."""
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=120, bbox_inches="tight", format="png"), suffix=".png")


def md_table(header, rows) -> str:
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)  # noqa: E731
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(fmt(v) for v in r) + " |" for r in rows]
    return "\n".join(lines)


def synthetic_note(tracks) -> str | None:
    """The note on the synthetic ones among ``tracks`` (None if none is): the bundled stand-ins named as such
    (:data:`SYNTHETIC_NOTE`), other synthetic tracks (synthesised, or files that say so) by name; measured
    or unlabelled files are never called synthetic."""
    syn = [t for t in tracks if getattr(t, "synthetic", False)]
    if not syn:
        return None
    bundled = [t.name for t in syn if getattr(t, "bundled", False)]
    other = [t.name for t in syn if not getattr(t, "bundled", False)]
    parts = ([f"{', '.join(bundled)}: {SYNTHETIC_NOTE}"] if bundled else []) + (
        [f"{', '.join(other)}: synthetic (synthesised from a spectrum), not measured; compare ratios and trends, "
         "not absolute values"] if other else [])
    return "; ".join(parts)


def finite_or_none(v):
    """float(v), or None for NaN/inf (strict JSON has no such tokens)."""
    v = float(v)
    return v if math.isfinite(v) else None
