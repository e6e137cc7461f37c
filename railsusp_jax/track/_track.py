"""Track lateral irregularity data: the Track pytree, loader and writer.

File format: UTF-8 CSV (a byte-order mark is skipped) with header ``distance_m,lateral_mm``; lines
starting with ``#`` are comments (``# key: value`` comments before the header are kept as provenance);
a constant spacing within the plausibility rules (``_plausibility``). Internally distances and
irregularities are in metres.
"""

from __future__ import annotations

import array
import codecs
import hashlib
import io
import math
import os
import stat
from pathlib import Path

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._fileio import atomic_write
from ._plausibility import peak_problem, rms_problem, robust_rms, spacing_problem
from ._resources import MEMORY_ENV, require_memory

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
        d = np.asarray(self.distance)  # on the host: no eager JAX ops
        return float(d[self.n_samples - 1] - d[0])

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

    def data_sha256(self) -> str:
        """sha256 of the valid samples (distance and lateral in m, float64 little-endian, in that order)."""
        h = hashlib.sha256()
        for a in (self.distance, self.lateral):
            h.update(np.ascontiguousarray(np.asarray(a, dtype="<f8")[: self.n_samples]).tobytes())
        return h.hexdigest()

    @property
    def synthetic(self) -> bool:
        return dict(self.provenance).get("synthetic", "no").lower().startswith("yes")

    @property
    def source(self) -> str | None:
        """Where the track was loaded from: the file's absolute path, ``bundled:NAME`` for a bundled stand-in,
        None for a track made in memory (synthesised, or built with make_track)."""
        return dict(self.provenance).get(SOURCE_KEY)

    @property
    def bundled(self) -> bool:
        """Loaded from (or cut from) one of the bundled stand-in files."""
        return (self.source or "").startswith(BUNDLED_SOURCE)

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


#: the longest line a track file may have (characters); a longer one is not a track CSV
MAX_LINE_BYTES = 4096
#: the most ``# key: value`` provenance comments kept from a file's head
MAX_PROVENANCE = 1000
#: peak bytes per sample while loading: two float arrays while reading, their numpy and JAX copies
LOAD_BYTES_PER_SAMPLE = 64
#: samples read before the file's size is turned into a memory estimate (and checked)
_ESTIMATE_AFTER = 4096
#: the provenance key that records where a track was loaded from (set by the loader, never read from a file)
SOURCE_KEY = "loaded_from"
#: the ``loaded_from`` prefix of the bundled stand-ins
BUNDLED_SOURCE = "bundled:"
_UTF8 = "a track file must be UTF-8 text CSV (e.g. Excel's 'CSV UTF-8')"


def _open_regular(path: Path):
    """(binary file object, size): a regular file only (a folder, device or pipe is refused, unread)."""
    try:
        st = path.stat()
    except OSError as exc:
        raise TrackError(f"{path}: cannot read track file: {exc.strerror or exc}") from None
    if stat.S_ISDIR(st.st_mode):
        raise TrackError(f"{path}: is a directory, not a track file (give a CSV file)")
    if not stat.S_ISREG(st.st_mode):
        raise TrackError(f"{path}: not a regular file (a device, pipe or socket); give a track CSV file")
    try:
        return path.open("rb"), st.st_size
    except OSError as exc:
        raise TrackError(f"{path}: cannot read track file: {exc.strerror or exc}") from None


def _text_lines(f, path: Path):
    """(line number, text) of each line of the binary file ``f``: UTF-8 (a byte-order mark at the start is
    skipped), LF, CR LF or CR line ends, each line at most MAX_LINE_BYTES characters; a UTF-16, binary or
    otherwise non-UTF-8 file is refused naming the line."""
    if f.peek(2)[:2] in (codecs.BOM_UTF16_LE, codecs.BOM_UTF16_BE):
        raise TrackError(f"{path}:1: UTF-16 text; {_UTF8}")
    text = io.TextIOWrapper(f, encoding="utf-8-sig", errors="surrogateescape", newline=None)
    with text:  # closes f too
        lineno = 0
        while line := text.readline(MAX_LINE_BYTES + 1):
            lineno += 1
            line = line.removesuffix("\n")
            if len(line) > MAX_LINE_BYTES:
                raise TrackError(f"{path}:{lineno}: line longer than {MAX_LINE_BYTES} characters: not a track CSV (a "
                                 "binary file?)")
            if "\0" in line:
                raise TrackError(f"{path}:{lineno}: a NUL byte: a binary (or UTF-16) file, not text; {_UTF8}")
            bad = next((i for i, c in enumerate(line) if "\udc80" <= c <= "\udcff"), None)
            if bad is not None:  # a byte that is not UTF-8, kept by surrogateescape
                raise TrackError(f"{path}:{lineno}: byte 0x{ord(line[bad]) - 0xdc00:02x} (column {bad + 1}) is not "
                                 f"UTF-8 (a Latin-1 or binary file?); {_UTF8}")
            yield lineno, line


def _separator_hint(line: str) -> str:
    if ";" in line:
        return " (semicolons: the separator must be a comma and the decimal mark a point)"
    if "\t" in line:
        return " (tabs: the separator must be a comma)"
    return ""


def _values(path: Path, lineno: int, line: str) -> tuple[float, float]:
    parts = [c.strip() for c in line.split(",")]
    if len(parts) != 2:
        hint = _separator_hint(line)
        if not hint and len(parts) in (3, 4) and all(p.lstrip("+-").isdigit() for p in parts):
            hint = " (decimal commas? write 0.25, not 0,25)"
        raise TrackError(f"{path}:{lineno}: expected 2 comma-separated values, got {len(parts)}: {line!r}{hint}")
    try:
        if "_" in line:  # float() reads '1_0' as 10: no CSV writer means that
            raise ValueError
        s, y = float(parts[0]), float(parts[1])
    except ValueError:
        raise TrackError(f"{path}:{lineno}: non-numeric value in {line!r}{_separator_hint(line)}") from None
    if not (math.isfinite(s) and math.isfinite(y)):
        raise TrackError(f"{path}:{lineno}: NaN or infinite value in {line!r}")
    return s, y


class _Samples:
    """The data lines of a track file as they are read: order, constant spacing (its plausibility at the
    first step), the largest |value| and its line, and a memory estimate once the file's density is known."""

    def __init__(self, path: Path, size: int):
        self.path, self.size = path, size
        self.dist, self.lat = array.array("d"), array.array("d")
        self.step: float | None = None
        self.peak, self.peak_line = -1.0, 0

    def add(self, lineno: int, s: float, y: float, tell) -> None:
        path, dist = self.path, self.dist
        if dist:
            if not s > dist[-1]:
                raise TrackError(f"{path}:{lineno}: non-increasing distance {s} after {dist[-1]}")
            step = s - dist[-1]
            if self.step is None:
                problem = spacing_problem(step)
                if problem is not None:
                    raise TrackError(f"{path}:{lineno}: {problem}")
                self.step = step
            elif abs(step - self.step) > SPACING_RTOL * self.step + 1e-9:
                raise TrackError(f"{path}:{lineno}: uneven spacing: step {step:g} m, expected constant "
                                 f"{self.step:g} m")
        if abs(y) > self.peak:
            self.peak, self.peak_line = abs(y), lineno
        dist.append(s)
        self.lat.append(y)
        if len(dist) == _ESTIMATE_AFTER:
            samples = self.size * len(dist) / max(tell(), 1)
            require_memory(samples * LOAD_BYTES_PER_SAMPLE, f"{path}: loading about {samples:.3g} samples",
                           override=f"${MEMORY_ENV} (GB)")

    def check_lateral(self) -> None:
        y = np.frombuffer(self.lat, dtype=float)
        problem = rms_problem(robust_rms(y), "the lateral_mm column must hold millimetres")
        if problem is not None:
            raise TrackError(f"{self.path}: {problem} (over {y.size} samples; largest |value| {self.peak:.4g} mm "
                             f"at line {self.peak_line})")
        problem = peak_problem(self.peak)
        if problem is not None:
            raise TrackError(f"{self.path}:{self.peak_line}: {problem}")


def load_track(path: str | os.PathLike, name: str | None = None) -> Track:
    """Read a ``distance_m,lateral_mm`` CSV (UTF-8; a byte-order mark is skipped); errors name the file and
    line. The plausibility rules of track data apply (``railsusp_jax.track._plausibility``: spacing 1 cm ..
    5 m, lateral RMS 1 micrometre .. 50 mm, no value beyond 500 mm); the provenance records the file
    (key ``loaded_from``)."""
    path = Path(path)
    return read_track_file(path, name or path.stem, os.path.abspath(path))


def read_track_file(path: Path, name: str, source: str) -> Track:
    f, size = _open_regular(path)
    prov: dict[str, str] = {}
    header_seen = False
    data = _Samples(path, size)
    with f:
        for lineno, raw in _text_lines(f, path):
            line = raw.strip()
            if not line:
                continue
            if line.startswith("#"):
                body = line[1:].strip()
                if not header_seen and ":" in body:
                    k, v = body.split(":", 1)
                    prov[k.strip()] = v.strip()
                    if len(prov) > MAX_PROVENANCE:
                        raise TrackError(f"{path}:{lineno}: more than {MAX_PROVENANCE} '# key: value' comments "
                                         "before the header: not a track file")
                continue
            if not header_seen:
                cols = tuple(c.strip().lower() for c in line.split(","))
                if cols != HEADER:
                    raise TrackError(f"{path}:{lineno}: missing header: expected 'distance_m,lateral_mm', got "
                                     f"{line!r}{_separator_hint(line)}")
                header_seen = True
                continue
            data.add(lineno, *_values(path, lineno, line), f.tell)
    if not header_seen:
        raise TrackError(f"{path}:1: missing header: expected 'distance_m,lateral_mm'")
    if len(data.dist) < 2:
        raise TrackError(f"{path}: fewer than 2 samples ({len(data.dist)})")
    data.check_lateral()
    prov[SOURCE_KEY] = source
    return make_track(np.frombuffer(data.dist, dtype=float), np.frombuffer(data.lat, dtype=float) * 1e-3, name=name,
                      provenance=prov)


#: samples formatted per write while a track file is written (bounded memory for long tracks)
_WRITE_CHUNK = 65536


def write_track(path: str | os.PathLike, track: Track) -> Path:
    """Write atomically (temp file + rename), in chunks: provenance comments (but not where it was loaded
    from), header, data in mm."""
    n = track.n_samples
    d = np.asarray(track.distance)[:n]
    y = np.asarray(track.lateral)[:n] * 1e3
    head = [f"# {k}: {v}" for k, v in track.provenance if k != SOURCE_KEY] + [",".join(HEADER)]

    def write(tmp):
        with open(tmp, "w", encoding="utf-8", newline="\n") as f:
            f.write("\n".join(head) + "\n")
            for i in range(0, n, _WRITE_CHUNK):
                f.write("".join(f"{s:.4f},{v:.6f}\n" for s, v in zip(d[i:i + _WRITE_CHUNK], y[i:i + _WRITE_CHUNK])))

    return atomic_write(Path(path), write)
