"""Controllers as strategies (python-control's ``u = -K x``): the passive vehicle, LQR, the paper's
eq (18) gain switching and the switching with the energy guard. Each knows what it needs
(a gain, a storage state) so that no caller compares controller names."""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx

from ..model import passive
from ._closed_loop import close_loop
from ._lqr import OutputWeights, lqr_design


class AbstractController(eqx.Module):
    """A controller of the lateral suspension."""

    #: the JSON ``controller``
    name: ClassVar[str] = ""
    #: whether the loop has an LQR gain (weights)
    has_gain: ClassVar[bool] = True
    #: whether the loop is eq (18)'s switching with a storage state (a diffrax run)
    switching: ClassVar[bool] = False
    #: whether the switching loop carries the energy guard (scenario A')
    guarded: ClassVar[bool] = False

    def system(self, p, weights=None, actuator=None, voltage_limit=None, current_limit=None):
        """(system, LQRSolution or None): plant built once, Riccati solved once, loop formed once."""
        sol = lqr_design(p, OutputWeights.of(weights))
        return close_loop(p, sol, actuator, voltage_limit, current_limit), sol


class Passive(AbstractController):
    """The passive vehicle (C_sy dampers)."""

    name: ClassVar[str] = "passive"
    has_gain: ClassVar[bool] = False

    def system(self, p, weights=None, actuator=None, voltage_limit=None, current_limit=None):
        if actuator is not None:
            raise ValueError("actuator: the passive vehicle has no actuator")
        return passive(p), None


class LQR(AbstractController):
    """The output-weighted LQR loop of eqs (10)-(13) (weights: K_o by default)."""

    name: ClassVar[str] = "lqr"


class Switching(AbstractController):
    """Eq (18): K_o below the energy threshold, the frugal gain above it (scenario A)."""

    name: ClassVar[str] = "switching"
    switching: ClassVar[bool] = True


class Guarded(Switching):
    """Eq (18) with the energy guard (scenario A')."""

    name: ClassVar[str] = "guarded"
    guarded: ClassVar[bool] = True


#: every controller by its JSON name (for the CLI and for reading results back)
CONTROLLERS = {c.name: c for c in (Passive, LQR, Switching, Guarded)}


def build_system(p, controller: AbstractController | None = None, weights=None, actuator=None, voltage_limit=None,
                 current_limit=None):
    """(system, LQRSolution or None) of ``controller`` (default :class:`LQR`)."""
    return (LQR() if controller is None else controller).system(p, weights, actuator, voltage_limit, current_limit)
