"""Robust journeys (#28 item 4): one speed schedule self-powered on a share Q of a route's journeys.

A journey is the route with every segment's track a realisation of that segment's class (its own Welch PSD and
RMS: the study layer draws them) and every speed scaled by the journey's speed factor. The chance constraint is
the normal tolerance bound of :mod:`._chance` (docs/chance_constraints.md) over the training journeys'
w_i = W_i / (E+_i + |E-_i|) (journey sums, eq 14):

    mean(w) + k sd(w) <= 0,    k = tolerance_factor(N, Q, beta),

with confidence 1 - beta that a share >= Q of the journeys is self-powered, where w is normal over them (checked
at the optimum). The objective is the mean journey ride of the training journeys; strokes, curving and the
actuator limits hold on every training journey, stability at every speed of every speed level's grid.

Journeys of one speed level share one compiled program (:class:`JourneySet`: the segment speeds are static, as
in :class:`JourneyProblem`; the tracks are arrays, vmapped in chunks of a fixed size so that training and fresh
journeys reuse it). :class:`RobustJourneyProblem` pools the levels in NumPy: its values and Jacobian are the
pooled function of the sets' per-journey values and Jacobians (the chain rule through a small jitted function).
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._programs import Program
from ..track import Route
from ._chance import DEFAULT_BETA, MIN_NORMAL_REALISATIONS, normal_tail_check, tolerance_factor
from ._journey import JourneyProblem
from ._problem import ENERGY_QUANTILE_SCALE, ENERGY_SCALE_J, AbstractProblem, _design_arg

#: journeys per vmapped chunk of a :class:`JourneySet` program (the last chunk is padded by repeating a journey)
CHUNK = 8


class JourneySet(eqx.Module):
    """Journeys of one route layout at one set of segment speeds: the route's :class:`JourneyProblem` (its
    structure) and the stacked lines of every journey.

    Arguments:
        problem: the first journey's :class:`JourneyProblem` (layout, speeds, space, actuator, limits).
        routes: the journeys (Routes of ``problem``'s layout and speeds; their track names equal the
            first's, so that they share its compiled program).
    """

    problem: JourneyProblem
    lines: tuple
    journeys: int = eqx.field(static=True)
    #: one chunk's evaluation: the first journey's problem (its structure; its own lines unused), x, the lines
    _program: ClassVar[Program] = Program("journey_set", lambda prob, x, lines: chunk_evaluation(prob, x, lines))

    def __init__(self, problem: JourneyProblem, routes):
        if not isinstance(problem, JourneyProblem):
            raise ValueError(f"problem: expected a JourneyProblem, got {type(problem).__name__}")
        routes = list(routes)
        if not routes:
            raise ValueError("routes: a journey set needs at least one journey")
        per = [_lines_of(problem, r, j) for j, r in enumerate(routes)]
        self.problem, self.journeys = problem, len(routes)
        self.lines = tuple(jax.tree_util.tree_map(lambda *a: np.stack(a), *[ls[i] for ls in per])
                           for i in range(len(problem.lines)))

    @property
    def chunks(self) -> int:
        return -(-self.journeys // CHUNK)

    def chunk_lines(self, c: int) -> tuple:
        """The lines of chunk c (CHUNK journeys; the last padded by repeating its last journey)."""
        idx = np.minimum(np.arange(c * CHUNK, (c + 1) * CHUNK), self.journeys - 1)
        return tuple(jax.tree_util.tree_map(lambda a: a[idx], line) for line in self.lines)

    def evaluation(self, x) -> tuple:
        """(rows, Jacobian, measures) of every journey (NumPy), chunk by chunk through the compiled program."""
        outs = [self._program(self.problem, _design_arg(x), self.chunk_lines(c)) for c in range(self.chunks)]
        n = self.journeys
        v = np.concatenate([np.asarray(o[0]) for o in outs])[:n]
        J = np.concatenate([np.asarray(o[1]) for o in outs])[:n]
        m = {k: np.concatenate([np.asarray(o[2][k]) for o in outs])[:n] for k in outs[0][2]}
        return v, J, m


def journey_sets(routes, **problem) -> tuple[list, list]:
    """(sets, order): the journeys ``routes`` (Routes of one layout) grouped into :class:`JourneySet` s by their
    segment speeds (in order of first appearance), each set's structure a :class:`JourneyProblem` of its first
    journey with the keyword arguments ``problem`` (p, space, actuator, store, limits); ``order``: the journeys'
    indices set by set."""
    groups = {}
    for i, r in enumerate(routes):
        groups.setdefault(tuple(s.speed for s in r.segments), []).append(i)
    sets = [JourneySet(JourneyProblem(routes[idx[0]], **problem), [routes[i] for i in idx]) for idx in groups.values()]
    return sets, [i for idx in groups.values() for i in idx]


def journey_vectors(prob: JourneyProblem, x, lines):
    """(rows (journeys, 2 + len(c)): [ride, c..., E+ + |E-|] per journey (ride in mm/s^2 as ``prob``'s objective,
    c its constraints, the journey's work throughput in J), the per-journey measures) of journeys of ``prob``'s
    layout whose lines ``lines`` carry a leading journey axis."""
    loops, units, stability = prob.closed_loops(x)
    m = jax.vmap(lambda ls: prob.segment_measures(x, loops, units, ls))(lines)

    def one(mj):
        f, c = prob.from_measures({**mj, **stability})
        return jnp.concatenate([f[None], c, jnp.sum(mj["W"] / mj["W_norm"])[None]])

    return jax.vmap(one)(m), m


def chunk_evaluation(prob: JourneyProblem, x, lines):
    """(rows, d rows / d x (journeys, rows, design), measures) of :func:`journey_vectors`: forward mode."""
    x = jnp.asarray(x)
    (v, m), jvp = jax.linearize(lambda z: journey_vectors(prob, z, lines), x)
    J = jax.vmap(lambda t: jvp(t)[0], out_axes=2)(jnp.eye(x.shape[0]))
    return v, J, m


def _lines_of(problem: JourneyProblem, route: Route, j: int) -> tuple:
    """The joined lines of ``route`` for ``problem``'s layout (refused where its layout or speeds differ)."""
    other = JourneyProblem(route, problem.p, problem.space, problem.actuator, problem.store, budget=problem.budget,
                           limits=problem.limits, smooth_width=problem.smooth_width, substeps=problem.substeps)
    if other.layout != problem.layout:
        raise ValueError(f"routes: journey {j + 1} has another layout (segments, samples, speeds or names) than "
                         "the first; a journey set needs one layout")
    return other.lines


class RobustJourneyProblem(AbstractProblem):
    """Best mean journey ride of the training journeys subject to the normal tolerance bound on their work
    ratios (self-powered on a share >= ``q`` of the journeys with confidence 1 - ``beta``), every journey's
    strokes, curving and actuator limits, and stability at every speed level's grid (module docstring).

    Arguments:
        sets: the :class:`JourneySet` s (one per speed level) of the training journeys; they share one
            :class:`ScheduleSpace`, actuator and store.
        q: the share of journeys to be self-powered, 0.5 <= q < 1.
        beta: 1 - confidence of the tolerance bound, 0 < beta < 0.5.
        labels: one name per journey (e.g. its seed and speed factor), set by set; default ``j1``, ``j2``...
    """

    sets: tuple
    q: float = eqx.field(static=True)
    beta: float = eqx.field(static=True)
    labels: tuple = eqx.field(static=True)
    values_from_jacobian: ClassVar[bool] = True

    def __init__(self, sets, q: float, beta: float = DEFAULT_BETA, labels=None):
        self.sets = tuple(sets)
        self.q, self.beta = float(q), float(beta)
        n = sum(s.journeys for s in self.sets) if self.sets else 0
        self.labels = tuple(labels) if labels is not None else tuple(f"j{i + 1}" for i in range(n))

    @classmethod
    def from_journeys(cls, routes, q: float, beta: float = DEFAULT_BETA, *, labels=None, p=None, space=None,
                      actuator=None, store=None, limits=None) -> "RobustJourneyProblem":
        """The problem over the journeys ``routes`` (Routes of one layout; journeys of equal segment speeds share
        a :class:`JourneySet`, in order of first appearance), each set's structure a :class:`JourneyProblem`
        with ``p``, ``space``, ``actuator``, ``store`` and ``limits``."""
        routes = list(routes)
        labels = list(labels) if labels is not None else [f"j{i + 1}" for i in range(len(routes))]
        if len(labels) != len(routes):
            raise ValueError(f"labels: one per journey ({len(routes)}), got {len(labels)}")
        sets, order = journey_sets(routes, p=p, space=space, actuator=actuator, store=store, limits=limits)
        return cls(sets, q, beta, [labels[i] for i in order])

    def __check_init__(self):
        if not self.sets or not all(isinstance(s, JourneySet) for s in self.sets):
            raise ValueError("sets: one or more JourneySet (the training journeys, one set per speed level)")
        first = self.sets[0].problem
        for s in self.sets[1:]:
            if not all(eqx.tree_equal(getattr(s.problem, k), getattr(first, k)) for k in ("space", "actuator", "store")):
                raise ValueError("sets: every journey set needs one ScheduleSpace, actuator and store")
        if not (0.5 <= self.q < 1.0):
            raise ValueError(f"q: the share of self-powered journeys, 0.5 <= q < 1, got {self.q:g}")
        if not (0.0 < self.beta < 0.5):
            raise ValueError(f"beta: 1 - confidence, 0 < beta < 0.5, got {self.beta:g}")
        if self.journeys < MIN_NORMAL_REALISATIONS:
            raise ValueError(f"sets: the normal tolerance bound needs at least {MIN_NORMAL_REALISATIONS} training "
                             f"journeys, got {self.journeys}")
        if first.budget != 0.0:
            raise ValueError("budget: a robust journey design bounds W / (E+ + |E-|): its journey problems need budget 0")
        if len(self.labels) != self.journeys:
            raise ValueError(f"labels: one per journey ({self.journeys}), got {len(self.labels)}")

    journeys = property(lambda self: sum(s.journeys for s in self.sets))
    space = property(lambda self: self.sets[0].problem.space)
    budget = property(lambda self: 0.0)
    limits = property(lambda self: self.sets[0].problem.limits)
    actuator = property(lambda self: self.sets[0].problem.actuator)
    store = property(lambda self: self.sets[0].problem.store)
    p = property(lambda self: self.sets[0].problem.p)

    @property
    def tolerance_factor(self) -> float:
        """k of mean(w) + k sd(w) <= 0 for the training journeys (normal tolerance factor)."""
        return tolerance_factor(self.journeys, self.q, self.beta)

    def _rows(self) -> tuple:
        """Per set: (per-journey rows, shared rows) of its journey problem's vector: the segments' constraints
        hold on each journey; stability (each set's own speed grid) and the actuator's global rows once per set."""
        shared = set(self.actuator.extra_global)
        out = []
        for s in self.sets:
            names = s.problem.constraint_names()
            per_set = tuple(i + 1 for i, n in enumerate(names) if n.startswith("stability[") or n in shared)
            out.append((tuple(i + 1 for i in range(1, len(names)) if i + 1 not in per_set), per_set))
        return tuple(out)

    def constraint_names(self) -> list[str]:
        out, labels = [f"W_ratio_tolerance_bound[{self.q:g}]"], iter(self.labels)
        for s, (pj, _) in zip(self.sets, self._rows()):
            names = s.problem.constraint_names()
            out += [f"{lab}:{names[i - 1]}" for lab in [next(labels) for _ in range(s.journeys)] for i in pj]
        for k, (s, (_, ps)) in enumerate(zip(self.sets, self._rows())):
            names = s.problem.constraint_names()
            out += [f"set{k + 1}:{names[i - 1]}" for i in ps]
        return out

    def pooled(self, rows):
        """[objective, c...] from the sets' per-journey rows (a tuple of (journeys, rows) arrays; traceable)."""
        return _pooled(tuple(jnp.asarray(r) for r in rows), self.tolerance_factor, self._rows())

    def measures(self, x):
        x = jnp.asarray(x)
        return {"rows": tuple(journey_vectors(s.problem, x, s.lines)[0] for s in self.sets)}

    def from_measures(self, m):
        v = self.pooled(m["rows"])
        return v[0], v[1:]

    def set_evaluations(self, x) -> list:
        """Each set's (rows, Jacobian, measures) at x (NumPy; the sets' compiled programs)."""
        return [s.evaluation(x) for s in self.sets]

    def compiled_jacobian(self, x, evaluations=None):
        ev = self.set_evaluations(x) if evaluations is None else evaluations
        rows = tuple(e[0] for e in ev)
        k, idx = self.tolerance_factor, self._rows()
        v, vjp = jax.vjp(lambda *r: _pooled(r, k, idx), *map(jnp.asarray, rows))
        dG = jax.vmap(vjp)(jnp.eye(v.shape[0]))  # per set: (outputs, journeys, rows)
        J = sum(np.einsum("ojr,jrx->ox", np.asarray(d), e[1]) for d, e in zip(dG, ev))
        return np.asarray(v), J

    def compiled_evaluation(self, x):
        ev = self.set_evaluations(x)
        v, _ = self.compiled_jacobian(x, ev)
        return {"sets": ev}, (v[0], v[1:])

    def journey_table(self, ev) -> dict:
        """Per training journey (label order): ride y_ca (mm/s^2, the objective's), W (J, smoothed as in the
        constraint), W_exact (J), E+ + |E-| (J) and w = W / (E+ + |E-|)."""
        ride, W, T = (np.concatenate([e[0][:, i] for e in ev]) for i in (0, 1, -1))
        W = W * ENERGY_SCALE_J
        W_exact = np.concatenate([np.sum(e[2]["W_exact"], axis=1) for e in ev])
        return {"label": list(self.labels), "yca_mm_s2": ride.tolist(), "W_J": W.tolist(),
                "W_exact_J": W_exact.tolist(), "throughput_J": T.tolist(), "W_ratio": (W / T).tolist()}

    def report(self, x, evaluation=None) -> dict:
        """JSON-ready: ``objective`` (mean journey y_ca, mm/s^2), ``constraints``, ``journeys`` (the per-journey
        table of :meth:`journey_table`), ``chance_constraint`` (Q, beta, k, training violations, Shapiro-Wilk p
        and the violations' binomial p) and the ``schedule``."""
        m, (obj, c) = self.compiled_evaluation(x) if evaluation is None else evaluation
        table = self.journey_table(m["sets"])
        tail = normal_tail_check(table["W_ratio"], self.q, self.beta)
        chance = {"method": "normal tolerance bound: mean + k sd of W/(E+ + |E-|) over the training journeys <= 0",
                  "Q": self.q, "beta": self.beta, "confidence": 1.0 - self.beta, "journeys": self.journeys,
                  "tolerance_factor": self.tolerance_factor, "training_violations": tail["training_violations"],
                  "shapiro_wilk_p": tail["shapiro_wilk_p"], "violations_binomial_p": tail["violations_p"],
                  "assumption_holds": bool(tail["violations_p"] >= self.beta)}
        return {"objective": float(obj), "constraints": dict(zip(self.constraint_names(), map(float, np.asarray(c)))),
                "journeys": table, "chance_constraint": chance, "schedule": self.describe(x)}

    def describe(self, x) -> dict:
        return self.space.describe(x)


def _pooled(rows, k, index):
    """[mean ride, tolerance bound (scaled), every journey's own rows (set by set), every set's shared rows];
    ``index``: per set (its per-journey rows, its shared rows)."""
    w = jnp.concatenate([r[:, 1] * ENERGY_SCALE_J / r[:, -1] for r in rows])
    bound = jnp.mean(w) + k * jnp.std(w, ddof=1)
    ride = jnp.mean(jnp.concatenate([r[:, 0] for r in rows]))
    own = [r[:, jnp.asarray(pj)].reshape(-1) for r, (pj, _) in zip(rows, index)]
    shared = [r[0, jnp.asarray(ps)] for r, (_, ps) in zip(rows, index) if ps]
    return jnp.concatenate([ride[None], (bound * ENERGY_QUANTILE_SCALE)[None], *own, *shared])
