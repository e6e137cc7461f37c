"""The co-design problem: ride objective and normalised constraints c(x) <= 0 as pure JAX.

For a design vector x (see :mod:`railsusp_jax.design`) and each track:

* ideal actuator: LQR closed loop, energy of eq (14) with (eta, mu);
* ``eq17``: ideal force with the copper losses of eq (17), P = f^2/c_eq + zdot f,
  regeneration scaled by (1 - mu);
* electromechanical: the 46-state motor/ball-screw/PI loop, W = integral of v_a i_a
  (regeneration scaled by 1 - mu).

Constraints, each normalised so that 1 is a large violation (per track unless noted):
``W <= budget`` (self-powered at budget 0; an inequality, so surplus harvest is kept),
secondary stroke <= 60 mm, primary deflection <= 10 mm, and with the
electromechanical actuator peak motor speed <= 3000 rpm, peak torque <= 3.58 N m, RMS
torque <= 0.93 N m (the paper's Section IV motor), plus closed-loop spectral abscissa
<= -margin (once); with the electromechanical actuator also the least damping
ratio of its modes >= ``min_damping_ratio`` (the lightly damped motor/PI modes, far
from the spectral abscissa, are the ones that go unstable: the abscissa alone cannot
see them coming). Energies use a softplus of width ``smooth_width`` W for |.| so the
gradients are smooth (bias: 0.008 J on section1 at 0.01 W, see energy.py).
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from .actuator import electromechanical_system
from .controller import design_gain
from .design import DesignSpace
from .electromech import DEFAULT_SUBSTEPS, eq17_energy, electrical_energy, electrical_works
from .energy import actuator_signals, energy_from_result
from .params import VehicleParams
from .ride import RIDE_KEYS, absmax, ride_indices, rms
from .simulate import simulate
from .spectrum import stability_measures
from .system import active_plant, closed_loop_system

ACTUATOR_MODELS = ("ideal", "eq17", "electromechanical")
ENERGY_SCALE_J = 10.0
RPM = 60.0 / (2.0 * np.pi)


@dataclasses.dataclass(frozen=True)
class Limits:
    """Constraint limits (SI unless the name says otherwise)."""

    secondary_stroke_m: float = 0.060
    primary_deflection_m: float = 0.010
    motor_speed_rpm: float = 3000.0
    peak_torque_Nm: float = 3.58
    rms_torque_Nm: float = 0.93
    stability_margin: float = 0.02  #: required -max Re(lambda) of the closed loop, 1/s
    #: least damping ratio of the electromechanical loop's modes (its PI/motor modes at ~215 Hz
    #: have zeta ~ 0.007 with Table VI and cross into instability first when c_eq rises)
    min_damping_ratio: float = 0.003


@dataclasses.dataclass(frozen=True)
class Problem:
    """Static description; ``evaluate`` is a pure function of (x, eta, mu, budget)."""

    p: VehicleParams
    space: DesignSpace
    tracks: tuple
    actuator_model: str = "ideal"
    objective: tuple = (("yca", 1.0),)  #: weighted sum of ride indices (SI -> x 1e3), mean over tracks
    limits: Limits = Limits()
    smooth_width: float = 0.01
    substeps: int = DEFAULT_SUBSTEPS

    def __post_init__(self):
        if self.actuator_model not in ACTUATOR_MODELS:
            raise ValueError(f"actuator model {self.actuator_model!r}: expected one of {ACTUATOR_MODELS}")
        for k, _ in self.objective:
            if k not in RIDE_KEYS:
                raise ValueError(f"objective term {k!r}: expected ride indices from {RIDE_KEYS}")
        if not self.tracks:
            raise ValueError("the problem needs at least one track")
        if self.actuator_model == "ideal" and self.space.uses_actuator:
            raise ValueError(f"design variables {self.space.names}: the ideal actuator has no actuator "
                             "parameters; use --actuator eq17 (c_eq) or electromechanical")
        if self.actuator_model == "eq17" and any(n not in ("c_eq",) and not n.startswith("rho")
                                                 for n in self.space.names):
            raise ValueError("the eq17 actuator model has only c_eq as actuator parameter")

    @property
    def track_names(self) -> list[str]:
        return [t.name for t in self.tracks]

    def constraint_names(self) -> list[str]:
        per = ["W", "secondary_stroke", "primary_deflection"]
        if self.actuator_model == "electromechanical":
            per += ["motor_speed", "peak_torque", "rms_torque"]
        glob = ["stability"] + (["damping"] if self.actuator_model == "electromechanical" else [])
        return [f"{c}[{t}]" for c in per for t in self.track_names] + glob

    # ------------------------------------------------------------------ per track
    def _track_measures(self, x, track, eta, mu, K, act):
        p = self.p
        if self.actuator_model == "electromechanical":
            res = simulate(electromechanical_system(p, act, K), track, p, substeps=self.substeps)
            out = dict(ride_indices(res))
            Pp, Pm = electrical_works(res, self.smooth_width)
            out["W"] = electrical_energy(Pp, Pm, mu)["W"]
            m = res.mask
            w = jnp.stack([res["motor_speed1"], res["motor_speed2"]], axis=1)
            i = jnp.stack([res["i_a1"], res["i_a2"]], axis=1)
            out["peak_motor_speed_rpm"] = absmax(w, m) * RPM
            out["peak_torque"] = absmax(act.torque_constant * i, m)
            out["rms_torque"] = rms(act.torque_constant * i, m)
            return out
        res = simulate(closed_loop_system(p, K), track, p)
        out = dict(ride_indices(res))
        if self.actuator_model == "ideal":
            out["W"] = energy_from_result(res, eta, mu, self.smooth_width)["W"]
        else:
            U, zd = actuator_signals(res)
            out["W"] = eq17_energy(U, zd, res.dt, self.space.c_eq_of(x), mu, self.smooth_width, res.mask)["W"]
        return out

    def closed_loop_matrix(self, x, K=None, act=None, forward_mode=False):
        K = design_gain(self.p, self.space.rho_of(x), forward_mode) if K is None else K
        if self.actuator_model == "electromechanical":
            act = self.space.actuator_of(x) if act is None else act
            return electromechanical_system(self.p, act, K).A
        A0, B, *_ = active_plant(self.p)
        return A0 - B @ K

    def measures(self, x, eta=0.35, mu=0.0, forward_mode=False):
        """Per-track measures (SI; stacked over tracks) and the spectral abscissa.

        ``forward_mode`` selects the Riccati JVP rule (for ``jax.jacfwd``, the cheap way to the
        Jacobian of many constraints w.r.t. a few design variables)."""
        x = jnp.asarray(x)
        K = design_gain(self.p, self.space.rho_of(x), forward_mode)
        act = self.space.actuator_of(x)
        per = [self._track_measures(x, t, eta, mu, K, act) for t in self.tracks]
        out = {k: jnp.stack([d[k] for d in per]) for k in per[0]}
        out["abscissa"], out["min_damping"] = stability_measures(self.closed_loop_matrix(x, K, act))
        return out

    def from_measures(self, m, budget=0.0):
        """(objective, c) from measures: objective in mm/s^2 (mrad/s^2), c <= 0 feasible."""
        obj = sum(w * jnp.mean(m[k]) for k, w in self.objective) * 1e3
        L = self.limits
        cs = [(m["W"] - budget) / ENERGY_SCALE_J,
              (m["secondary_max"] - L.secondary_stroke_m) / L.secondary_stroke_m,
              (m["primary_max"] - L.primary_deflection_m) / L.primary_deflection_m]
        if self.actuator_model == "electromechanical":
            cs += [(m["peak_motor_speed_rpm"] - L.motor_speed_rpm) / L.motor_speed_rpm,
                   (m["peak_torque"] - L.peak_torque_Nm) / L.peak_torque_Nm,
                   (m["rms_torque"] - L.rms_torque_Nm) / L.rms_torque_Nm]
        cs.append(((m["abscissa"] + L.stability_margin) * 10.0)[None])
        if self.actuator_model == "electromechanical":
            cs.append(((L.min_damping_ratio - m["min_damping"]) * 100.0)[None])
        return obj, jnp.concatenate(cs)

    def evaluate(self, x, eta=0.35, mu=0.0, budget=0.0, forward_mode=False):
        """(objective, constraints) - pure, jit/vmap/grad-able in every argument."""
        return self.from_measures(self.measures(x, eta, mu, forward_mode), budget)

    def vector(self, x, eta=0.35, mu=0.0, budget=0.0, forward_mode=False):
        """[objective, c...] as one vector."""
        f, c = self.evaluate(x, eta, mu, budget, forward_mode)
        return jnp.concatenate([f[None], c])

    def jacobian(self, x, eta=0.35, mu=0.0, budget=0.0):
        """(vector, d vector / d x) by forward mode: one pass per design variable."""
        fun = lambda z: self.vector(z, eta, mu, budget, forward_mode=True)  # noqa: E731
        v, jvp = jax.linearize(fun, x)
        return v, jax.vmap(jvp, out_axes=1)(jnp.eye(x.shape[0]))

    def report(self, x, eta=0.35, mu=0.0, budget=0.0, measures=None) -> dict:
        """JSON-ready per-track values in the paper's units."""
        m = self.measures(x, eta, mu) if measures is None else measures
        obj, c = self.from_measures(m, budget)
        tracks = {}
        for j, name in enumerate(self.track_names):
            d = {"ride": {k: float(m[k][j]) * 1e3 for k in RIDE_KEYS},
                 "W_J": float(m["W"][j]),
                 "secondary_stroke_mm": float(m["secondary_max"][j]) * 1e3,
                 "primary_deflection_mm": float(m["primary_max"][j]) * 1e3}
            if self.actuator_model == "electromechanical":
                d.update(peak_motor_speed_rpm=float(m["peak_motor_speed_rpm"][j]),
                         peak_torque_Nm=float(m["peak_torque"][j]), rms_torque_Nm=float(m["rms_torque"][j]))
            tracks[name] = d
        names = self.constraint_names()
        return {"objective": float(obj), "constraints": {n: float(v) for n, v in zip(names, np.asarray(c))},
                "per_track": tracks, "spectral_abscissa": float(m["abscissa"]),
                "min_damping_ratio": float(m["min_damping"])}
