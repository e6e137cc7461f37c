"""``railsusp optimize --design-map``: the best-ride (eta, mu) map by continuation, with its files.

Writes ``design_map.csv`` (one row per grid point: eta, mu, the path parameter, best objective,
the optimal design, how the point was obtained, and the facts of that point's design, each
evaluated at the point itself: W (J, exact, the largest over the tracks), the peak dynamic and
the quasi-static secondary strokes and their curving sum (mm; also per actuator), the peak actuator force (N) and
whether a design variable sits at its bound), ``design_map.json`` (the same, plus the
continuation nodes, every midpoint check, the measured interpolation error, K_o's work ratio and
the optional independent checks) and ``design_map.png`` (contours of the best objective with the
boundary inside which the paper's K_o is self-powered).
"""

from __future__ import annotations

import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from .._outdir import writes_folder
from .._programs import Program
from ..design import SLSQP, Continuation, CoDesignProblem, OptimizationError, optimize
from ..design._continuation import endpoint_vectors, work_ratio_bound
from ..design._problem import ENERGY_SCALE_J
from ._report import finite_or_none, save_figure, save_json, synthetic_note, write_csv
from ._sweep import run_batch


#: per-point columns of the CSV (and ``point_facts`` of the JSON): name -> (measure, scale to the unit)
POINT_FACTS = {"W_J": ("W_exact", 1.0), "secondary_stroke_mm": ("secondary_max", 1e3),
               "quasi_static_stroke_mm": ("quasi_static", 1e3), "curving_stroke_mm": ("curving_max", 1e3),
               "peak_force_N": ("peak_force", 1.0), "secondary_stroke1_mm": ("secondary_max1", 1e3),
               "secondary_stroke2_mm": ("secondary_max2", 1e3), "quasi_static_stroke1_mm": ("quasi_static1", 1e3),
               "quasi_static_stroke2_mm": ("quasi_static2", 1e3)}
#: designs per call of the batched point program (one vmapped simulation; ~130 bytes per design and sample)
POINT_CHUNK = 125
#: a design variable within this distance (in log coordinates) of a bound is at the bound
AT_BOUND_TOL = 1e-6


def _points(problem, P):
    """The facts of every row of P = [x (log design), eta, mu] (SI), one vmapped simulation per chunk:
    the largest over the tracks of W (exact, J), the strokes (m) and the peak force (N)."""
    n = problem.space.size

    def one(row):
        m = problem.at(eta=row[n], mu=row[n + 1]).measures(row[:n])
        qs, dyn = jnp.abs(m["quasi_static_stroke"][0]), jnp.max(m["secondary_max_each"], axis=0)  # per actuator
        m = {**m, "quasi_static": jnp.max(qs), "quasi_static1": qs[0], "quasi_static2": qs[1],
             "secondary_max1": dyn[0], "secondary_max2": dyn[1]}
        return {k: jnp.max(m[v]) for k, (v, _) in POINT_FACTS.items()}

    return jax.vmap(one)(P)


_POINTS = Program("design_map_points", _points)


def point_facts(problem: CoDesignProblem, m) -> dict:
    """Per grid point of the map ``m`` (arrays of its shape): the facts of :data:`POINT_FACTS` of the map's
    design there, in their units (NaN where the point has no design), and ``at_bound``."""
    X = np.asarray(m.x, dtype=float).reshape(-1, len(m.names))
    E, U = np.meshgrid(m.etas, m.mus, indexing="ij")
    ok = np.all(np.isfinite(X), axis=1)
    P = np.column_stack([X, E.ravel(), U.ravel()])[ok]
    out = {k: np.full(X.shape[0], np.nan) for k in POINT_FACTS}
    if P.size:
        got = run_batch(P, lambda b: _POINTS(problem, b), None, min(POINT_CHUNK, len(P)))
        for k, (_, scale) in POINT_FACTS.items():
            out[k][ok] = got[k] * scale
    lo, hi = problem.space.log_bounds()
    out["at_bound"] = np.any((X <= np.asarray(lo) + AT_BOUND_TOL) | (X >= np.asarray(hi) - AT_BOUND_TOL), axis=1)
    return {k: v.reshape(m.objective.shape) for k, v in out.items()}


def _ko_work_ratio(problem: CoDesignProblem):
    """A+/A- (ideal) or E+/E- (electromechanical, eq17) of the paper's design on each track."""
    iw = [i for i, n in enumerate(problem.constraint_names()) if n.startswith("W[")]
    x0 = problem.space.x0()
    if problem.actuator.depends_on_eta:  # W = A+ - A- + eta (A+ + A-) at mu = 0
        w0, w1 = (v[1:][iw] * ENERGY_SCALE_J for v in endpoint_vectors(problem, x0, "eta", {"eta": 0.0, "mu": 0.0}))
        ap = w1 / 2.0
        return ap / (ap - w0)
    w0, w1 = (v[1:][iw] * ENERGY_SCALE_J for v in endpoint_vectors(problem, x0, "mu", {"eta": None, "mu": 0.0}))
    return w1 / (w1 - w0)  # E+ / E- from W(mu=0) = E+ - E-, W(mu=1) = E+


def _independent_checks(problem, m, check_points: int, seed: int, say) -> list:
    """``check_points`` grid points (seeded) solved again by independent optimize runs from the paper's design."""
    checks = []
    rng = np.random.default_rng(seed)
    for k in rng.choice(m.objective.size, size=min(check_points, m.objective.size), replace=False):
        i, j = np.unravel_index(k, m.objective.shape)
        e, u = float(m.etas[i]), float(m.mus[j])
        tc = time.time()
        try:
            r = optimize(problem.at(eta=e, mu=u), SLSQP())
            y, x = r.objective, r.x
        except OptimizationError as exc:
            y, x = np.nan, None
            say(f"check at eta {e:.4f}, mu {u:.4f}: {exc}")
        d = {"eta": e, "mu": u, "s": float(m.s[i, j]), "map": finite_or_none(m.objective[i, j]),
             "optimize": finite_or_none(y), "relative_difference": finite_or_none(
                 abs(m.objective[i, j] - y) / abs(y)) if np.isfinite(y) else None,
             "max_abs_dlogx": None if x is None else float(np.max(np.abs(m.x[i, j] - x))),
             "seconds": time.time() - tc}
        checks.append(d)
        say(f"independent optimize at eta {e:.4f}, mu {u:.4f}: " + (
            f"{y:.6f} vs map {m.objective[i, j]:.6f} (relative difference {d['relative_difference']:.1e})"
            if d["relative_difference"] is not None else f"no converged optimum (map {m.objective[i, j]:.6f})"))
    return checks


@writes_folder(entries=("design_map.csv", "design_map.json", "design_map.png"), what="design map",
               finished="design_map.json")
def run_design_map(problem: CoDesignProblem, etas, mus, *, out=None, force: bool = False, check_points: int = 0,
                   seed: int = 0, nodes: int = 17, tol: float = 2e-5, progress=None, annotate=None) -> dict:
    """Best design of ``problem`` for every (eta, mu) of the grid ``etas x mus``; JSON-ready.

    ``check_points``: that many grid points (seeded) solved again by independent ``optimize`` runs
    from the paper's design, and compared with the map; ``progress(str)`` per solve. ``out`` holding an
    earlier map is refused unless ``force`` (replaced only when the new map succeeds); ``annotate(res)``
    completes the result before its files are written."""
    say = progress or (lambda s: None)
    t0 = time.time()
    m = optimize(problem, Continuation(etas, mus, nodes=nodes, tol=tol),
                 callbacks=[lambda e: say(e["message"])])
    ko = _ko_work_ratio(problem)
    facts = point_facts(problem, m)
    checks = _independent_checks(problem, m, check_points, seed, say) if check_points else []
    res = {
        "axis": m.axis, "axis_definition": ("r = (1 - mu)(1 - eta)/(1 + eta): W <= 0 iff A+/A- <= r (eq 14)"
                                            if m.axis == "r" else "1 - mu: W <= 0 iff E+/E- <= 1 - mu"),
        "eta": m.etas.tolist(), "mu": m.mus.tolist(), "objective": [[finite_or_none(v) for v in row]
                                                                      for row in m.objective],
        "objective_definition": " + ".join(f"{w:g} * {k}" for k, w in problem.objective) + " (mm/s^2, mrad/s^2)",
        "design": {nm: [[finite_or_none(v) for v in row] for row in m.design[nm]] for nm in m.names},
        "free_variables": list(m.names), "tracks": problem.track_names, "actuator_model": problem.actuator.name,
        "speed_m_s": float(problem.p.speed),
        "nodes": [n.to_dict() for n in m.nodes], "midpoint_checks": list(m.checks),
        "interpolation_error_bound": finite_or_none(m.error_bound), "tolerance": m.tolerance,
        "directly_solved_points": int(m.direct.sum()), "infeasible_points": int(m.infeasible.sum()),
        "solves": m.solves, "map_seconds": m.seconds, "seconds": time.time() - t0,
        "paper_design_work_ratio": {t: float(v) for t, v in zip(problem.track_names, ko)},
        "independent_checks": checks,
        "point_facts": {k: [[(bool(v) if k == "at_bound" else finite_or_none(v)) for v in row] for row in a]
                        for k, a in facts.items()},
        "point_facts_definition": ("per grid point, of the map's design there: W_J the exact W (J, the largest over "
                                   "the tracks), secondary_stroke_mm the peak dynamic secondary stroke, "
                                   "quasi_static_stroke_mm the settled stroke under the steady lateral "
                                   "acceleration (1, 2: per actuator, absolute), curving_stroke_mm their sum over both curve directions (mm), "
                                   "peak_force_N the peak actuator force, at_bound: a design variable at its bound"),
        "curving": {"lateral_acceleration_m_s2": float(problem.limits.lateral_acceleration_m_s2),
                    "stroke_limit_mm": float(problem.limits.secondary_stroke_m) * 1e3,
                    "constrained": bool(problem.limits.curving),
                    "max_curving_stroke_mm": finite_or_none(np.nanmax(facts["curving_stroke_mm"]))
                    if np.any(np.isfinite(facts["curving_stroke_mm"])) else None},
    }
    if checks:
        diffs = [c["relative_difference"] for c in checks if c["relative_difference"] is not None]
        res["independent_checks_max_relative_difference"] = max(diffs) if diffs else None
    note = synthetic_note(problem.tracks)
    if note:
        res["note"] = note
    if annotate is not None:
        annotate(res)
    if out is not None:
        write_map(Path(out), res, m, facts)
    return res


def write_map(out: Path, res: dict, m, facts: dict | None = None) -> None:
    names = list(m.names)
    cols = [*POINT_FACTS, "at_bound"] if facts is not None else []
    rows = []
    for i, e in enumerate(m.etas):
        for j, u in enumerate(m.mus):
            rows.append([float(e), float(u), float(m.s[i, j]), float(m.objective[i, j]),
                         *[float(m.design[nm][i, j]) for nm in names],
                         "solved" if m.direct[i, j] else ("infeasible" if m.infeasible[i, j] else "interpolated"),
                         *[(int(facts[k][i, j]) if k == "at_bound" else float(facts[k][i, j])) for k in cols]])
    write_csv(out / "design_map.csv", ["eta", "mu", res["axis"], "objective", *names, "source", *cols], rows)
    save_json(out / "design_map.json", res)
    plot_map(res, m, out / "design_map.png")


def _label(res) -> str:
    d = res["objective_definition"].split(" (")[0]
    return "y_ca RMS" if d == "1 * yca" else d


def plot_map(res: dict, m, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    syn = " (synthetic stand-in)" if res.get("note") else ""
    tr = ", ".join(res["tracks"])
    ko = max(res["paper_design_work_ratio"].values())
    if len(m.etas) > 1 and len(m.mus) > 1:
        fig, ax = plt.subplots(figsize=(7, 5.2))
        E, M = np.meshgrid(100 * m.etas, 100 * m.mus, indexing="ij")
        cs = ax.contourf(M, E, m.objective, levels=20, cmap="viridis")
        ln = ax.contour(M, E, m.objective, levels=cs.levels[::2], colors="w", linewidths=0.5)
        ax.clabel(ln, fmt="%.1f", fontsize=7)
        fig.colorbar(cs, label=f"best {_label(res)} at W <= 0 (mm/s$^2$)")
        if m.axis == "r":
            rr = work_ratio_bound(m.etas[:, None], m.mus[None, :])
            ax.contour(M, E, rr, levels=[ko], colors="r", linewidths=2, linestyles="--")
            ax.plot([], [], "r--", lw=2, label=f"paper K_o self-powered below/left (A+/A- = {ko:.3f})")
        ax.set_xlabel("mu, storage loss (%)")
        ax.set_ylabel("eta, actuator loss (%)")
        ax.legend(loc="upper right", fontsize=8)
    else:
        fig, ax = plt.subplots(figsize=(7, 4.5))
        xs = 100 * (m.mus if len(m.mus) > 1 else m.etas)
        ax.plot(xs, m.objective.ravel(), "-", label="best objective (continuation map)")
        nodes = [n for n in m.nodes if np.isfinite(n.objective)]
        nx = [100 * (n.mu if len(m.mus) > 1 else n.eta) for n in nodes]
        inside = [(min(xs) <= v <= max(xs)) for v in nx]
        ax.plot([v for v, k in zip(nx, inside) if k], [n.objective for n, k in zip(nodes, inside) if k], "o",
                ms=4, label="continuation nodes (SLSQP solves)")
        if m.axis == "1-mu" and 1 - ko >= 0:
            ax.axvline(100 * (1 - ko), color="r", ls="--", label="paper design self-powered left of here")
        elif m.axis == "1-mu":  # E+/E- > 1: no storage loss makes the paper's design self-powered
            ax.plot([], [], " ", label=f"paper design self-powered at no mu >= 0 (E+/E- = {ko:.3f})")
        ax.set_xlabel("mu, storage loss (%)" if len(m.mus) > 1 else "eta, actuator loss (%)")
        ax.set_ylabel(f"best {_label(res)} at W <= 0 (mm/s$^2$)")
        ax.legend(fontsize=8)
    ax.set_title(f"Design map, {res['actuator_model']} actuator, {tr}{syn}: {res['solves']} solves, "
                 f"interpolation error <= {res['interpolation_error_bound']:.1e}", fontsize=9)
    save_figure(fig, path)
    plt.close(fig)
