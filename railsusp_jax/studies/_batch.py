"""Compiled building blocks shared by the scenarios, sweeps and reproduction experiments.

Every run goes through the one closed-loop path (:func:`railsusp_jax.control.build_system`:
plant built once, Riccati solved once, loop formed once) and is compiled once per track
length (and substeps); experiments share the compiled programs by running the three
bundled tracks zero-padded to a common length (:func:`bundled_padded`).

``*_study`` return a flat table (SI) of the ride indices, maximum deflections and the
works from which every energy of eq (14) / the electrical energy follows for any
eta, mu (:func:`railsusp_jax.metrics.eq14_from_works`).
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp

from .._programs import Program
from ..control import LQR, Passive, build_system
from ..metrics import DEFAULT_SUBSTEPS, actuator_duty, electrical_works, mechanical_works, ride_indices
from ..model import ActuatorParams, VehicleParams
from ..simulate import Simulation, simulate
from ..track import BUNDLED, bundled_track, pad_to_common


@partial(jax.jit, static_argnames=("engine",))
def passive_result(p: VehicleParams, track, engine: str = "auto") -> Simulation:
    """The passive vehicle over ``track`` (compiled once per track length)."""
    system, _ = build_system(p, Passive())
    return simulate(system, track, engine=engine)


@partial(jax.jit, static_argnames=("engine",))
def lqr_result(p: VehicleParams, track, rho, engine: str = "auto") -> Simulation:
    """Ideal-actuator LQR run with weights rho (OutputWeights or rho1..rho4)."""
    system, _ = build_system(p, LQR(), rho)
    return simulate(system, track, engine=engine)


@partial(jax.jit, static_argnames=("substeps",))
def em_result(p: VehicleParams, act: ActuatorParams, track, rho, substeps: int = DEFAULT_SUBSTEPS) -> Simulation:
    """Electromechanical run (46-state linear loop, FOH) with weights rho."""
    system, _ = build_system(p, LQR(), rho, act)
    return simulate(system, track, substeps=substeps)


def summarise(sim: Simulation, actuator: ActuatorParams | None = None) -> dict:
    """Ride, deflections, mechanical works (and electrical works and duty for an electromechanical run)."""
    out = ride_indices(sim)
    w = mechanical_works(sim)
    out["A_plus"], out["A_minus"] = w.plus, w.minus
    if actuator is not None:
        e = electrical_works(sim)
        out["P_plus"], out["P_minus"] = e.plus, e.minus
        d = actuator_duty(sim, actuator)
        out.update({k: getattr(d, k) for k in d.__dataclass_fields__})
    return out


def _study(p, track, rho, act, *, controller, substeps):
    system, _ = build_system(p, controller, rho, act)
    return summarise(simulate(system, track, substeps=substeps), act)


#: run and summary in one compiled program (disk-cached from the CLI)
_STUDY = Program("study", _study)


def passive_study(p, track) -> dict:
    """:func:`summarise` of the passive run."""
    return _STUDY(p, track, None, None, controller=Passive(), substeps=1)


_PASSIVE_STUDIES = Program("passive_studies", lambda p, tracks: [
    summarise(simulate(build_system(p, Passive())[0], t)) for t in tracks])


def passive_studies(p, tracks) -> list[dict]:
    """:func:`passive_study` of several tracks in one compiled program."""
    return _PASSIVE_STUDIES(p, tuple(tracks))


def lqr_study(p, track, rho) -> dict:
    """:func:`summarise` of the ideal-actuator LQR run with weights ``rho`` (rho1..rho4)."""
    return _STUDY(p, track, jnp.asarray(rho, dtype=jnp.float64), None, controller=LQR(), substeps=1)


def em_study(p, act, track, rho, substeps: int = DEFAULT_SUBSTEPS) -> dict:
    """:func:`summarise` of the electromechanical LQR run (actuator ``act``, weights ``rho``)."""
    return _STUDY(p, track, jnp.asarray(rho, dtype=jnp.float64), act, controller=LQR(), substeps=substeps)


def bundled_padded(name: str):
    """Bundled track zero-padded to the longest bundled track: one compiled program for all three
    (the three files are read and padded on every call: no module state)."""
    if name not in BUNDLED:
        raise ValueError(f"name: {name!r} is not a bundled track; expected one of {', '.join(BUNDLED)}")
    return dict(zip(BUNDLED, pad_to_common([bundled_track(n) for n in BUNDLED])))[name]
