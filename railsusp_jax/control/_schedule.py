"""LQR weights scheduled in speed (#28): log(rho_i) piecewise linear in V between knots, held beyond them.

A schedule file (TOML, :func:`write_schedule` / :func:`read_schedule`)::

    [schedule]
    knots_m_s = [35.0, 45.0, 56.0]   # increasing speeds, m/s
    rho1 = [0.0166, 0.0126, 0.0105]  # one value per knot (rho4 in N^-2)
    rho2 = [0.4, 0.4, 0.4]
    rho3 = [1e-07, 1.2e-06, 1e-07]
    rho4 = [4.3e-11, 2.8e-11, 2.5e-11]

plus optional scalar actuator entries (``k_t``, ``n``, ``r_arm``, ... as a design's JSON gives them) that the
reader keeps as ``extra``. The Riccati equation is solved at each speed with the interpolated weights.
"""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np

from .._fileio import atomic_write_text, read_toml
from ._lqr import OutputWeights

RHO = ("rho1", "rho2", "rho3", "rho4")


@dataclasses.dataclass(frozen=True)
class SpeedSchedule:
    """LQR weights at speed knots; ``schedule(V)`` gives (rho1..rho4) at V (m/s) by log-linear interpolation.

    Fields: ``knots_m_s`` (increasing, m/s), ``rho`` (knots x 4: rho1..rho4 at each knot, rho4 in N^-2),
    ``extra`` (scalar entries carried along: the actuator's k_t, n, ... of the design)."""

    knots_m_s: tuple
    rho: tuple
    extra: tuple = ()

    def __post_init__(self):
        k = np.asarray(self.knots_m_s, dtype=float)
        if k.ndim != 1 or k.size < 1 or not np.all(np.isfinite(k)) or np.any(k <= 0) or np.any(np.diff(k) <= 0):
            raise ValueError(f"schedule: knots_m_s must be one or more increasing speeds > 0 m/s, got {list(k)}")
        r = np.asarray(self.rho, dtype=float)
        if r.shape != (k.size, 4):
            raise ValueError(f"schedule: rho needs one (rho1..rho4) per knot: {k.size} x 4, got shape {r.shape}")
        for row in r:
            OutputWeights.of(row)  # each in its range (names the weight)

    def __call__(self, speed: float) -> np.ndarray:
        k, r = np.asarray(self.knots_m_s, dtype=float), np.log(np.asarray(self.rho, dtype=float))
        return np.exp(np.array([np.interp(float(speed), k, r[:, i]) for i in range(4)]))

    def to_dict(self) -> dict:
        """JSON/TOML form: knots_m_s and rho1..rho4 as lists, then the extra entries."""
        r = np.asarray(self.rho, dtype=float)
        return {"knots_m_s": [float(v) for v in self.knots_m_s],
                **{n: [float(v) for v in r[:, i]] for i, n in enumerate(RHO)}, **dict(self.extra)}

    @classmethod
    def from_dict(cls, d: dict, where: str = "schedule") -> "SpeedSchedule":
        """The inverse of :meth:`to_dict` (as a design's ``schedule`` JSON gives it); errors name ``where`` and the key."""
        missing = [n for n in ("knots_m_s", *RHO) if n not in d]
        if missing:
            raise ValueError(f"{where}: missing {', '.join(missing)} (a schedule has knots_m_s and rho1..rho4 lists)")
        for n in ("knots_m_s", *RHO):
            v = d[n]
            if not isinstance(v, list) or not all(isinstance(e, (int, float)) and not isinstance(e, bool)
                                                  and math.isfinite(e) for e in v):
                raise ValueError(f"{where}: {n} must be a list of finite numbers, got {v!r}")
            if len(v) != len(d["knots_m_s"]):
                raise ValueError(f"{where}: {n} has {len(v)} values for {len(d['knots_m_s'])} knots")
        extra = []
        for n, v in d.items():
            if n in ("knots_m_s", *RHO):
                continue
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise ValueError(f"{where}: {n} must be a finite number, got {v!r}")
            extra.append((n, float(v)))
        try:
            return cls(tuple(float(v) for v in d["knots_m_s"]),
                       tuple(tuple(float(d[n][i]) for n in RHO) for i in range(len(d["knots_m_s"]))), tuple(extra))
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None


def write_schedule(path, schedule: SpeedSchedule) -> Path:
    """Write ``schedule`` as a TOML ``[schedule]`` table (atomically; numbers with 17 significant digits, so
    :func:`read_schedule` gives the same schedule back)."""
    lines = ["# LQR weights scheduled in speed (railsusp_jax): log(rho) piecewise linear in V between the knots",
             "[schedule]"]
    for k, v in schedule.to_dict().items():
        lines.append(f"{k} = [{', '.join(repr(float(e)) for e in v)}]" if isinstance(v, list) else f"{k} = {float(v)!r}")
    return atomic_write_text(path, "\n".join(lines) + "\n")


def read_schedule(path) -> SpeedSchedule:
    """A schedule file (module docstring); errors name the file and the key."""
    path = Path(path)
    doc = read_toml(path, "schedule file")
    if set(doc) != {"schedule"} or not isinstance(doc["schedule"], dict):
        raise ValueError(f"{path}: expected one [schedule] table, got {', '.join(sorted(doc)) or 'nothing'}")
    return SpeedSchedule.from_dict(doc["schedule"], f"{path}: [schedule]")
