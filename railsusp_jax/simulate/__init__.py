"""Simulate layer: track-driven runs of any system at the speed it was built for:
exact first-order-hold discretisation (linear systems) and diffrax (any system).
``DiffraxSimulator`` loads diffrax on first use."""

import importlib as _importlib

from ._engines import (ENGINES, FOH_BLOCK, FOHSimulator, Simulation, balance_scaling, diffrax_simulator,
                       foh_discretize, foh_outputs, get_simulator, simulate, valid_mask, wheelset_inputs)


def __getattr__(name):
    if name == "DiffraxSimulator":
        return _importlib.import_module("._diffrax", __name__).DiffraxSimulator
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "Simulation", "simulate", "diffrax_simulator",
]
