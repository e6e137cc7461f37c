"""Speed-scheduled journey design (#28): the best ride over a route subject to the journey's energy.

A route (:mod:`railsusp_jax.track` ``load_route``) runs its segments at their own speeds; the works depend
strongly on speed (the wheelset input and the creep forces move with V), so one set of LQR weights is neither the
best ride nor self-powered at every speed. :class:`ScheduleSpace` makes the weights a function of speed: the
log of every free weight piecewise linear in V between knots (constant beyond the outer knots), the actuator's
free entries (k_t, the screw pitch n, r_arm, the PI gains; c_eq follows from them, eq 17) shared by all speeds.
One knot is the unscheduled design.

:class:`JourneyProblem` simulates the route as ``simulate_journey`` does (consecutive segments without a stop are
pieces of one line, the state carried over the boundary; a stop restarts at rest), with each segment's Riccati
equation solved at its own speed, and minimises the journey ride (time-weighted RMS over the running time, or a
smooth maximum of the segments' ride) subject to the journey's net energy W <= budget (summed over segments,
eq 14), per-segment strokes, curving (each segment's ``cant_deficiency``), the actuator's force/power or motor
limits, and closed-loop stability on a dense grid of speeds across the envelope (between and beyond the
knots: the scheduled loop must be stable at every speed it can be run at). Gradients: forward mode through the
Riccati tangent and the FOH recurrence of every segment (checked against central differences in
tests/design/test_journey.py).
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._programs import Program
from ..control import SpeedSchedule, lqr_design
from ..metrics import absmax, ks_max, quasi_static_stroke, ride_indices, stability_measures
from ..model import VehicleParams, active_plant
from ..simulate import FOHSimulator, wheelset_inputs
from ..simulate._engines import require_covers_vehicle
from ..track import Route, joined_line, route_runs
from ._actuators import AbstractActuator, ElectromechanicalActuator, IdealActuator, Store
from ._baselines import OnLine
from ._problem import (ENERGY_SCALE_J, AbstractProblem, Limits, _design_arg, check_budget, check_losses,
                       curving_measures)
from ._space import DesignSpace

#: stability is checked at this many speeds spread over the envelope (besides the knots and segment speeds)
STABILITY_GRID = 25
#: SLSQP's ftol for journey designs: the journey ride to ~1e-6 relative (measured on the bundled route: 39
#: iterations from K_o instead of 73 at the default 1e-10, the optimum 5e-6 relative higher)
JOURNEY_FTOL = 1e-6
#: sharpness of the smooth maximum of the segments' ride (1 / (mm/s^2)): bias <= ln(segments) / 20 mm/s^2
WORST_SEGMENT_SHARPNESS = 20.0


class ScheduleSpace(eqx.Module):
    """The free weights of ``base`` at each speed knot (log-linear in V between knots, held beyond them) and
    ``base``'s free actuator entries, shared by all speeds.

    Arguments:
        base: the :class:`DesignSpace` of one design (its names, bounds, fixed and start values).
        knots_m_s: increasing speeds (m/s) of the schedule's knots; one knot: an unscheduled design.
    """

    base: DesignSpace
    knots_m_s: tuple = eqx.field(static=True)

    def __init__(self, base: DesignSpace | str = "rho", knots_m_s=(50.0,)):
        self.base = DesignSpace.from_spec(base)
        knots = tuple(float(v) for v in np.atleast_1d(np.asarray(knots_m_s, dtype=float)))
        self.knots_m_s = knots

    def __check_init__(self):
        k = np.asarray(self.knots_m_s)
        if k.size < 1 or not np.all(np.isfinite(k)) or np.any(k <= 0) or np.any(np.diff(k) <= 0):
            raise ValueError(f"knots_m_s: one or more increasing speeds > 0 (m/s), got {list(self.knots_m_s)}")
        if not self.scheduled:
            raise ValueError(f"space: no LQR weight is free in {self.base.names}; a schedule needs one")

    @property
    def scheduled(self) -> tuple[str, ...]:
        """The free weights of the base space (scheduled at every knot)."""
        return tuple(n for n in self.base.names if n.startswith("rho"))

    @property
    def shared(self) -> tuple[str, ...]:
        """The free actuator entries (one value at every speed)."""
        return tuple(n for n in self.base.names if not n.startswith("rho"))

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(f"{n}@{v:g}" for v in self.knots_m_s for n in self.scheduled) + self.shared

    @property
    def bounds(self) -> tuple:
        b = dict(zip(self.base.names, self.base.bounds))
        return tuple(b[n] for _ in self.knots_m_s for n in self.scheduled) + tuple(b[n] for n in self.shared)

    @property
    def size(self) -> int:
        return len(self.names)

    # the fixed values a report and a checkpoint signature read
    @property
    def rho(self):
        return self.base.rho

    @property
    def actuator(self):
        return self.base.actuator

    @property
    def uses_actuator(self) -> bool:
        return self.base.uses_actuator

    def x0(self) -> np.ndarray:
        """Log of the base space's starting values at every knot."""
        return self.expand(self.base.x0())

    def expand(self, x_base) -> np.ndarray:
        """A schedule vector holding the one design ``x_base`` (a base-space vector) at every speed."""
        x_base = np.asarray(x_base, dtype=float)
        v = dict(zip(self.base.names, x_base))
        return np.array([v[n] for _ in self.knots_m_s for n in self.scheduled] + [v[n] for n in self.shared])

    def log_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        b = np.log(np.asarray(self.bounds, dtype=float).reshape(-1, 2))
        return b[:, 0], b[:, 1]

    def interpolation(self, speed: float) -> np.ndarray:
        """Weights (knots,) of the knots' values at ``speed`` (m/s): linear between knots, the end value beyond."""
        return _hat(self.knots_m_s, float(speed))

    def at_speed(self, x, speed: float):
        """The base-space vector of the scheduled design at ``speed`` (m/s): log-weights interpolated."""
        return self.at_weights(x, jnp.asarray(self.interpolation(speed)))

    def at_weights(self, x, h):
        """The base-space vector whose log-weights are the knots' combined with interpolation weights ``h``."""
        x = jnp.asarray(x)
        k, s = len(self.knots_m_s), len(self.scheduled)
        log_w = h @ x[: k * s].reshape(k, s)
        v = dict(zip(self.scheduled, log_w)) | dict(zip(self.shared, x[k * s:]))
        return jnp.stack([v[n] for n in self.base.names])

    def schedule(self, x) -> SpeedSchedule:
        """The design x as a :class:`~railsusp_jax.control.SpeedSchedule` (the actuator's entries as extras)."""
        return SpeedSchedule.from_dict(self.describe(x))

    def describe(self, x) -> dict:
        """JSON: ``knots_m_s`` and each scheduled weight's raw value per knot (rho1..rho4, rho4 in N^-2), and the
        actuator's entries where any is free."""
        x = np.asarray(x, dtype=float)
        per = [self.base.describe(np.asarray(self.at_speed(x, v))) for v in self.knots_m_s]
        out = {"knots_m_s": list(self.knots_m_s)}
        for n in ("rho1", "rho2", "rho3", "rho4"):
            out[n] = [float(d[n]) for d in per]
        out.update({k: v for k, v in per[0].items() if not k.startswith("rho")})
        return out


def _hat(knots, v: float) -> np.ndarray:
    """Piecewise-linear interpolation weights of the knots at v (the end knot's value beyond the ends)."""
    k = np.asarray(knots, dtype=float)
    return np.array([np.interp(v, k, e) for e in np.eye(k.size)]) if k.size > 1 else np.ones(1)


class JourneyProblem(AbstractProblem):
    """Best journey ride subject to the journey's net energy, per-segment strokes, curving and actuator limits,
    and stability at every speed of the envelope (module docstring).

    Arguments:
        route: the :class:`~railsusp_jax.track.Route`.
        p: the vehicle (its speed is each segment's).
        space: a :class:`ScheduleSpace` (default: rho1, rho3, rho4 free, rho2 the gauge, one knot at the
            route's time-weighted mean speed).
        actuator: ``IdealActuator(eta)`` (default eta 0.35) or ``ElectromechanicalActuator()``.
        store: the storage loss (:class:`Store`, mu).
        budget: the journey may draw this much net energy (J; 0: self-powered over the journey).
        worst_segment: minimise a smooth maximum of the segments' y_ca instead of the journey's time-weighted RMS.
        limits: the constraint :class:`Limits` (``lateral_acceleration_m_s2``: the curving default of segments
            without a ``cant_deficiency``).
        smooth_width, substeps: as :class:`CoDesignProblem`.
    """

    lines: tuple
    p: VehicleParams
    space: ScheduleSpace
    actuator: AbstractActuator
    store: Store
    budget: float
    #: per run: per segment (first sample, end sample, speed m/s, curving acceleration m/s^2, name)
    layout: tuple = eqx.field(static=True)
    worst_segment: bool = eqx.field(static=True)
    limits: Limits = eqx.field(static=True)
    smooth_width: float | None = eqx.field(static=True)
    substeps: int = eqx.field(static=True)
    stability_speeds: tuple = eqx.field(static=True)
    route_name: str = eqx.field(static=True)
    #: one program serves values, Jacobians and reports (:meth:`full_evaluation`): one compilation per structure
    _program: ClassVar[Program] = Program("journey_full", lambda prob, x: prob.full_evaluation(x))
    values_from_jacobian: ClassVar[bool] = True

    def __init__(self, route: Route, p: VehicleParams | None = None, space: ScheduleSpace | None = None,
                 actuator: AbstractActuator | None = None, store: Store | None = None, *, budget: float = 0.0,
                 worst_segment: bool = False, limits: Limits | None = None, smooth_width: float | None = 0.01,
                 substeps: int | None = None):
        if not isinstance(route, Route):
            raise ValueError(f"route: expected a Route (railsusp_jax.track.load_route), got {type(route).__name__}")
        self.p = VehicleParams() if p is None else p
        self.space = ScheduleSpace("rho", (mean_speed(route),)) if space is None else space
        self.actuator = IdealActuator() if actuator is None else actuator
        self.store = Store() if store is None else store
        self.budget, self.worst_segment = float(check_budget(budget)), bool(worst_segment)
        self.limits, self.smooth_width = limits or Limits(), smooth_width
        self.substeps = int(substeps if substeps is not None else (8 if self.actuator.substepped else 1))
        lines, layout = [], []
        default_a = self.limits.lateral_acceleration_m_s2
        for run in route_runs(route):
            segs = [route.segments[i] for i in run]
            line, starts = joined_line([s.track for s in segs])
            ends = starts[1:] + [int(line.n_samples)]
            lines.append(line)
            layout.append(tuple((a, b, float(s.speed), default_a if s.cant_deficiency is None else float(s.cant_deficiency),
                                 s.track.name) for s, a, b in zip(segs, starts, ends)))
        self.lines, self.layout, self.route_name = tuple(lines), tuple(layout), route.name
        speeds = [s.speed for s in route.segments] + list(self.space.knots_m_s)
        grid = np.linspace(min(speeds), max(speeds), STABILITY_GRID)
        self.stability_speeds = tuple(float(v) for v in np.unique(np.r_[grid, speeds]))

    def __check_init__(self):
        if not isinstance(self.space, ScheduleSpace):
            raise ValueError(f"space: expected a ScheduleSpace, got {type(self.space).__name__}")
        if not isinstance(self.actuator, (IdealActuator, ElectromechanicalActuator)):
            raise ValueError(f"actuator: IdealActuator or ElectromechanicalActuator for a journey, got {self.actuator!r}")
        if not isinstance(self.store, Store):
            raise ValueError(f"store: expected a Store, got {self.store!r}")
        check_losses(self.actuator, self.store)
        self.actuator.check_space(self.space.base)
        if self.substeps < 1:
            raise ValueError(f"substeps: an integer >= 1, got {self.substeps}")
        span = float(np.max(np.asarray(self.p.wheelset_offsets)))
        for line in self.lines:
            require_covers_vehicle(line, span)

    @property
    def segment_names(self) -> list[str]:
        return [s[4] for run in self.layout for s in run]

    @property
    def track_names(self) -> list[str]:
        return self.segment_names

    @property
    def curving(self) -> bool:
        return any(s[3] > 0 for run in self.layout for s in run)

    def constraint_names(self) -> list[str]:
        per = ["secondary_stroke", "primary_deflection", *(["curving_stroke"] if self.curving else []),
               *self.actuator.extra_constraints]
        segs = [f"{i + 1}:{n}" for i, n in enumerate(self.segment_names)]
        return (["W_journey"] + [f"{c}[{s}]" for c in per for s in segs]
                + [f"stability[{v:g} m/s]" for v in self.stability_speeds] + list(self.actuator.extra_global))

    def systems(self, x, speeds):
        """(closed loops, settled strokes per m/s^2) of the scheduled design at each of ``speeds`` (m/s): one
        vmapped plant, Riccati solve and loop over the speeds."""
        base, H = self.space.base, jnp.asarray(np.stack([self.space.interpolation(v) for v in speeds]))

        def one(v, h):
            xs = self.space.at_weights(x, h)
            p = self.p.replace(speed=v)
            sol = lqr_design(active_plant(p), base.rho_of(xs))
            system = self.actuator.loop(p, sol, base, xs)
            return system, quasi_static_stroke(system, sol.plant.F_load, 1.0)

        return jax.vmap(one)(jnp.asarray(speeds, dtype=float), H)

    def _segment(self, system, unit, xs, w, dt, x_start, a_lat, first: bool):
        """One segment's measures from its inputs ``w`` (the boundary sample first unless ``first``)."""
        sim = FOHSimulator()(system, w, dt, x0=jnp.zeros(system.A.shape[0]) if x_start is None else x_start)
        own = jnp.arange(w.shape[0]) >= (0 if first else 1)  # the boundary sample's output is the previous segment's
        m = {k: v for k, v in ride_indices(eqx.tree_at(lambda s: s.mask, sim, own, is_leaf=lambda v: v is None)).items()
             if not k.endswith("_max")}
        m["own_samples"] = jnp.sum(own).astype(float)
        L, r = self.limits, self.limits.ks_rho
        Z = jnp.stack([sim["z1"], sim["z2"]], 1)
        m["secondary_max"], m["secondary_ks"] = absmax(Z), ks_max(Z, L.secondary_stroke_m, r)
        P1 = jnp.stack([sim[f"primary{i}"] for i in range(1, 5)], 1)
        m["primary_max"], m["primary_ks"] = absmax(P1), ks_max(P1, L.primary_deflection_m, r)
        m.update(curving_measures(Z, unit * a_lat, None, L))
        m["peak_force"] = absmax(jnp.stack([sim["U1"], sim["U2"]], 1))
        m.update(self.actuator.track_measures(sim, self.space.base, xs, self.store, self.smooth_width, L))
        m["dt"] = jnp.asarray(dt)
        return m, sim.x_final

    @property
    def segment_speeds(self) -> list[float]:
        """Each segment's speed (m/s), in running order."""
        return [s[2] for run in self.layout for s in run]

    def measures(self, x):
        """Per-segment measures (SI; stacked in running order) and the stability measures on the speed grid."""
        x = jnp.asarray(x)
        loops, units, stability = self.closed_loops(x)
        return {**self.segment_measures(x, loops, units, self.lines), **stability}

    def closed_loops(self, x) -> tuple:
        """(loops, settled strokes, stability): the closed loops and strokes per m/s^2 at the segment speeds
        (one vmapped Riccati solve over them and the stability grid) and, on the grid, ``abscissa`` (1/s) and
        ``min_damping``."""
        speeds = self.segment_speeds
        loops, units = self.systems(x, speeds + list(self.stability_speeds))
        abscissa, damping = jax.vmap(stability_measures)(loops.A[len(speeds):])
        return loops, units, {"abscissa": abscissa, "min_damping": jnp.min(damping)}

    def segment_measures(self, x, loops, units, lines) -> dict:
        """The segments' measures (stacked in running order) on the route's ``lines`` (one joined line per run)
        with the closed ``loops`` and settled strokes ``units`` at the segment speeds (first in :meth:`systems`)."""
        per, sub, i = [], self.substeps, 0
        for line, run in zip(lines, self.layout):
            w_line = wheelset_inputs(line, self.p, sub)[0]  # spatial: the speed only sets dt
            state = None
            for j, (a, b, v, a_lat, _) in enumerate(run):
                lo = a - 1 if j else 0
                system = jax.tree_util.tree_map(lambda leaf: leaf[i], loops)
                m, state = self._segment(system, units[i], self.space.at_speed(x, v), w_line[lo * sub: (b - 1) * sub + 1],
                                         float(line.spacing) / sub / v, state, a_lat, j == 0)
                per.append(m)
                i += 1
        return {k: jnp.stack([d[k] for d in per]) for k in per[0]}

    def full_evaluation(self, x):
        """(vector, d vector / d x, measures, (objective, c)): forward mode over the design variables, the
        measures carried along (the linearisation's primal output)."""
        x = jnp.asarray(x)

        def both(z):
            m = self.measures(z)
            f, c = self.from_measures(m)
            return jnp.concatenate([f[None], c]), m

        (v, m), jvp = jax.linearize(both, x)
        J = jax.vmap(lambda t: jvp(t)[0], out_axes=1)(jnp.eye(x.shape[0]))
        return v, J, m, (v[0], v[1:])

    def compiled_jacobian(self, x):
        return self._program(self, _design_arg(x))[:2]

    def compiled_evaluation(self, x):
        return self._program(self, _design_arg(x))[2:]

    def journey_ride(self, m) -> dict:
        """Journey ride (SI): each channel's RMS over the running time (samples weighted by their dt), y_ca the
        mean of the three lateral channels."""
        wt = m["own_samples"] * m["dt"]
        out = {k: jnp.sqrt(jnp.sum(wt * m[k] ** 2) / jnp.sum(wt)) for k in ("yc", "yc1", "yc2", "psic", "thetac")}
        out["yca"] = (out["yc"] + out["yc1"] + out["yc2"]) / 3.0
        return out

    def from_measures(self, m):
        """(objective in mm/s^2, c <= 0 feasible)."""
        if self.worst_segment:
            s = WORST_SEGMENT_SHARPNESS
            y = m["yca"] * 1e3
            obj = jnp.max(y) + jnp.log(jnp.sum(jnp.exp(s * (y - jnp.max(y))))) / s
        else:
            obj = self.journey_ride(m)["yca"] * 1e3
        L = self.limits
        pk = (lambda exact, smooth: m[smooth]) if L.peak_aggregate == "ks" else (lambda exact, smooth: m[exact])
        cs = [((jnp.sum(m["W"]) - self.budget) / ENERGY_SCALE_J)[None],
              (pk("secondary_max", "secondary_ks") - L.secondary_stroke_m) / L.secondary_stroke_m,
              (pk("primary_max", "primary_ks") - L.primary_deflection_m) / L.primary_deflection_m]
        if self.curving:
            cs.append((pk("curving_max", "curving_ks") - L.secondary_stroke_m) / L.secondary_stroke_m)
        cs += self.actuator.constraints(m, L, pk)
        cs.append((m["abscissa"] + L.stability_margin) * 10.0)
        cs += self.actuator.global_constraints(m, L)
        return obj, jnp.concatenate(cs)

    def describe(self, x) -> dict:
        return self.space.describe(x)

    def report(self, x, evaluation=None) -> dict:
        """JSON-ready: ``objective`` (mm/s^2), ``constraints``, ``journey`` (ride mm/s^2, mrad/s^2; W_J, the sum
        of the segments' exact W), ``segments`` (per segment: track, speed_m_s, ride, W_J, strokes mm, curving
        stroke mm, peak force N), ``schedule`` (the design), ``spectral_abscissa`` (the largest over the speed
        grid, 1/s) and ``stability_speeds_m_s``."""
        m, (obj, c) = self.compiled_evaluation(x) if evaluation is None else evaluation
        m = {k: np.asarray(v) for k, v in m.items()}
        ride = {k: float(v) * 1e3 for k, v in self.journey_ride(m).items()}
        segs = []
        for j, (name, v) in enumerate(zip(self.segment_names, self.segment_speeds)):
            d = {"track": name, "speed_m_s": v, "ride": {k: float(m[k][j]) * 1e3 for k in ("yc", "yc1", "yc2", "yca",
                                                                                          "psic", "thetac")},
                 "W_J": float(m["W_exact"][j]), "secondary_stroke_mm": float(m["secondary_max"][j]) * 1e3,
                 "primary_deflection_mm": float(m["primary_max"][j]) * 1e3,
                 "curving_stroke_mm": float(m["curving_max"][j]) * 1e3, "peak_force_N": float(m["peak_force"][j])}
            d.update(self.actuator.track_report(m, j))
            segs.append(d)
        return {"objective": float(obj), "constraints": dict(zip(self.constraint_names(), map(float, np.asarray(c)))),
                "journey": {"ride": ride, "W_J": float(np.sum(m["W_exact"])), "W_smooth_J": float(np.sum(m["W"]))},
                "segments": segs, "schedule": self.describe(x),
                "spectral_abscissa": float(np.max(m["abscissa"])), "min_damping_ratio": float(m["min_damping"]),
                "stability_speeds_m_s": list(self.stability_speeds)}


def mean_speed(route: Route) -> float:
    """The route's time-weighted mean running speed (m/s): length / running time."""
    L = sum(float(s.track.length) for s in route.segments)
    T = sum(float(s.track.length) / s.speed for s in route.segments)
    return L / T if T > 0 else float(route.segments[0].speed)



def tied_design(problem: JourneyProblem):
    """The best single (unscheduled) design's problem: ``problem`` with one value of every free weight at all
    knots (its base space's design vector), on ``problem``'s compiled program (an :class:`OnLine` subspace)."""
    sp = problem.space
    k, s = len(sp.knots_m_s), len(sp.scheduled)
    names = sp.base.names
    E = np.zeros((sp.size, len(names)))
    for i in range(k):
        for j, n in enumerate(sp.scheduled):
            E[i * s + j, names.index(n)] = 1.0
    for j, n in enumerate(sp.shared):
        E[k * s + j, names.index(n)] = 1.0
    return OnLine(problem, sp.base, np.zeros(sp.size), E)


def family_design(problem: JourneyProblem):
    """K_o's family held to the journey's constraints: rho4 alone free, the same at every speed, every other
    entry at the base space's fixed and start values (K_o's weights and the actuator), on ``problem``'s compiled
    program. Raises ValueError where rho4 is not free in ``problem``'s space."""
    sp = problem.space
    if "rho4" not in sp.scheduled:
        raise ValueError(f"space: K_o's family varies rho4, which is not free in {sp.base.names}")
    line = DesignSpace.create(("rho4",), rho=sp.base.rho, actuator=sp.base.actuator,
                              bounds={"rho4": sp.base.bounds[sp.base.names.index("rho4")]},
                              tie_back_emf=sp.base.tie_back_emf)
    rows = [i for i, n in enumerate(sp.names) if n.split("@")[0] == "rho4"]
    offset = np.asarray(sp.x0(), dtype=float).copy()
    offset[rows] = 0.0
    E = np.zeros((sp.size, 1))
    E[rows, 0] = 1.0
    return OnLine(problem, line, offset, E)
