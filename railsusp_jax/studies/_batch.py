"""Jitted building blocks for studies and reproduction experiments.

``lqr_study(p, track, rho)`` and ``passive_study(p, track)`` return ride indices
(SI) and the mechanical works A+, A- (J), from which every eq (14) energy for any
eta, mu follows without a new simulation (see :mod:`railsusp_jax.energy`).
"""

from __future__ import annotations

import csv
import io

import jax
import jax.numpy as jnp

from .controller import design_gain
from .energy import actuator_signals, mechanical_works
from .fileio import atomic_write, atomic_write_text
from .ride import ride_indices
from .simulate import simulate
from .system import closed_loop_system, passive_system


def _summarise(res):
    out = dict(ride_indices(res))
    U, zd = actuator_signals(res)
    out["A_plus"], out["A_minus"] = mechanical_works(U, zd, res.dt, mask=res.mask)
    return out


@jax.jit
def lqr_result(p, track, rho):
    """Ideal-actuator LQR run (SimResult); compiled once per track length and shared by experiments."""
    K = design_gain(p, jnp.asarray(rho))
    return simulate(closed_loop_system(p, K), track, p)


@jax.jit
def passive_result(p, track):
    return simulate(passive_system(p), track, p)


def lqr_study(p, track, rho):
    return _summarise(lqr_result(p, track, jnp.asarray(rho)))


def passive_study(p, track):
    return _summarise(passive_result(p, track))


_PADDED = {}


def bundled_padded(name: str):
    """Bundled track zero-padded to the longest bundled track: one compiled program for all three."""
    from .track import BUNDLED, bundled_track, pad_to_common

    if not _PADDED:
        _PADDED.update(zip(BUNDLED, pad_to_common([bundled_track(n) for n in BUNDLED])))
    return _PADDED[name]


def valid(res, x):
    """The valid samples of a (possibly padded) result's array."""
    return x if res.mask is None else x[: int(jnp.sum(res.mask))]


def energies(A_plus, A_minus, eta, mu):
    """E+, E-, W (J) of eq (14) from the mechanical works."""
    Ep = (1 + eta) * A_plus
    Em = -(1 - mu) * (1 - eta) * A_minus
    return Ep, Em, Ep + Em


def eta_at_zero_W(A_plus, A_minus, mu):
    """eta with W = 0: (1 + eta) A+ = (1 - mu)(1 - eta) A-."""
    return ((1 - mu) * A_minus - A_plus) / (A_plus + (1 - mu) * A_minus)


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
