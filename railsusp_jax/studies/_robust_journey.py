"""Robust journeys (#28 item 4): the reliability-versus-ride curve of a speed-scheduled design over a route's
journeys, against K_o's family tuned on the same fresh journeys.

A journey (:func:`journey_realisations`) is the route with every segment's track replaced by a seeded
realisation of that segment's class (:meth:`TrackClass.from_track`: its own Welch PSD and its RMS in the 3-70 m
band, its length and spacing; synthetic, synthesised from the route's tracks) and every speed scaled by the
journey's speed factor, one of ``levels`` values evenly spread over 1 +- ``scatter`` (the whole journey runs
that much slower or faster: a timetable's recovery or a late running; static speeds, one compiled program per
level). Training journeys take the levels in turn (seeds 0..N-1); fresh journeys draw theirs at random from
their seed (seeds 10000..).

For each target share Q, :class:`~railsusp_jax.design._robust_journey.RobustJourneyProblem` (the normal
tolerance bound of docs/chance_constraints.md over the training journeys) is solved, and the design is checked
on the fresh journeys: the count self-powered (W <= 1e-5 J), its one-sided 99 % Clopper-Pearson lower bound and
whether it reaches the 1 % quantile of Bin(n, Q); beside it the member of K_o's family (rho4 alone varied, the
same at every speed) self-powered on the same count of the same fresh journeys at the least rho4 that reaches
it, tuned on the fresh set itself (an in-sample reference, as in #26).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import scipy.optimize

from .._outdir import writes_folder
from ..design import SLSQP, AbstractSolver, IdealActuator, OptimizationError, ScheduleSpace, optimize
from ..design._baselines import OnLine
from ..design._journey import JOURNEY_FTOL, family_design, tied_design
from ..design._robust_journey import RobustJourneyProblem, journey_sets
from ..model import VehicleParams
from ..track import Route
from ..track._route import SPEED_RANGE, Segment
from ._chance_check import share_check, spending_bracket
from ._ensemble import SELF_POWERED_TOL_J, VALIDATION_SEED0, TrackClass
from ._report import save_json

#: the shares of the reliability-versus-ride curve
ROBUST_QS = (0.90, 0.95, 0.99)


def speed_factors(scatter: float, levels: int) -> np.ndarray:
    """The journeys' speed factors: ``levels`` values evenly over 1 +- ``scatter`` (1 alone for one level)."""
    if not (0.0 <= scatter < 0.5) or isinstance(levels, bool) or not isinstance(levels, (int, np.integer)) or levels < 1:
        raise ValueError(f"speed scatter: 0 <= scatter < 0.5 and levels an integer >= 1, got {scatter!r}, {levels!r}")
    return 1.0 + scatter * np.linspace(-1.0, 1.0, levels) if levels > 1 else np.ones(1)


def journey_realisations(route: Route, seeds, *, scatter: float = 0.1, levels: int = 3, training: bool = False,
                         classes=None) -> list:
    """(seed, speed factor, Route) per seed: every segment's track a realisation of its class (seed
    1000 x journey seed + segment index; named as the route's track, so journeys share compiled programs), every
    speed scaled by the factor (training: the levels in turn; otherwise drawn at random from the seed)."""
    f = speed_factors(scatter, levels)
    classes = classes or segment_classes(route)
    out = []
    for j, seed in enumerate(seeds):
        k = j % f.size if training else int(np.random.default_rng(int(seed)).integers(f.size))
        segs = []
        for i, (c, s) in enumerate(zip(classes, route.segments)):
            v = s.speed * f[k]
            if not (SPEED_RANGE[0] <= v <= SPEED_RANGE[1]):
                raise ValueError(f"speed scatter: segment {i + 1} at {s.speed:g} m/s x {f[k]:g} = {v:g} m/s leaves "
                                 f"{SPEED_RANGE[0]:g}..{SPEED_RANGE[1]:g} m/s")
            segs.append(Segment(c.track(1000 * int(seed) + i, name=s.track.name), v, s.dwell_s, s.cant_deficiency))
        out.append((int(seed), float(f[k]), Route(tuple(segs), route.store, route.name)))
    return out


def segment_classes(route: Route) -> list:
    """Each segment's track class (its Welch PSD, its RMS in the 3-70 m band, its length and spacing)."""
    return [TrackClass.from_track(s.track, 1) for s in route.segments]


def fresh_outcome(sets, x) -> dict:
    """Per journey (set order) of the :class:`JourneySet` s the journey y_ca (mm/s^2) and exact W (J) of x."""
    ride, W = [], []
    for s in sets:
        v, _, m = s.evaluation(x)
        ride += v[:, 0].tolist()
        W += np.sum(m["W_exact"], axis=1).tolist()
    return {"yca_mm_s2": np.asarray(ride), "W_J": np.asarray(W)}


def _summary(o: dict, q: float | None) -> dict:
    n, ok = o["W_J"].size, int(np.sum(o["W_J"] <= SELF_POWERED_TOL_J))
    return {"self_powered": ok, "journeys": n, "share": ok / n, "mean_yca_mm_s2": float(np.mean(o["yca_mm_s2"])),
            **share_check(ok, n, q)}


class FamilyOnFresh:
    """K_o's family (``family``: :func:`~railsusp_jax.design._journey.family_design` of the training problem, ln
    rho4 its one coordinate) on the fresh journeys ``sets``: each ln rho4 evaluated once."""

    def __init__(self, sets, family):
        self.sets, self.family, self.seen = sets, family, {}

    def outcome(self, d: float) -> dict:
        if d not in self.seen:
            self.seen[d] = fresh_outcome(self.sets, self.family._host([d]))
        return self.seen[d]

    def curve(self) -> list:
        """Every member evaluated so far, by rho4: rho4, self_powered (fresh count), mean_yca_mm_s2."""
        return [{"rho4": float(np.exp(d)), "self_powered": int(np.sum(o["W_J"] <= SELF_POWERED_TOL_J)),
                 "mean_yca_mm_s2": float(np.mean(o["yca_mm_s2"]))} for d, o in sorted(self.seen.items())]

    def member_at_count(self, count: int) -> dict | None:
        """The member self-powered on ``count`` fresh journeys at the least rho4 (brentq in ln rho4 of the
        count-th smallest W); None where the bounds do not bracket it."""
        if count < 1:
            return None
        (lo_b,), (hi_b,) = self.family.space.log_bounds()
        d0 = float(self.family.space.x0()[0])
        f = lambda d: float(np.sort(self.outcome(d)["W_J"])[count - 1] - SELF_POWERED_TOL_J)  # noqa: E731
        bracket = spending_bracket(f, d0, lo_b, hi_b)
        if bracket is None:
            return None
        d = scipy.optimize.brentq(f, *bracket, xtol=1e-5)
        for _ in range(20):  # brentq's end may sit a hair on the spending side
            if f(d) <= 0:
                break
            d += 1e-5
        o = self.outcome(d)
        return {"rho4": float(np.exp(d)), **_summary(o, None)}


def default_knots(route: Route) -> tuple:
    """The robust schedule's default knots: the route's lowest and highest segment speed (m/s; one if equal)."""
    speeds = sorted({s.speed for s in route.segments})
    return tuple(sorted({speeds[0], speeds[-1]}))


@writes_folder(entries=("robust_journeys.json",), what="robust journey design", finished="robust_journeys.json")
def run_robust_journeys(route: Route, p: VehicleParams | None = None, *, knots_m_s=None, qs=ROBUST_QS,
                        training: int = 24, fresh: int = 64, scatter: float = 0.1, levels: int = 3,
                        beta: float = 0.05, actuator=None, store=None, limits=None, space="rho",
                        solver: AbstractSolver | None = None, progress=None, callbacks=(), out=None,
                        force: bool = False, annotate=None) -> dict:
    """The reliability-versus-ride curve of ``route`` (module docstring): per target share Q the robust
    schedule (trained on ``training`` journeys) checked on ``fresh`` journeys, with K_o and K_o's family member
    at the same fresh count.

    Arguments:
        route: the route (its segments' tracks define their classes).
        p: the vehicle. knots_m_s: the schedule's knots (default :func:`default_knots`).
        qs: target shares. training, fresh: journeys (training >= 20: the tolerance bound's minimum).
        scatter, levels: the speed factors (:func:`speed_factors`). beta: 1 - confidence.
        actuator, store, limits, space: as :class:`~railsusp_jax.design.JourneyProblem` (default ideal eta 0.35).
        solver: default ``SLSQP(tol=JOURNEY_FTOL, strict=False)``. progress: a callable given one line per stage;
        callbacks: the solver's per-iteration callables.
        out: folder for robust_journeys.json (``force``: replace an earlier one once this run finishes);
        annotate: completes the result before it is written.

    Returns:
        JSON-ready: ``curve`` (per Q: ``designs`` ``family`` (K_o's family, rho4 alone), ``single`` and
        ``scheduled``, each held to the bound: its ``schedule``, ``training`` (the chance-constraint block, mean
        training y_ca in mm/s^2) and ``fresh`` (self_powered, journeys, share, mean_yca_mm_s2,
        clopper_pearson_lower_99, count_needed_at_1pct, meets_target); ``ride_vs_family_pct`` and
        ``ride_vs_single_pct`` (the scheduled design's mean fresh y_ca, %, > 0 better); ``family_at_fresh_count``
        (K_o's family member self-powered on the scheduled design's fresh count, tuned on the fresh journeys:
        rho4, mean_yca_mm_s2) and ``ride_vs_family_at_fresh_count_pct``), ``K_o`` (its fresh summary),
        ``family_on_fresh`` (every family member evaluated on the fresh journeys), ``journeys`` (the set-up),
        ``seconds``.
    """
    say, t0 = progress or (lambda s: None), time.time()
    p = p or VehicleParams()
    knots = tuple(knots_m_s) if knots_m_s is not None else default_knots(route)
    sp = ScheduleSpace(space, knots)
    act = actuator or IdealActuator()
    say(f"{training} training and {fresh} fresh journeys of {route.name} at speed levels "
        f"{', '.join(f'{f:g}' for f in speed_factors(scatter, levels))}: one program per level to compile")
    classes = segment_classes(route)
    kw = {"p": p, "space": sp, "actuator": act, "store": store, "limits": limits}
    tr = journey_realisations(route, range(training), scatter=scatter, levels=levels, training=True, classes=classes)
    fr = journey_realisations(route, range(VALIDATION_SEED0, VALIDATION_SEED0 + fresh), scatter=scatter,
                              levels=levels, classes=classes)
    train = RobustJourneyProblem.from_journeys([r for _, _, r in tr], qs[0], beta,
                                               labels=[f"seed{s}@x{f:g}" for s, f, _ in tr], **kw)
    check = journey_sets([r for _, _, r in fr], **kw)[0]
    solver = solver or SLSQP(tol=JOURNEY_FTOL, strict=False)
    ko = _summary(fresh_outcome(check, sp.x0()), None)
    say(f"K_o at every speed on {fresh} fresh journeys: self-powered on {ko['self_powered']}, mean y_ca "
        f"{ko['mean_yca_mm_s2']:.3f} mm/s^2 ({time.time() - t0:.0f} s incl. compilation)")
    family = FamilyOnFresh(check, family_design(train))
    curve = _curve(train, check, qs, beta, solver, family, lambda row: say(_curve_line(row, fresh, time.time() - t0)),
                   say, callbacks)
    res = {"route": route.name, "knots_m_s": list(knots), "eta": float(getattr(act, "eta", float("nan"))),
           "mu": float(0.0 if store is None else store.mu),
           "journeys": {"training": training, "fresh": fresh, "training_seeds": [0, training - 1],
                        "fresh_seed0": VALIDATION_SEED0, "speed_factors": speed_factors(scatter, levels).tolist(),
                        "segment_seed": "1000 x journey seed + segment index (0-based)",
                        "synthetic": True, "note": ("every segment's track is a seeded synthetic realisation of its "
                                                    "class (its Welch PSD and 3-70 m RMS), not measured")},
           "beta": beta, "K_o": ko, "curve": curve, "family_on_fresh": family.curve(), "seconds": time.time() - t0}
    if annotate is not None:
        annotate(res)
    if out is not None:
        save_json(Path(out) / "robust_journeys.json", res)
    return res


def _curve(train: RobustJourneyProblem, check, qs, beta, solver, family, said, say, callbacks) -> list:
    """Per Q the family, single and scheduled designs at the bound (trained on ``train``'s sets, checked on
    ``check``) and their comparison; ``said`` is given each row, ``say`` a line before each design."""
    curve, starts = [], {}
    for q in qs:
        prob = RobustJourneyProblem(train.sets, q, beta, train.labels)
        row = {"Q": q, "designs": {}}
        for key, sub in (("family", family_design(prob)), ("single", tied_design(prob)), ("scheduled", prob)):
            # each design starts from its previous Q's optimum; the schedule from this Q's single design
            x0 = starts.get("single_host") if key == "scheduled" else starts.get(key)
            say(f"Q {q:g}: the {key} design at the bound")
            row["designs"][key], x = _robust_row(sub, solver, check, q, x0, callbacks)
            if x is not None:
                starts[key] = x
                if key == "single":
                    starts["single_host"] = sub._host(x)
        _compare(row, family)
        curve.append(row)
        said(row)
    return curve


def _robust_row(problem, solver, check, q, x0, callbacks=()) -> tuple:
    """(row, x): design ``problem`` trained (its chance block, mean training y_ca) and checked on the fresh
    journeys ``check``; x None where the optimiser failed."""
    try:
        r = optimize(problem, solver, x0=x0, callbacks=callbacks)
    except (OptimizationError, FloatingPointError) as e:
        return {"schedule": None, "message": str(e)}, None
    rep = problem.report(r.x)
    xs = problem._host(r.x) if isinstance(problem, OnLine) else r.x
    return {"schedule": rep["schedule"], "message": r.message, "iterations": int(r.stats.iterations),
            "max_violation": float(r.max_violation),
            "training": {**rep["chance_constraint"], "mean_yca_mm_s2": rep["objective"]},
            "fresh": _summary(fresh_outcome(check, xs), q)}, r.x


def _compare(row: dict, family: FamilyOnFresh) -> None:
    """The scheduled design's fresh mean ride against the family and single designs held to the same training
    bound (%, > 0: the scheduled rides better), and against K_o's family member self-powered on the same count
    of the fresh journeys, tuned on them (in-sample)."""
    d = row["designs"]
    s = d["scheduled"]
    gain = lambda a, b: (None if a.get("schedule") is None or b is None or b.get("schedule", 1) is None  # noqa: E731
                         else 100.0 * (1.0 - a["fresh"]["mean_yca_mm_s2"] / b["fresh"]["mean_yca_mm_s2"]))
    row["ride_vs_family_pct"], row["ride_vs_single_pct"] = gain(s, d["family"]), gain(s, d["single"])
    member = None if s.get("schedule") is None else family.member_at_count(s["fresh"]["self_powered"])
    row["family_at_fresh_count"] = member
    row["ride_vs_family_at_fresh_count_pct"] = (None if member is None else 100.0 * (
        1.0 - s["fresh"]["mean_yca_mm_s2"] / member["mean_yca_mm_s2"]))


def _curve_line(row: dict, fresh: int, seconds: float) -> str:
    parts = []
    for key, d in row["designs"].items():
        if d.get("schedule") is None:
            parts.append(f"{key}: {d['message']}")
        else:
            f = d["fresh"]
            parts.append(f"{key} {f['self_powered']}/{fresh} self-powered, y_ca {f['mean_yca_mm_s2']:.3f} mm/s^2")
    return f"Q {row['Q']:g}: " + "; ".join(parts) + f" ({seconds:.0f} s)"


def curve_table(res: dict) -> str:
    """The curve as a Markdown table (paper units)."""
    lines = ["| Q | design | training violations | fresh self-powered | needed (1 %) | CP lower 99 % | mean fresh "
             "y_ca (mm/s^2) |", "|" + "---|" * 7]
    for r in res["curve"]:
        for key, d in r["designs"].items():
            if d.get("schedule") is None:
                lines.append(f"| {r['Q']:g} | {key} | {d['message']} | | | | |")
                continue
            f = d["fresh"]
            lines.append(f"| {r['Q']:g} | {key} | {d['training']['training_violations']}/{d['training']['journeys']} | "
                         f"{f['self_powered']}/{f['journeys']} | {f['count_needed_at_1pct']} | "
                         f"{f['clopper_pearson_lower_99']:.3f} | {f['mean_yca_mm_s2']:.3f} |")
        m = r["family_at_fresh_count"]
        if m is not None:
            lines.append(f"| {r['Q']:g} | K_o's family at that fresh count (in-sample, rho4 {m['rho4']:.3e}) | - | "
                         f"{m['self_powered']}/{m['journeys']} | - | - | {m['mean_yca_mm_s2']:.3f} |")
    k = res["K_o"]
    lines.append(f"| - | K_o | - | {k['self_powered']}/{k['journeys']} | - | {k['clopper_pearson_lower_99']:.3f} | "
                 f"{k['mean_yca_mm_s2']:.3f} |")
    return "\n".join(lines)
