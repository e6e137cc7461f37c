"""Track lateral irregularity data: the Track pytree, loader and writer.

File format: CSV with header ``distance_m,lateral_mm``; lines starting with ``#``
are comments (``# key: value`` comments before the header are kept as provenance);
any constant spacing. Internally distances and irregularities are in metres.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._fileio import atomic_write_text

HEADER = ("distance_m", "lateral_mm")
SPACING_RTOL = 1e-6


class TrackError(ValueError):
    """Bad track input; the message names the file and line."""


class Track(eqx.Module):
    """Lateral alignment y_r(s): ``distance`` (m, uniform), ``lateral`` (m)."""

    distance: jnp.ndarray
    lateral: jnp.ndarray
    spacing: float = eqx.field(static=True)
    name: str = eqx.field(static=True, default="track")
    provenance: tuple = eqx.field(static=True, default=())
    #: number of real samples when the arrays are zero-padded to a shared length (a traced
    #: leaf, so tracks of different lengths share one compiled simulation); None = all
    n_valid: jnp.ndarray | None = None

    @property
    def n_samples(self) -> int:
        return int(self.distance.shape[0]) if self.n_valid is None else int(self.n_valid)

    @property
    def length(self) -> float:
        return float(self.distance[self.n_samples - 1] - self.distance[0])

    def info(self) -> dict:
        y = np.asarray(self.lateral)[: self.n_samples]
        return {
            "name": self.name,
            "samples": int(y.size),
            "spacing_m": float(self.spacing),
            "length_km": self.length / 1000.0,
            "rms_mm": float(np.sqrt(np.mean(y**2)) * 1e3),
            "max_mm": float(np.max(np.abs(y)) * 1e3),
            "mean_mm": float(np.mean(y) * 1e3),
            "provenance": dict(self.provenance),
        }

    @property
    def synthetic(self) -> bool:
        return dict(self.provenance).get("synthetic", "no").lower().startswith("yes")

    def crop(self, start_m: float | None = None, end_m: float | None = None) -> "Track":
        """The samples with start_m <= distance <= end_m (m, the track's own distance axis)."""
        n = self.n_samples
        d = np.asarray(self.distance)[:n]
        y = np.asarray(self.lateral)[:n]
        lo = d[0] if start_m is None else float(start_m)
        hi = d[-1] if end_m is None else float(end_m)
        if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
            raise ValueError(f"Track.crop({start_m}, {end_m}): need finite start < end (m) on track {self.name!r}")
        keep = (d >= lo - 1e-9 * self.spacing) & (d <= hi + 1e-9 * self.spacing)
        if keep.sum() < 2:
            raise ValueError(f"Track.crop({start_m}, {end_m}): fewer than 2 samples of track {self.name!r} "
                             f"({d[0]:g} .. {d[-1]:g} m) in that range")
        prov = dict(self.provenance)
        prov["cropped_m"] = f"{d[keep][0]:g}:{d[keep][-1]:g}"
        return make_track(d[keep], y[keep], name=self.name, provenance=prov)


def pad_track(track: Track, n_samples: int) -> Track:
    """Zero-pad a track to ``n_samples`` (distance continues at the same spacing)."""
    n = track.n_samples
    if n_samples < n:
        raise ValueError(f"cannot pad track {track.name!r} of {n} samples to {n_samples}")
    d = np.asarray(track.distance)[:n]
    y = np.asarray(track.lateral)[:n]
    d = np.concatenate([d, d[-1] + track.spacing * np.arange(1, n_samples - n + 1)])
    y = np.concatenate([y, np.zeros(n_samples - n)])
    return Track(distance=jnp.asarray(d), lateral=jnp.asarray(y), spacing=track.spacing, name=track.name,
                 provenance=track.provenance, n_valid=jnp.asarray(n))


def pad_to_common(tracks: list[Track]) -> list[Track]:
    """Pad tracks of one spacing to the longest, so one compiled program serves all."""
    n = max(t.n_samples for t in tracks)
    return [pad_track(t, n) for t in tracks]


def make_track(distance, lateral_m, name="track", provenance=None) -> Track:
    d = np.asarray(distance, dtype=float)
    y = np.asarray(lateral_m, dtype=float)
    spacing = float((d[-1] - d[0]) / (len(d) - 1))
    prov = tuple(sorted((str(k), str(v)) for k, v in (provenance or {}).items()))
    return Track(distance=jnp.asarray(d), lateral=jnp.asarray(y), spacing=spacing, name=name, provenance=prov)


def load_track(path: str | os.PathLike, name: str | None = None) -> Track:
    """Read a ``distance_m,lateral_mm`` CSV; errors name the file and line."""
    path = Path(path)
    try:
        lines = path.read_text().splitlines()
    except OSError as exc:
        raise TrackError(f"{path}: cannot read track file: {exc}") from exc
    prov: dict[str, str] = {}
    header_seen = False
    dist: list[float] = []
    lat: list[float] = []
    for lineno, raw in enumerate(lines, start=1):
        line = raw.strip()
        if not line:
            continue
        if line.startswith("#"):
            body = line[1:].strip()
            if not header_seen and ":" in body:
                k, v = body.split(":", 1)
                prov[k.strip()] = v.strip()
            continue
        if not header_seen:
            cols = tuple(c.strip().lower() for c in line.split(","))
            if cols != HEADER:
                raise TrackError(
                    f"{path}:{lineno}: missing header: expected 'distance_m,lateral_mm', got {line!r}")
            header_seen = True
            continue
        parts = [c.strip() for c in line.split(",")]
        if len(parts) != 2:
            raise TrackError(f"{path}:{lineno}: expected 2 comma-separated values, got {len(parts)}: {line!r}")
        try:
            s, y = float(parts[0]), float(parts[1])
        except ValueError:
            raise TrackError(f"{path}:{lineno}: non-numeric value in {line!r}") from None
        if not (math.isfinite(s) and math.isfinite(y)):
            raise TrackError(f"{path}:{lineno}: NaN or infinite value in {line!r}")
        if dist and s <= dist[-1]:
            raise TrackError(f"{path}:{lineno}: non-increasing distance {s} after {dist[-1]}")
        dist.append(s)
        lat.append(y)
    if not header_seen:
        raise TrackError(f"{path}:1: missing header: expected 'distance_m,lateral_mm'")
    if len(dist) < 2:
        raise TrackError(f"{path}: fewer than 2 samples ({len(dist)})")
    d = np.asarray(dist)
    steps = np.diff(d)
    h = steps[0]
    bad = np.nonzero(np.abs(steps - h) > SPACING_RTOL * h + 1e-9)[0]
    if bad.size:
        # line number of the offending sample: count data lines
        data_lines = [i for i, raw in enumerate(lines, start=1)
                      if raw.strip() and not raw.strip().startswith("#")][1:]
        k = int(bad[0])
        raise TrackError(
            f"{path}:{data_lines[k + 1]}: uneven spacing: step {steps[k]:g} m, expected constant {h:g} m")
    return make_track(d, np.asarray(lat) * 1e-3, name=name or path.stem, provenance=prov)


def write_track(path: str | os.PathLike, track: Track) -> Path:
    """Write atomically (temp file + rename): provenance comments, header, data in mm."""
    path = Path(path)
    lines = [f"# {k}: {v}" for k, v in track.provenance]
    lines.append(",".join(HEADER))
    d = np.asarray(track.distance)
    y = np.asarray(track.lateral) * 1e3
    lines += [f"{s:.4f},{v:.6f}" for s, v in zip(d, y)]
    atomic_write_text(path, "\n".join(lines) + "\n")
    return path


