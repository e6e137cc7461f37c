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
torque <= 0.93 N m (the paper's Section IV motor). Peak-valued constraints use a smooth
Kreisselmeier-Steinhauser aggregate of the samples (``Limits.peak_aggregate``; an upper
bound of the true peak, conservative by at most ln(samples)/``ks_rho`` of the limit), so
SLSQP sees a smooth constraint where the arg-max jumps between samples; reports give
the exact peaks. Plus closed-loop spectral abscissa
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

from .._programs import Program
from ..control import close_loop, lqr_design
from ..metrics import (DEFAULT_SUBSTEPS, RIDE_KEYS, actuator_duty, electrical_energy, electrical_signals, energy,
                       eq17_energy, ks_max, ride_indices, stability_measures)
from ..model import VehicleParams, active_plant
from ..simulate import simulate
from ..track import Track
from ._space import DesignSpace

ACTUATOR_MODELS = ("ideal", "eq17", "electromechanical")
ENERGY_SCALE_J = 10.0
#: the quantile constraint's scale: w = W / (E+ + |E-|) of 0.01 counts as 1 (as 10 J does for W)
ENERGY_QUANTILE_SCALE = 100.0


def energy_quantile(spec: str) -> float | None:
    """'all' -> None, 'quantile:Q' -> Q (0.5 <= Q < 1); anything else is refused naming the option."""
    if spec == "all":
        return None
    kind, _, q = str(spec).partition(":")
    try:
        ok = kind == "quantile" and 0.5 <= float(q) < 1.0
    except ValueError:
        ok = False
    if not ok:
        raise ValueError(f"energy_constraint (--ensemble-constraint) {spec!r}: expected 'all' or 'quantile:Q' "
                         "with 0.5 <= Q < 1")
    return float(q)


def _normal_quantile(q: float) -> float:
    import scipy.stats

    return float(scipy.stats.norm.ppf(q))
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
    #: peak constraints (strokes, motor speed, peak torque) as "ks" (Kreisselmeier-Steinhauser aggregate:
    #: smooth, conservative by at most ln(samples)/ks_rho of the limit, see metrics.ks_max) or "max" (exact)
    peak_aggregate: str = "ks"
    ks_rho: float = 500.0


def parse_objective(spec: str) -> tuple:
    """'yca' or 'yca:1,psic:0.5' -> (('yca', 1.0), ('psic', 0.5))."""
    out = []
    for item in [s.strip() for s in spec.split(",") if s.strip()]:
        name, _, w = item.partition(":")
        if name not in RIDE_KEYS:
            raise ValueError(f"--objective: unknown ride index {name!r}; expected some of {', '.join(RIDE_KEYS)}")
        try:
            out.append((name, float(w) if w else 1.0))
        except ValueError:
            raise ValueError(f"--objective: weight of {name!r} must be a number, got {w!r}") from None
    if not out:
        raise ValueError("--objective: empty")
    return tuple(out)


class CompiledProblem:
    """What the scipy driver needs of a co-design problem, shared by :class:`CoDesignProblem` and
    :class:`~railsusp_jax.design.SpectralProblem`: ``(objective, c)``, the two as one vector, its
    forward-mode Jacobian, and the three as compiled programs (disk-cached from the CLI) that take
    the problem's arrays as arguments and the rest as a static skeleton. A subclass (a frozen
    dataclass with ``eta``, ``mu``, ``budget``) provides ``measures``, ``from_measures``, ``parts``
    and ``from_parts``; :func:`compiled_programs` makes its programs."""

    _PROGRAMS: tuple = ()  #: (vector, jacobian, measures) programs of the subclass
    #: take values from the Jacobian program too (one program to compile instead of two: for problems
    #: whose solves are short next to their compilation)
    _VALUES_FROM_JACOBIAN: bool = False

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)

    def _defaults(self, eta, mu, budget):
        return (self.eta if eta is None else eta, self.mu if mu is None else mu,
                self.budget if budget is None else budget)

    def evaluate(self, x, eta=None, mu=None, budget=None, forward_mode=False):
        """(objective, constraints) - pure, jit/vmap/grad-able in every argument."""
        return self.from_measures(self.measures(x, eta, mu, forward_mode), budget)

    def vector(self, x, eta=None, mu=None, budget=None, forward_mode=False):
        """[objective, c...] as one vector."""
        f, c = self.evaluate(x, eta, mu, budget, forward_mode)
        return jnp.concatenate([f[None], c])

    def jacobian(self, x, eta=None, mu=None, budget=None):
        """(vector, d vector / d x) by forward mode: one pass per design variable."""
        fun = lambda z: self.vector(z, eta, mu, budget, forward_mode=True)  # noqa: E731
        v, jvp = jax.linearize(fun, x)
        return v, jax.vmap(jvp, out_axes=1)(jnp.eye(x.shape[0]))

    def compiled_vector(self, x, eta=None, mu=None, budget=None):
        """:meth:`vector` as one compiled program."""
        if self._VALUES_FROM_JACOBIAN:
            return self.compiled_jacobian(x, eta, mu, budget)[0]
        dyn, shape = self.parts()
        return self._PROGRAMS[0](dyn, jnp.asarray(x, dtype=jnp.float64), *self._defaults(eta, mu, budget),
                                 shape=shape)

    def compiled_jacobian(self, x, eta=None, mu=None, budget=None):
        """:meth:`jacobian` (value and Jacobian of [objective, c]) as one compiled program."""
        dyn, shape = self.parts()
        return self._PROGRAMS[1](dyn, jnp.asarray(x, dtype=jnp.float64), *self._defaults(eta, mu, budget),
                                 shape=shape)

    def compiled_measures(self, x, eta=None, mu=None):
        dyn, shape = self.parts()
        eta, mu, _ = self._defaults(eta, mu, None)
        return self._PROGRAMS[2](dyn, jnp.asarray(x, dtype=jnp.float64), eta, mu, shape=shape)


def compiled_programs(cls, prefix: str, compiler_options: dict | None = None) -> tuple:
    """The (vector, jacobian, measures) :class:`Program` s of a :class:`CompiledProblem` subclass."""
    return (Program(f"{prefix}_vector", lambda dyn, x, eta, mu, budget, *, shape:
                    cls.from_parts(dyn, shape).vector(x, eta, mu, budget), compiler_options),
            Program(f"{prefix}_jacobian", lambda dyn, x, eta, mu, budget, *, shape:
                    cls.from_parts(dyn, shape).jacobian(x, eta, mu, budget), compiler_options),
            Program(f"{prefix}_measures", lambda dyn, x, eta, mu, *, shape:
                    cls.from_parts(dyn, shape).measures(x, eta, mu), compiler_options))


@dataclasses.dataclass(frozen=True)
class CoDesignProblem(CompiledProblem):
    """Best ride subject to W <= budget, strokes, motor limits and stability, on every track.

    ``space``: a :class:`DesignSpace` or the names of the free variables ("rho13,rho4,k_t");
    ``objective``: a weighted sum of ride indices ("yca" or "yca:1,psic:0.5"), mean over the
    tracks; ``eta``, ``mu``, ``budget`` (J) are the defaults of :meth:`evaluate`.
    ``evaluate`` is a pure function of (x, eta, mu, budget): jit, vmap and grad apply."""

    tracks: tuple
    p: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    space: DesignSpace | str | tuple = "rho"
    actuator_model: str = "ideal"
    objective: tuple | str = (("yca", 1.0),)  #: weighted sum of ride indices (SI -> x 1e3), mean over tracks
    limits: Limits = Limits()
    smooth_width: float | None = 0.01
    substeps: int = DEFAULT_SUBSTEPS
    eta: float = 0.35
    mu: float = 0.0
    budget: float = 0.0
    #: "all": W <= budget on every track; "quantile:Q": one constraint instead, on the Gaussian
    #: estimate of the Q-quantile of the level-free energy ratio w = W / (E+ + |E-|) over the tracks,
    #: mean(w) + z_Q std(w) <= 0 (budget 0 only), for a design that must stay self-powered on a
    #: share Q of the track class the tracks are realisations of
    energy_constraint: str = "all"
    #: simulate tracks of one length and spacing as one vmapped batch (an ensemble) instead of one
    #: traced simulation per track (same values; one compiled simulation whatever the track count)
    batch_tracks: bool = False

    @property
    def energy_quantile(self) -> float | None:
        return energy_quantile(self.energy_constraint)

    def __post_init__(self):
        tracks = (self.tracks,) if hasattr(self.tracks, "lateral") else tuple(self.tracks)
        object.__setattr__(self, "tracks", tracks)
        if tracks and isinstance(tracks[0], str):  # the hashable skeleton of _split (names only)
            return
        if self.p is None:
            object.__setattr__(self, "p", VehicleParams())
        object.__setattr__(self, "space", DesignSpace.from_spec(self.space))
        if isinstance(self.objective, str):
            object.__setattr__(self, "objective", parse_objective(self.objective))
        if self.actuator_model not in ACTUATOR_MODELS:
            raise ValueError(f"actuator model {self.actuator_model!r}: expected one of {ACTUATOR_MODELS}")
        for k, _ in self.objective:
            if k not in RIDE_KEYS:
                raise ValueError(f"objective term {k!r}: expected ride indices from {RIDE_KEYS}")
        if not self.tracks:
            raise ValueError("the problem needs at least one track")
        ec = energy_quantile(self.energy_constraint)
        if ec is not None:
            if float(self.budget) != 0.0:
                raise ValueError("a quantile energy constraint needs the budget 0 (it bounds W / (E+ + |E-|))")
            if len(self.tracks) < 3:
                raise ValueError("a quantile energy constraint needs at least 3 tracks (realisations)")
        if self.batch_tracks:
            t0 = self.tracks[0]
            for t in self.tracks:
                if t.distance.shape != t0.distance.shape or t.spacing != t0.spacing or t.n_valid is not None:
                    raise ValueError(f"batched tracks need one length and spacing: {t.name!r} differs from "
                                     f"{t0.name!r}")
        if self.actuator_model == "ideal" and self.space.uses_actuator:
            raise ValueError(f"design variables {self.space.names}: the ideal actuator has no actuator "
                             "parameters; use --actuator eq17 (c_eq) or electromechanical")
        if self.actuator_model == "eq17" and any(n not in ("c_eq",) and not n.startswith("rho")
                                                 for n in self.space.names):
            raise ValueError("the eq17 actuator model has only c_eq as actuator parameter")

    # ------------------------------------------------------------------ compiled entry points
    def parts(self):
        """(arrays, shape): the pytree part (tracks, vehicle, actuator) and the hashable rest, so that a
        compiled program can take the problem as arguments; :meth:`from_parts` inverts it."""
        shape = dataclasses.replace(self, tracks=tuple(t.name for t in self.tracks), p=None,
                                    space=dataclasses.replace(self.space, actuator=None))
        return (self.tracks, self.p, self.space.actuator), shape

    @staticmethod
    def from_parts(arrays, shape: "CoDesignProblem") -> "CoDesignProblem":
        tracks, p, act = arrays
        return dataclasses.replace(shape, tracks=tracks, p=p, space=dataclasses.replace(shape.space, actuator=act))

    @property
    def track_names(self) -> list[str]:
        return [t.name for t in self.tracks]

    def constraint_names(self) -> list[str]:
        per = ["W", "secondary_stroke", "primary_deflection"]
        if self.actuator_model == "electromechanical":
            per += ["motor_speed", "peak_torque", "rms_torque"]
        glob = ["stability"] + (["damping"] if self.actuator_model == "electromechanical" else [])
        q = self.energy_quantile
        head = [] if q is None else [f"W_ratio_quantile[{q:g}]"]
        if q is not None:
            per = per[1:]
        return head + [f"{c}[{t}]" for c in per for t in self.track_names] + glob

    # ------------------------------------------------------------------ measures
    def system(self, x, forward_mode=False):
        """(closed-loop system, LQR solution) of design x: one plant, one Riccati solve, one loop."""
        x = jnp.asarray(x)
        sol = lqr_design(active_plant(self.p), self.space.rho_of(x), forward_mode=forward_mode)
        act = self.space.actuator_of(x) if self.actuator_model == "electromechanical" else None
        return close_loop(self.p, sol, act), sol

    def _peaks(self, sim, out, act=None):
        """Smooth aggregates of the peak-valued constraints (the exact peaks stay in ``out``)."""
        L, r, m = self.limits, self.limits.ks_rho, sim.mask
        out["secondary_ks"] = ks_max(jnp.stack([sim["z1"], sim["z2"]], 1), L.secondary_stroke_m, r, m)
        out["primary_ks"] = ks_max(jnp.stack([sim[f"primary{i}"] for i in range(1, 5)], 1),
                                   L.primary_deflection_m, r, m)
        if act is not None:
            w = jnp.stack([sim["motor_speed1"], sim["motor_speed2"]], 1) * RPM
            out["motor_speed_ks_rpm"] = ks_max(w, L.motor_speed_rpm, r, m)
            out["peak_torque_ks"] = ks_max(act.torque_constant * electrical_signals(sim)[1], L.peak_torque_Nm, r, m)
        return out

    def _track_measures(self, x, track, eta, mu, system):
        if self.actuator_model == "electromechanical":
            act = self.space.actuator_of(x)
            sim = simulate(system, track, substeps=self.substeps)
            out = self._peaks(sim, ride_indices(sim), act)
            fl = electrical_energy(sim, mu, self.smooth_width)
            out["W"], out["W_norm"] = fl.W, fl.W / (fl.E_plus - fl.E_minus)
            out["W_exact"] = electrical_energy(sim, mu).W
            duty = actuator_duty(sim, act)
            out["peak_motor_speed_rpm"] = duty.peak_motor_speed * RPM
            out["peak_torque"], out["rms_torque"] = duty.peak_torque, duty.rms_torque
            return out
        sim = simulate(system, track)
        out = self._peaks(sim, ride_indices(sim))
        if self.actuator_model == "ideal":
            en = lambda w: energy(sim, eta, mu, w)  # noqa: E731
        else:
            en = lambda w: eq17_energy(sim, self.space.c_eq_of(x), mu, w)  # noqa: E731
        fl = en(self.smooth_width)
        out["W"], out["W_norm"], out["W_exact"] = fl.W, fl.W / (fl.E_plus - fl.E_minus), en(None).W
        return out

    def closed_loop_matrix(self, x, forward_mode=False):
        return self.system(x, forward_mode)[0].A

    def measures(self, x, eta=None, mu=None, forward_mode=False):
        """Per-track measures (SI; stacked over tracks) and the stability measures.

        ``forward_mode`` selects the Riccati JVP rule (for ``jax.jacfwd``, the cheap way to the
        Jacobian of many constraints w.r.t. a few design variables)."""
        eta, mu, _ = self._defaults(eta, mu, None)
        x = jnp.asarray(x)
        system, _ = self.system(x, forward_mode)
        if self.batch_tracks and len(self.tracks) > 1:
            t0 = self.tracks[0]
            stacked = Track(jnp.stack([t.distance for t in self.tracks]), jnp.stack([t.lateral for t in self.tracks]),
                            t0.spacing, "batch")
            out = jax.vmap(lambda t: self._track_measures(x, t, eta, mu, system))(stacked)
        else:
            per = [self._track_measures(x, t, eta, mu, system) for t in self.tracks]
            out = {k: jnp.stack([d[k] for d in per]) for k in per[0]}
        out["abscissa"], out["min_damping"] = stability_measures(system.A)
        return out

    def from_measures(self, m, budget=None):
        """(objective, c) from measures: objective in mm/s^2 (mrad/s^2), c <= 0 feasible."""
        budget = self.budget if budget is None else budget
        obj = sum(w * jnp.mean(m[k]) for k, w in self.objective) * 1e3
        L = self.limits
        ks = L.peak_aggregate == "ks"
        pk = lambda exact, smooth: m[smooth] if ks else m[exact]  # noqa: E731
        q = self.energy_quantile
        if q is None:
            cs = [(m["W"] - budget) / ENERGY_SCALE_J]
        else:  # Gaussian estimate of the q-quantile of the level-free ratio over the realisations
            w = m["W_norm"]
            cs = [(jnp.mean(w) + _normal_quantile(q) * jnp.std(w, ddof=1))[None] * ENERGY_QUANTILE_SCALE]
        cs += [(pk("secondary_max", "secondary_ks") - L.secondary_stroke_m) / L.secondary_stroke_m,
              (pk("primary_max", "primary_ks") - L.primary_deflection_m) / L.primary_deflection_m]
        if self.actuator_model == "electromechanical":
            cs += [(pk("peak_motor_speed_rpm", "motor_speed_ks_rpm") - L.motor_speed_rpm) / L.motor_speed_rpm,
                   (pk("peak_torque", "peak_torque_ks") - L.peak_torque_Nm) / L.peak_torque_Nm,
                   (m["rms_torque"] - L.rms_torque_Nm) / L.rms_torque_Nm]
        cs.append(((m["abscissa"] + L.stability_margin) * 10.0)[None])
        if self.actuator_model == "electromechanical":
            cs.append(((L.min_damping_ratio - m["min_damping"]) * 100.0)[None])
        return obj, jnp.concatenate(cs)

    def report(self, x, eta=None, mu=None, budget=None, measures=None) -> dict:
        """JSON-ready per-track values in the paper's units."""
        m = self.compiled_measures(x, eta, mu) if measures is None else measures
        obj, c = self.from_measures(m, budget)
        tracks = {}
        for j, name in enumerate(self.track_names):
            d = {"ride": {k: float(m[k][j]) * 1e3 for k in RIDE_KEYS},
                 "W_J": float(m["W"][j]), "W_exact_J": float(m["W_exact"][j]),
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


CoDesignProblem._PROGRAMS = compiled_programs(CoDesignProblem, "codesign")

#: the name used before the library redesign
Problem = CoDesignProblem
