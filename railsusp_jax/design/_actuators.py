"""Actuators as strategies of the co-design problem, and the store they charge.

Each actuator owns its energy law, its constraints beyond the vehicle's, the design
variables it accepts and the design-map path its energy reduces to:

* :class:`IdealActuator` (``eta``): the force is applied as commanded; eq (14),
  W = (1 + eta) A+ - (1 - mu)(1 - eta) A-, with the mechanical works A+, A- (J).
* :class:`Eq17Actuator`: the ideal force with the copper losses of eq (17),
  P = f^2 / c_eq + zdot f, regeneration scaled by (1 - mu); ``c_eq`` is its one parameter.
* :class:`ElectromechanicalActuator`: the 46-state DC motor + ball screw + PI force loop
  (eq 15), W = integral of v_a i_a (regeneration scaled by 1 - mu), with the motor's speed
  and torque limits (Section IV) and the loop's least damping ratio as constraints.

:class:`Store` carries the storage loss ``mu`` of every law. Strategies are
:class:`equinox.Module` s: their floats are arrays of the problem's pytree (a design map
varies them without recompiling), their structure is static.
"""

from __future__ import annotations

import abc
from typing import ClassVar

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..control import close_loop
from ..metrics import absmax, actuator_duty, electrical_energy, electrical_signals, energy, eq17_energy, ks_max
from ..model._power import loss_coefficient

RPM = 60.0 / (2.0 * np.pi)


def work_ratio_bound(eta, mu):
    """r(eta, mu) = (1 - mu)(1 - eta) / (1 + eta): W <= 0 iff A+/A- <= r (ideal actuator, eq 14)."""
    eta, mu = np.asarray(eta, dtype=float), np.asarray(mu, dtype=float)
    return (1.0 - mu) * (1.0 - eta) / (1.0 + eta)


class Store(eqx.Module):
    """The energy store: ``mu`` (0 <= mu < 1) is the share of regenerated energy lost on the way in."""

    mu: float = 0.0

    def __check_init__(self):
        loss_coefficient("mu", self.mu, below_one=True)


class AbstractActuator(eqx.Module):
    """An actuator of the co-design problem: its loop, energy law, constraints and map path."""

    #: the JSON ``actuator_model`` of results
    name: ClassVar[str] = ""
    #: per-track constraints beyond W, the secondary stroke and the primary deflection
    extra_constraints: ClassVar[tuple] = ()
    #: problem-wide constraints beyond the stability margin
    extra_global: ClassVar[tuple] = ()
    #: whether W depends on eta (else a design map varies mu only)
    depends_on_eta: ClassVar[bool] = False
    #: whether the run takes the problem's substeps (the stiff motor loop) or the track's samples
    substepped: ClassVar[bool] = False

    def check_space(self, space) -> None:
        """Refuse design variables this actuator has not (a ValueError naming them)."""
        if space.uses_actuator:
            raise ValueError(f"space: design variables {space.names}: the {self.name} actuator has no actuator "
                             "parameters (free them with Eq17Actuator (c_eq) or ElectromechanicalActuator)")

    def loop(self, p, sol, space, x):
        """The closed loop of the LQR solution ``sol`` with this actuator at design x."""
        return close_loop(p, sol, None)

    @abc.abstractmethod
    def track_measures(self, sim, space, x, store: Store, width, limits) -> dict:
        """W (smoothed with ``width``), W_norm = W / (E+ + |E-|), W_exact and the actuator's measures."""

    def constraints(self, m, limits, peak) -> list:
        """Normalised per-track constraints of :attr:`extra_constraints` (c <= 0 feasible)."""
        return []

    def global_constraints(self, m, limits) -> list:
        """Normalised problem-wide constraints of :attr:`extra_global`."""
        return []

    def track_report(self, m, j) -> dict:
        """JSON entries of track ``j`` beyond the ride, W and strokes."""
        return {}

    def describe(self, space, x) -> dict:
        """JSON ``design`` of x."""
        return space.describe(x)

    def at(self, eta):
        """The same actuator at another eta (where it has one)."""
        return self

    def path(self):
        """(axis, s -> (eta, mu), s -> (d eta/ds, d mu/ds)) of the design map's one variable: W <= 0 depends on
        (eta, mu) only through s. Default: W = E+ - (1 - mu) E-, s = 1 - mu."""
        return "1-mu", (lambda s: (None, 1.0 - s)), (lambda s: (0.0, -1.0))

    def grid_s(self, etas, mus):
        """s at every (eta, mu) of a grid."""
        return np.broadcast_to(1.0 - np.asarray(mus)[None, :], (len(etas), len(mus))).copy()


class IdealActuator(AbstractActuator):
    """The commanded force exactly, with the eq (14) energy law of loss coefficient ``eta`` (0 <= eta < 1).

    Constraints beyond the vehicle's: peak force |U_i| <= ``Limits.peak_force_N`` and peak mechanical power
    |U_i zdot_i| <= ``Limits.peak_power_W`` (Table VI's motor through its screw, docs/conventions.md)."""

    eta: float = 0.35
    name: ClassVar[str] = "ideal"
    depends_on_eta: ClassVar[bool] = True
    extra_constraints: ClassVar[tuple] = ("peak_force", "peak_power")

    def __check_init__(self):
        loss_coefficient("eta", self.eta, below_one=True)

    def track_measures(self, sim, space, x, store, width, limits):
        fl = energy(sim, self.eta, store.mu, width)
        U = jnp.stack([sim["U1"], sim["U2"]], 1)
        P = U * jnp.stack([sim["zdot1"], sim["zdot2"]], 1)
        r, m = limits.ks_rho, sim.mask
        return {"W": fl.W, "W_norm": fl.W / (fl.E_plus - fl.E_minus), "W_exact": energy(sim, self.eta, store.mu).W,
                "peak_force_ks": ks_max(U, limits.peak_force_N, r, m), "peak_power": absmax(P, m),
                "peak_power_ks": ks_max(P, limits.peak_power_W, r, m)}

    def constraints(self, m, L, peak):
        return [(peak("peak_force", "peak_force_ks") - L.peak_force_N) / L.peak_force_N,
                (peak("peak_power", "peak_power_ks") - L.peak_power_W) / L.peak_power_W]

    def track_report(self, m, j):
        return {"peak_power_W": float(m["peak_power"][j])}

    def at(self, eta):
        return eqx.tree_at(lambda a: a.eta, self, loss_coefficient("eta", eta))  # [0, 1]: see AbstractProblem.at

    def path(self):
        """s = r(eta, mu) = (1 - mu)(1 - eta)/(1 + eta) (W <= 0 iff A+/A- <= r), walked at mu = 0."""
        return "r", (lambda s: ((1.0 - s) / (1.0 + s), 0.0)), (lambda s: (-2.0 / (1.0 + s) ** 2, 0.0))

    def grid_s(self, etas, mus):
        return work_ratio_bound(*np.meshgrid(etas, mus, indexing="ij"))


class Eq17Actuator(AbstractActuator):
    """The ideal force with the copper losses of eq (17); c_eq from the space (a free ``c_eq`` or its actuator)."""

    name: ClassVar[str] = "eq17"

    def check_space(self, space):
        if any(n != "c_eq" and not n.startswith("rho") for n in space.names):
            raise ValueError(f"space: design variables {space.names}: the eq17 actuator model has only c_eq as "
                             "actuator parameter")

    def track_measures(self, sim, space, x, store, width, limits):
        c_eq = space.c_eq_of(x)
        fl = eq17_energy(sim, c_eq, store.mu, width)
        return {"W": fl.W, "W_norm": fl.W / (fl.E_plus - fl.E_minus),
                "W_exact": eq17_energy(sim, c_eq, store.mu, None).W}

    def describe(self, space, x):
        return space.describe(x, actuator_entries=True, c_eq=space.c_eq_of)


class ElectromechanicalActuator(AbstractActuator):
    """The motor/ball-screw/PI loop of eq (15) (parameters from the design space's actuator)."""

    name: ClassVar[str] = "electromechanical"
    extra_constraints: ClassVar[tuple] = ("motor_speed", "peak_torque", "rms_torque")
    extra_global: ClassVar[tuple] = ("damping",)
    substepped: ClassVar[bool] = True

    def check_space(self, space):
        return None

    def loop(self, p, sol, space, x):
        return close_loop(p, sol, space.actuator_of(x))

    def track_measures(self, sim, space, x, store, width, limits):
        act = space.actuator_of(x)
        fl = electrical_energy(sim, store.mu, width)
        out = {"W": fl.W, "W_norm": fl.W / (fl.E_plus - fl.E_minus), "W_exact": electrical_energy(sim, store.mu).W}
        duty = actuator_duty(sim, act)
        out["peak_motor_speed_rpm"] = duty.peak_motor_speed * RPM
        out["peak_torque"], out["rms_torque"] = duty.peak_torque, duty.rms_torque
        r, m = limits.ks_rho, sim.mask
        w = jnp.stack([sim["motor_speed1"], sim["motor_speed2"]], 1) * RPM
        out["motor_speed_ks_rpm"] = ks_max(w, limits.motor_speed_rpm, r, m)
        out["peak_torque_ks"] = ks_max(act.torque_constant * electrical_signals(sim)[1], limits.peak_torque_Nm, r, m)
        return out

    def constraints(self, m, L, peak):
        return [(peak("peak_motor_speed_rpm", "motor_speed_ks_rpm") - L.motor_speed_rpm) / L.motor_speed_rpm,
                (peak("peak_torque", "peak_torque_ks") - L.peak_torque_Nm) / L.peak_torque_Nm,
                (m["rms_torque"] - L.rms_torque_Nm) / L.rms_torque_Nm]

    def global_constraints(self, m, L):
        return [((L.min_damping_ratio - m["min_damping"]) * 100.0)[None]]

    def track_report(self, m, j):
        return {"peak_motor_speed_rpm": float(m["peak_motor_speed_rpm"][j]),
                "peak_torque_Nm": float(m["peak_torque"][j]), "rms_torque_Nm": float(m["rms_torque"][j])}

    def describe(self, space, x):
        return space.describe(x, actuator_entries=True)

