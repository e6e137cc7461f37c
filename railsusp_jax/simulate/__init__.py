"""Simulate layer: track-driven runs of any system at the speed it was built for:
exact first-order-hold discretisation (linear systems) and diffrax (any system)."""

from ._streaming import ride_from_sums, stream_metrics
from ._engines import (ENGINES, DiffraxSimulator, FOHSimulator, SimResult, Simulation, balance_scaling,
                       foh_discretize, get_simulator, simulate, valid_mask, wheelset_inputs)

__all__ = ["ENGINES", "DiffraxSimulator", "FOHSimulator", "SimResult", "Simulation", "balance_scaling",
           "foh_discretize", "get_simulator", "simulate", "valid_mask", "wheelset_inputs", "ride_from_sums",
           "stream_metrics"]
