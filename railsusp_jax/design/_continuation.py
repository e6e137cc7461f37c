"""Design maps by continuation on the one variable the energy constraint depends on.

Ideal actuator (eq 14): with the design's mechanical works A+, A- (J, >= 0),

    W = (1 + eta) A+ - (1 - mu)(1 - eta) A-  <= 0   <=>   A+ / A- <= r(eta, mu) = (1 - mu)(1 - eta) / (1 + eta),

and every other constraint is independent of (eta, mu): the best ride over the whole (eta, mu)
plane is one function y*(r). The eq (17) model and the electromechanical loop have
W = E+ - (1 - mu) E-, so their map is y*(s) with s = 1 - mu.

:class:`Continuation` (a solver of :func:`~railsusp_jax.design.optimize`) solves the co-design problem at nodes of the path parameter (r, or
s), ascending from the most energy-constrained end, each SLSQP solve warm-started from its
neighbour (optionally with a secant predictor). By the envelope theorem the slope of the
optimum follows from the energy multipliers, dy*/ds = sum_t lambda_t dc_t/ds at fixed design
(c_t = W_t / 10 J is affine in eta and in mu, so dc_t/ds is exact from two evaluations), and
y* between nodes is the cubic Hermite interpolant of (y*, dy*/ds). Every interval is checked
at its midpoint by another solve (the measured interpolation error, reported) and then split
there; an interval whose check fails the tolerance, or whose ends differ in active set (the
kink where the energy constraint lets go, or a jump of the design
by more than a factor e: a change of branch), is bisected until it passes or is narrower than
``min_width``, and the grid points inside such a narrow interval are solved directly from both ends' designs.
Designs between nodes are shape-preserving (PCHIP) interpolants of the node designs.
"""

from __future__ import annotations

import dataclasses
import time
from typing import NamedTuple

import equinox as eqx
import numpy as np
import scipy.interpolate

from ._actuators import work_ratio_bound  # noqa: F401  (re-exported: the map's axis)
from ._solution import RESULTS, OptimizationError
from ._solvers import SLSQP, AbstractSolver


class MapStats(NamedTuple):
    """Solves, wall seconds, the measured interpolation error bound and the grid points solved directly."""

    solves: int
    seconds: float
    error_bound: float
    direct: int


@dataclasses.dataclass(frozen=True)
class MapNode:
    """One solve of the continuation: path parameter ``s``, the (eta, mu) it was solved at, the
    optimum ``objective`` (mm/s^2) and its slope dy*/ds, design and solver facts."""

    s: float
    eta: float | None  #: None for an actuator without eta
    mu: float
    objective: float
    slope: float
    x: np.ndarray
    design: dict
    energy_multiplier: float
    active: tuple
    at_bounds: tuple
    iterations: int
    kkt_residual: float
    role: str = "node"  #: "node" (initial), "check" (interval midpoint, then a node), "direct" (a grid point)

    def to_dict(self) -> dict:
        return {"s": self.s, "eta": self.eta, "mu": self.mu, "objective": self.objective, "slope": self.slope,
                "design": self.design, "energy_multiplier": self.energy_multiplier, "active": list(self.active),
                "at_bounds": list(self.at_bounds), "iterations": self.iterations,
                "kkt_residual": self.kkt_residual, "role": self.role}


@dataclasses.dataclass(frozen=True)
class DesignMap:
    """Best ride over an (eta, mu) grid (``objective[i, j]`` at ``etas[i]``, ``mus[j]``; mm/s^2) with
    the optimal design per point (``x`` in log coordinates, ``design`` raw), from the continuation
    ``nodes`` along the path parameter ``axis`` ("r" for the ideal actuator, "1-mu" otherwise).

    ``checks``: every midpoint check (s, interpolated, solved, relative error, max |d log x| of the
    interpolated design); ``error_bound``: the largest relative error of an accepted check
    (the interpolant finally used has the checked midpoints as nodes as well, so its error is
    smaller still); ``direct``: grid points solved on their own (inside a kink); ``infeasible``:
    grid points where no feasible design was found (objective NaN)."""

    axis: str
    etas: np.ndarray
    mus: np.ndarray
    s: np.ndarray
    objective: np.ndarray
    x: np.ndarray
    design: dict
    nodes: tuple
    checks: tuple
    error_bound: float
    direct: np.ndarray
    infeasible: np.ndarray
    names: tuple
    solves: int
    seconds: float
    tolerance: float

    @property
    def result(self) -> RESULTS:
        """``successful`` where every grid point has a design, else ``infeasible``."""
        return RESULTS.infeasible if np.any(self.infeasible) else RESULTS.successful

    @property
    def stats(self) -> MapStats:
        return MapStats(self.solves, self.seconds, self.error_bound, int(np.sum(self.direct)))


def endpoint_vectors(problem, x, name: str, at: dict):
    """[objective, c] of design x at ``name`` ("eta" or "mu") = 0 and = 1, the other held at ``at[...]``:
    c is affine in eta at fixed mu and in mu at fixed eta (eq 14, and W = E+ - (1 - mu) E-), so the two ends
    give every c exactly on the whole line."""
    return [np.asarray(problem.at(**{**at, name: v}).compiled_vector(x)) for v in (0.0, 1.0)]


def _dc_ds(problem, x, s, at, path_d):
    """d c / d s at fixed design along the path s -> (eta, mu) = at(s)."""
    deta, dmu = path_d(s)
    eta_s, mu_s = at(s)
    out = 0.0
    for name, d in (("eta", deta), ("mu", dmu)):
        if d:
            v0, v1 = endpoint_vectors(problem, x, name, {"eta": eta_s, "mu": mu_s})
            out = out + (v1 - v0)[1:] * d
    return out


def _finite(nodes) -> list:
    return [n for n in nodes if np.isfinite(n.objective)]


def _hermite(nodes):
    ok = _finite(nodes)
    if len(ok) < 2:
        return lambda s: np.full(np.shape(s), ok[0].objective if ok else np.nan)
    s = np.array([n.s for n in ok])
    return scipy.interpolate.CubicHermiteSpline(s, [n.objective for n in ok], [n.slope for n in ok],
                                                extrapolate=False)


def _pchip_x(nodes):
    ok = _finite(nodes)
    s = np.array([n.s for n in ok])
    X = np.array([n.x for n in ok])
    if len(ok) < 2:
        return lambda q: np.broadcast_to(X[0], np.shape(q) + X.shape[1:])
    return scipy.interpolate.PchipInterpolator(s, X, axis=0, extrapolate=False)


class _Walk:
    """The state of one continuation: the problem, its path, the solver and the solve count."""

    def __init__(self, problem, solver, callbacks, x_start):
        self.problem, self.solver, self.callbacks = problem, solver, tuple(callbacks)
        self.axis, self.at, self.path_d = problem.actuator.path()
        self.count, self.t0, self.x_start = 0, time.time(), x_start
        self.lo_x, self.hi_x = problem.space.log_bounds()

    def say(self, **event):
        for cb in self.callbacks:
            cb(event)

    def node_at(self, s, starts, role) -> MapNode:
        """The best of the solves at s from each start (a branch of local optima each)."""
        eta, mu = self.at(s)
        prob = self.problem.at(eta=eta, mu=mu)
        eta = prob.eta
        best, err = None, None
        for x_init in starts:
            self.count += 1
            try:
                r = self.solver.run(prob, x0=x_init)
            except OptimizationError as e:
                err = e
                continue
            if best is None or r.objective < best.objective:
                best = r
        if best is None:
            self.say(message=f"design map: {self.axis} = {s:.5f}: no feasible design ({err})", s=s, role=role)
            return MapNode(s, eta, mu, np.nan, np.nan, np.full(prob.space.size, np.nan), {}, np.nan, (), (),
                           0, np.nan, role)
        r = best
        slope = float(np.dot(r.multipliers, _dc_ds(self.problem, r.x, s, self.at, self.path_d)))
        w = [i for i, n in enumerate(r.constraint_names) if n.startswith("W[")]
        nd = MapNode(float(s), None if eta is None else float(eta), float(mu), r.objective, slope, np.asarray(r.x),
                     r.design, float(np.sum(r.multipliers[w])), tuple(r.active), tuple(r.at_bounds),
                     r.stats.iterations, r.kkt_residual, role)
        eta_txt = "" if eta is None else f"eta {eta:.4f}, "
        self.say(message=f"design map: {role} {self.axis} = {s:.5f} ({eta_txt}mu {mu:.4f}): y* {r.objective:.6f}, "
                         f"dy*/d{self.axis} {slope:.4g}, {r.stats.iterations} iterations, {self.count} solves "
                         f"({time.time() - self.t0:.1f} s)", s=float(s), role=role, objective=r.objective)
        return nd

    def sweep(self, grid, role, predictor: bool):
        """Continuation along ``grid`` from the start design, each solve warm-started (secant predictor)."""
        done: list[MapNode] = []
        for s in grid:
            if not done or not np.isfinite(done[-1].objective):
                guess = self.x_start
            elif predictor and len(done) >= 2 and np.isfinite(done[-2].objective):
                a, b = done[-2], done[-1]
                guess = np.clip(b.x + (b.x - a.x) * (s - b.s) / (b.s - a.s), self.lo_x, self.hi_x)
            else:
                guess = done[-1].x
            done.append(self.node_at(float(s), [guess], role))
        return done

    def refine(self, kb, br, other, tol, width, checks, narrow, unused):
        """Midpoint checks and bisection of branch ``kb``: the first branch everywhere except where the
        other is lower (by more than the tolerance) at both ends of an interval, the second only where it
        is lower at an end; a branch is not used where it is not checked."""
        def lower(n, m):
            return np.isfinite(n.objective) and not n.objective >= m.objective - tol * abs(m.objective)

        queue = []
        for k in range(len(br) - 1):
            use = (not (lower(other[k], br[k]) and lower(other[k + 1], br[k + 1])) if kb == 0 else
                   lower(br[k], other[k]) or lower(br[k + 1], other[k + 1]))
            (queue.append((br[k], br[k + 1])) if use else unused.append((br[k], br[k + 1], kb)))
        while queue:
            a, b = queue.pop(0)
            if not (np.isfinite(a.objective) and np.isfinite(b.objective)):
                narrow.append((a, b, kb))
                continue
            m = 0.5 * (a.s + b.s)
            h, xi = _hermite([a, b])(m), _pchip_x([a, b])(m)
            nd = self.node_at(m, [np.clip(xi, self.lo_x, self.hi_x)], "check")
            br.append(nd)
            if not np.isfinite(nd.objective):
                narrow.append((a, b, kb))
                continue
            err = abs(float(h) - nd.objective) / max(abs(nd.objective), 1e-12)
            change = set(a.active) != set(b.active)
            passed = err <= tol and not change
            checks.append({"s": m, "branch": kb, "interpolated": float(h), "solved": nd.objective,
                           "relative_error": err, "max_abs_dlogx": float(np.max(np.abs(np.asarray(xi) - nd.x))),
                           "regime_change": change, "accepted": passed})
            if not passed:
                queue += [(a, nd), (nd, b)] if b.s - a.s > 2 * width else []
                narrow += [] if b.s - a.s > 2 * width else [(a, nd, kb), (nd, b, kb)]
        br.sort(key=lambda n: n.s)

    def fill(self, S, branches, narrow, unused):
        """The grid: the lower branch's interpolant, or solved directly (from both ends' designs) inside
        the narrow intervals."""
        Ys = np.stack([_hermite(br)(S) for br in branches])
        Xs = np.stack([_pchip_x(br)(S) for br in branches])
        for (a, b, kb) in narrow + unused:  # failed its checks, or not the lower branch: not used there
            Ys[kb][(S > a.s) & (S < b.s)] = np.nan
        pick = np.argmin(np.where(np.isfinite(Ys), Ys, np.inf), axis=0)
        Y = np.take_along_axis(Ys, pick[None], 0)[0]
        X = np.take_along_axis(Xs, pick[None, ..., None], 0)[0]
        direct = np.zeros(S.shape, bool)
        for (a, b, kb) in narrow:
            inside = (S > a.s) & (S < b.s) & ~direct
            starts = [n.x for n in (a, b) if np.isfinite(n.objective)] or [self.x_start]
            for idx in zip(*np.nonzero(inside)):
                nd = self.node_at(float(S[idx]), starts, "direct")
                if not Y[idx] <= nd.objective:  # NaN-aware: the direct solve, unless another branch is lower
                    Y[idx], X[idx] = nd.objective, nd.x
                direct[idx] = True
        return Y, X, direct


class Continuation(AbstractSolver):
    """Best design at every (eta, mu) of the grid ``etas x mus`` at W <= 0 (see the module):
    ``optimize(problem, Continuation(etas, mus))`` returns a :class:`DesignMap`.

    Arguments:
        etas, mus: the grid's axes (each value in [0, 1)); an actuator whose W does not depend on
            eta (eq17, electromechanical) takes one eta value.
        nodes: initial continuation nodes (uniform in the path parameter over the grid's range).
        tol: relative error a midpoint check must meet (the default sits above the roughness of y*(r)
            itself: the sampled works max(p_k, 0) make dy*/dr jitter by ~1e-3 relative between nearby r,
            so the interpolation error stalls near 1e-5 however fine the nodes).
        min_width: narrowest interval bisected further (default 1/256 of the range).
        predictor: secant prediction of the next node's design from the last two.
        solver: the point solver (default SLSQP, non-strict, with the KKT stop at 1e-6).
    """

    etas: tuple = eqx.field(static=True, converter=lambda v: tuple(float(e) for e in np.atleast_1d(v)))
    mus: tuple = eqx.field(static=True, converter=lambda v: tuple(float(e) for e in np.atleast_1d(v)))
    nodes: int = 17
    tol: float = 2e-5
    min_width: float | None = None
    predictor: bool = True
    solver: AbstractSolver = SLSQP(strict=False, kkt_stop=1e-6)
    name = "continuation"

    def _validate(self, problem):
        etas, mus = np.asarray(self.etas), np.asarray(self.mus)
        if float(problem.budget) != 0.0:
            raise ValueError(f"budget: a design map needs the energy budget 0 (got {problem.budget:g} J): only W <= 0 "
                             "reduces to one ratio A+/A- <= r(eta, mu)")
        if getattr(problem, "energy_quantile", None) is not None:
            raise ValueError("energy_constraint: a design map needs the energy constraint on every track (a quantile "
                             "of W/(E+ + |E-|) is not affine in eta, mu and does not reduce to one ratio)")
        for name, v in (("etas", etas), ("mus", mus)):
            if v.size == 0 or not np.all(np.isfinite(v)) or v.min() < 0 or v.max() >= 1.0:
                raise ValueError(f"{name}: values must lie in [0, 1), got {v.min():g}..{v.max():g}")
        if not problem.actuator.depends_on_eta and etas.size > 1:
            raise ValueError(f"etas: the {problem.actuator.name} actuator's energy W = E+ - (1 - mu) E- does not "
                             "depend on eta; give one eta")
        if self.nodes < 2:
            raise ValueError(f"nodes: at least 2 continuation nodes, got {self.nodes}")
        if not 0 < self.tol < 1:
            raise ValueError(f"tol: relative tolerance in (0, 1), got {self.tol:g}")

    def run(self, problem, x0=None, callbacks=(), checkpoint=None, resume=False) -> DesignMap:
        if checkpoint is not None or resume:
            raise ValueError("checkpoint: a design map is not checkpointed (its solves are warm-started in seconds)")
        self._validate(problem)
        etas, mus = np.asarray(self.etas), np.asarray(self.mus)
        S = problem.actuator.grid_s(etas, mus)
        lo_s, hi_s = float(S.min()), float(S.max())
        if not lo_s > 0:
            raise ValueError("mus: a grid point with mu = 1 or r = 0 can harvest nothing (W <= 0 is then only met "
                             "by a design that does no work); keep mu < 1")
        width = (hi_s - lo_s) / 256.0 if self.min_width is None else float(self.min_width)
        walk = _Walk(problem, self.solver, callbacks, np.asarray(problem.space.x0() if x0 is None else x0, float))
        # 1. two branches: a sweep up from the most energy-constrained end and one down from the least. The
        #    problem has several branches of local optima (which weight ends at its bound); each sweep follows
        #    one, y* is the lower of the two interpolants (a crossing of branches is a kink that needs no nodes)
        grid = np.linspace(lo_s, hi_s, self.nodes)
        branches = [walk.sweep(grid, "node", self.predictor), walk.sweep(grid[::-1], "node", self.predictor)[::-1]]
        initial = [list(br) for br in branches]
        checks, narrow, unused = [], [], []
        for kb, br in enumerate(branches):  # 2. midpoint checks and bisection, per branch
            walk.refine(kb, br, initial[1 - kb], self.tol, width, checks, narrow, unused)
        Y, X, direct = walk.fill(S, branches, narrow, unused)  # 3. the grid
        out = sorted([n for br in branches for n in br], key=lambda n: n.s)
        accepted = [c["relative_error"] for c in checks if c["accepted"]]
        design = {nm: np.exp(X[..., i]) for i, nm in enumerate(problem.space.names)}
        return DesignMap(axis=walk.axis, etas=etas, mus=mus, s=S, objective=Y, x=X, design=design, nodes=tuple(out),
                         checks=tuple(checks), error_bound=max(accepted) if accepted else np.nan, direct=direct,
                         infeasible=~np.isfinite(Y), names=tuple(problem.space.names), solves=walk.count,
                         seconds=time.time() - walk.t0, tolerance=self.tol)
