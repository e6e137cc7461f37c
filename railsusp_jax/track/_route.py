"""Routes (issue #28): track segments in running order at their own speeds, with stops, and a store window.

**Route file** (TOML; :func:`load_route`): ``[[segment]]`` tables in running order with ``track`` (a bundled name
or a CSV path, relative to the route file), ``speed`` (m/s) and optional ``start_m``/``end_m`` (a crop, m),
``dwell_s`` (a stop after the segment, s) and ``cant_deficiency`` (the steady lateral acceleration of the
segment's curves, m/s^2, for the curving constraint; default: the design's); a ``[store]`` table with
``initial_J``, ``min_J``, ``max_J`` and ``self_discharge_W`` (J/s lost while standing). Speed changes are
constant-speed steps at a segment boundary (the whole vehicle changes speed at once; a ramp is many short
segments). Consecutive segments without a stop are pieces of one line (:func:`joined_line`).
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import math
from pathlib import Path

import numpy as np

from .._fileio import read_toml
from ._bundled import resolve_track
from ._track import Track, make_track

ROUTE_KEYS = {"track", "speed", "start_m", "end_m", "dwell_s", "cant_deficiency"}
STORE_KEYS = {"initial_J", "min_J", "max_J", "self_discharge_W"}
#: the speeds a route may ask for (m/s): above ~70 m/s the passive vehicle is beyond its critical speed
SPEED_RANGE = (1.0, 100.0)


@dataclasses.dataclass(frozen=True)
class Segment:
    """A piece of the route: its track, speed (m/s), the stop after it (s; 0: none) and its curves' steady
    lateral acceleration (m/s^2; None: the design's default)."""

    track: Track
    speed: float
    dwell_s: float = 0.0
    #: the steady lateral acceleration of the segment's curves (m/s^2) for the curving constraint; None: the
    #: problem's default (``Limits.lateral_acceleration_m_s2``)
    cant_deficiency: float | None = None


@dataclasses.dataclass(frozen=True)
class StoreWindow:
    """The energy store over a journey (J; self-discharge in J/s while standing)."""

    initial_J: float = 0.0
    min_J: float = -math.inf
    max_J: float = math.inf
    self_discharge_W: float = 0.0


@dataclasses.dataclass(frozen=True)
class Route:
    """Segments in running order and the store."""

    segments: tuple
    store: StoreWindow = StoreWindow()
    name: str = "route"


def _number(where: str, key: str, v, lo=-math.inf, hi=math.inf) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi:
        raise ValueError(f"{where}: {key} must be a finite number in [{lo:g}, {hi:g}], got {v!r}")
    return float(v)


#: the bundled example routes (``tracks/NAME.toml``, shipped with the bundled tracks)
BUNDLED_ROUTES = ("paddington_bristol", "stress_route", "branch_line")


def load_route(path) -> Route:
    """A route file (module docstring), or the name of a bundled route (:data:`BUNDLED_ROUTES`); errors name
    the file, the segment (1-based) and the key.

    Arguments:
        path: the TOML file; track paths in it are relative to its folder.

    Returns:
        the :class:`Route`.
    """
    if str(path) in BUNDLED_ROUTES and not Path(path).exists():
        with importlib.resources.as_file(importlib.resources.files("railsusp_jax._data.tracks")
                                         .joinpath(f"{path}.toml")) as f:
            return load_route(f)
    path = Path(path)
    doc = read_toml(path, "route file")
    unknown = set(doc) - {"segment", "store"}
    if unknown:
        raise ValueError(f"{path}: unknown table(s) {', '.join(sorted(unknown))}; expected [[segment]] and [store]")
    raw = doc.get("segment")
    if not isinstance(raw, list) or not raw:
        raise ValueError(f"{path}: no [[segment]] tables (a route needs at least one)")
    segs = []
    for i, s in enumerate(raw, start=1):
        where = f"{path}: segment {i}"
        bad = set(s) - ROUTE_KEYS
        if bad:
            raise ValueError(f"{where}: unknown key(s) {', '.join(sorted(bad))}; expected {', '.join(sorted(ROUTE_KEYS))}")
        if "track" not in s or "speed" not in s:
            raise ValueError(f"{where}: needs track and speed")
        name = s["track"]
        if not isinstance(name, str) or not name:
            raise ValueError(f"{where}: track must be a bundled name or a CSV path, got {name!r}")
        cand = path.parent / name
        try:
            t = resolve_track(str(cand) if cand.suffix.lower() == ".csv" or cand.exists() else name)
        except (ValueError, OSError) as e:
            raise ValueError(f"{where}: track {name!r}: {e}") from None
        v = _number(where, "speed", s["speed"], *SPEED_RANGE)
        a = _number(where, "start_m", s.get("start_m", 0.0), 0.0)
        b = _number(where, "end_m", s.get("end_m", float(t.length)), 0.0)
        if not a < b <= float(t.length) + 1e-9:
            raise ValueError(f"{where}: need 0 <= start_m < end_m <= the track's length {float(t.length):g} m, got "
                             f"{a:g}..{b:g}")
        if (a, b) != (0.0, float(t.length)):
            t = t.crop(a, b)
        cd = None if "cant_deficiency" not in s else _number(where, "cant_deficiency", s["cant_deficiency"], 0.0, 3.0)
        segs.append(Segment(t, v, _number(where, "dwell_s", s.get("dwell_s", 0.0), 0.0, 1e6), cd))
    st = doc.get("store", {})
    bad = set(st) - STORE_KEYS
    if bad:
        raise ValueError(f"{path}: [store]: unknown key(s) {', '.join(sorted(bad))}; expected {', '.join(sorted(STORE_KEYS))}")
    store = StoreWindow(*(_number(f"{path}: [store]", k, st[k]) if k in st else d for k, d in
                          (("initial_J", 0.0), ("min_J", -math.inf), ("max_J", math.inf), ("self_discharge_W", 0.0))))
    if not store.min_J <= store.initial_J <= store.max_J:
        raise ValueError(f"{path}: [store]: need min_J <= initial_J <= max_J, got {store.min_J:g}, {store.initial_J:g}, "
                         f"{store.max_J:g}")
    if store.self_discharge_W < 0:
        raise ValueError(f"{path}: [store]: self_discharge_W must be >= 0, got {store.self_discharge_W:g}")
    return Route(tuple(segs), store, path.stem)


def joined_line(tracks) -> tuple[Track, list]:
    """The tracks joined end to end into one line (each starts one spacing after the previous one ends),
    and the first sample of each in it; all must share one spacing."""
    h = float(tracks[0].spacing)
    for t in tracks:
        if abs(float(t.spacing) - h) > 1e-9 * h:
            raise ValueError(f"route: consecutive segments need one spacing: {t.name!r} has {float(t.spacing):g} m, "
                             f"{tracks[0].name!r} {h:g} m (import them onto one grid: import_track's spacing_m)")
    ys, starts, k = [], [], 0
    for t in tracks:
        y = np.asarray(t.lateral, dtype=float)[: t.n_samples]
        starts.append(k)
        ys.append(y)
        k += y.size
    y = np.concatenate(ys)
    return make_track(h * np.arange(y.size), y, name="+".join(t.name for t in tracks)), starts


def route_runs(route: Route) -> list:
    """Segment indices grouped into runs: consecutive segments without a stop between them."""
    runs, cur = [], []
    for i, s in enumerate(route.segments):
        cur.append(i)
        if s.dwell_s > 0:
            runs.append(cur)
            cur = []
    return runs + ([cur] if cur else [])
