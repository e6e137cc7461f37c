"""Journeys (issue #28, first part): a route of track segments at their own speeds, with stops, and a store
carried from segment to segment.

**Route file** (TOML; :func:`load_route`): ``[[segment]]`` tables in running order with ``track`` (a bundled name
or a CSV path, relative to the route file), ``speed`` (m/s) and optional ``start_m``/``end_m`` (a crop, m) and
``dwell_s`` (a stop after the segment, s); a ``[store]`` table with ``initial_J``, ``min_J``, ``max_J`` and
``self_discharge_W`` (J/s lost while standing). Speed changes are constant-speed steps at a segment boundary (the
whole vehicle changes speed at once; a ramp is many short segments).

**Simulation** (:func:`simulate_journey`): consecutive segments without a stop between them are pieces of one
line: their tracks are joined end to end (one spacing apart), each wheelset's input runs on from one segment's
track into the next at its own delay, and the vehicle's state carries over the boundary; each segment runs at
its own speed (plant, creep forces, LQR gain and FOH step dt = spacing / V at that speed). The interval that ends
at a segment's first sample belongs to that segment. A stop brings the vehicle to rest: the next segment starts
at rest, its wheelsets behind the start on level track (zero input, as every ``simulate`` run starts). The store
carries over the whole journey: stored(t) = initial - W(t) (eq 14 with eta, mu), held at ``max_J`` when full
(the surplus shed), less ``self_discharge_W`` x dwell at each stop; where it falls below ``min_J`` the store could
not have paid (reported, with the first place it happens: passive and LQR do not react to the store).
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import equinox as eqx
import numpy as np

from .._outdir import writes_folder
from ..control import K_O_RHO, LQR, AbstractController, SpeedSchedule, write_schedule
from ..design import SLSQP, AbstractSolver, IdealActuator, JourneyProblem, OptimizationError, optimize
from ..design._journey import family_design, tied_design
from ..design._solution import FEASIBILITY_TOL
from ..metrics._energy import actuator_signals
from ..model import VehicleParams, eq14_power_parts
from ..model._power import loss_coefficient
from ..simulate import FOHSimulator, wheelset_inputs
from ..track import Route, StoreWindow, joined_line, route_runs
from ._report import save_figure, save_json

def simulate_journey(route: Route, p: VehicleParams | None = None, *, controller: AbstractController | None = None,
                     rho=K_O_RHO, eta: float = 0.35, mu: float = 0.0) -> dict:
    """Run a route (module docstring) with the passive vehicle or the LQR loop (weights ``rho`` at every
    speed or scheduled in speed, the ideal actuator of eq 14 with ``eta``, ``mu``).

    Arguments:
        route: the :class:`Route`.
        p: the vehicle (its speed is each segment's).
        controller: ``Passive()`` or ``LQR()`` (default); the switching laws are not journey controllers yet.
        rho: the LQR weights (rho1..rho4), the same at every speed, or a function of the speed (m/s) giving
            them (a speed schedule: :func:`schedule_weights`).
        eta, mu: actuator and storage loss of eq (14), each in [0, 1].

    Returns:
        JSON-ready: ``segments`` (per segment: track, speed_m_s, length_m, duration_s, ``ride`` in mm/s^2 and
        mrad/s^2, ``energy`` E_plus/E_minus/W in J for LQR), ``journey`` (length, duration, time-weighted RMS
        ``ride``, ``energy`` with ``W`` and the store's ``storage_min_J``, ``storage_max_J``, ``storage_final_J``,
        its window ``min_J``/``max_J`` (null: no bound), ``left_window``, ``first_below_min_at_s``), and
        ``storage`` (time s, stored J) samples.
    """
    controller = LQR() if controller is None else controller
    if not isinstance(controller, AbstractController) or controller.switching:
        raise ValueError(f"controller: Passive() or LQR() for a journey, got {controller!r}")
    p = VehicleParams() if p is None else p
    eta, mu = float(loss_coefficient("eta", eta)), float(loss_coefficient("mu", mu))
    segs, samples, events, t0 = [], [], [], 0.0
    for run in route_runs(route):
        t0 = _run_segments([route.segments[i] for i in run], p, controller, rho, eta, mu, t0, segs, samples)
        events.append((sum(x["dW"].size for x in samples), route.segments[run[-1]].dwell_s))
        t0 += route.segments[run[-1]].dwell_s
    t = np.concatenate([x["t"] for x in samples])
    stored, lo_at = _store_path(np.concatenate([x["dW"] for x in samples]), events, route.store)
    sq, wts = np.concatenate([x["sq"] for x in samples]), np.concatenate([x["dt"] for x in samples])
    rms = np.sqrt((sq * wts[:, None]).sum(0) / wts.sum())
    ride = dict(zip(("yc", "yc1", "yc2", "psic", "thetac"), (float(v) * 1e3 for v in rms)))
    ride["yca"] = (ride["yc"] + ride["yc1"] + ride["yc2"]) / 3.0
    journey = {"length_m": float(sum(s["length_m"] for s in segs)), "duration_s": float(t0),
               "running_s": float(sum(s["duration_s"] for s in segs)), "ride": ride,
               "ride_weighting": "RMS over the running time (every sample weighted by its segment's dt)"}
    if controller.has_gain:
        st = route.store
        E = {k: float(sum(s["energy"][k] for s in segs)) for k in ("E_plus", "E_minus", "W")}
        journey["energy"] = {**E, "storage_min_J": float(stored.min()), "storage_max_J": float(stored.max()),
                             "storage_final_J": float(stored[-1]), "initial_J": st.initial_J,
                             "min_J": st.min_J if math.isfinite(st.min_J) else None,  # null: no bound
                             "max_J": st.max_J if math.isfinite(st.max_J) else None, "left_window": bool(lo_at is not None),
                             "first_below_min_at_s": None if lo_at is None else float(np.r_[0.0, t][lo_at])}
    return {"route": route.name, "controller": controller.name, "eta": eta, "mu": mu, "segments": segs,
            "journey": journey, "storage": {"t_s": np.r_[0.0, t].tolist(), "stored_J": stored.tolist()}}


#: the ride outputs of a segment, in the order of ``ride`` keys
_RIDE = (("yc", "yc_dd"), ("yc1", "yc1_dd"), ("yc2", "yc2_dd"), ("psic", "psic_dd"), ("thetac", "thetac_dd"))


def _run_segments(segs, p, controller, rho, eta, mu, t0, out, samples) -> float:
    """One run of consecutive segments on their joined line (module docstring): appends each segment's
    JSON to ``out`` and its samples (times, interval works, squared outputs, dt) to ``samples``; returns
    the time at its end (s)."""
    line, starts = joined_line([s.track for s in segs])
    w_line = np.asarray(wheelset_inputs(line, p)[0])  # spatial: the speed only sets dt
    x = None
    for j, (s, a, b) in enumerate(zip(segs, starts, starts[1:] + [w_line.shape[0]])):
        sysm, _ = controller.system(p.replace(speed=float(s.speed)), rho(s.speed) if callable(rho) else rho)
        lo = a - 1 if j else 0  # the interval into a segment's first sample is the segment's
        dt = float(line.spacing) / s.speed
        sim = _foh(sysm, w_line[lo:b], dt, x if x is not None else np.zeros(sysm.A.shape[0]))
        x, y, names = sim.x_final, np.asarray(sim.y), sysm.outputs
        own = y[1:] if j else y  # the boundary sample's output is the previous segment's
        acc = np.stack([own[:, names.index(n)] for _, n in _RIDE], 1)
        ride = {k: float(v) * 1e3 for (k, _), v in zip(_RIDE, np.sqrt(np.mean(acc ** 2, axis=0)))}
        ride["yca"] = (ride["yc"] + ride["yc1"] + ride["yc2"]) / 3.0
        power, energy = np.zeros(y.shape[0]), None
        if controller.has_gain:
            U, zd = (np.asarray(v) for v in actuator_signals(sim))
            pos, neg = (np.asarray(v).sum(axis=1) for v in eq14_power_parts(U * zd, eta, mu))
            power = pos + neg
            Ep, Em = float(np.trapezoid(pos, dx=dt)), float(np.trapezoid(neg, dx=dt))
            energy = {"E_plus": Ep, "E_minus": Em, "W": Ep + Em}
        n = y.shape[0] - 1
        out.append({"track": s.track.name, "speed_m_s": s.speed, "length_m": n * float(line.spacing),
                    "duration_s": n * dt, "dwell_s": s.dwell_s, "ride": ride, "energy": energy})
        samples.append({"t": t0 + dt * np.arange(1, n + 1), "dW": 0.5 * dt * (power[1:] + power[:-1]),
                        "sq": acc ** 2, "dt": np.full(acc.shape[0], dt)})
        t0 += n * dt
    return t0


@eqx.filter_jit
def _foh(system, w, dt, x0):
    return FOHSimulator()(system, w, dt, x0=x0)


def _store_path(dW, events, store: StoreWindow):
    """Stored energy (J) before every interval and after the last: initial - sum of W, held at max_J when full,
    self-discharge at each stop; the first index below min_J (None if never)."""
    s = np.empty(dW.size + 1)
    s[0] = store.initial_J
    stops = {i: d for i, d in events}
    cur = store.initial_J
    for i, d in enumerate(dW):
        cur = min(cur - d, store.max_J)
        if i + 1 in stops:
            cur -= store.self_discharge_W * stops[i + 1]
        s[i + 1] = cur
    below = np.flatnonzero(s < store.min_J)
    return s, (int(below[0]) if below.size else None)


def journey_figure(res: dict, path) -> None:
    """The store over the journey (J) against time (s), with its window, each segment's span and speed and the
    stops; written to ``path`` (PNG, atomically)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1]})
    t, s = np.asarray(res["storage"]["t_s"]), np.asarray(res["storage"]["stored_J"])
    a.plot(t, s, lw=1.0, label="stored energy")
    e = res["journey"].get("energy", {})
    for key, style in (("min_J", "--"), ("max_J", ":")):
        if e.get(key) is not None:
            a.axhline(e[key], color="k", ls=style, lw=0.8, label=f"{key.split('_')[0]} of the window, {e[key]:g} J")
    t0 = 0.0
    for i, seg in enumerate(res["segments"]):
        t1 = t0 + seg["duration_s"]
        b.plot([t0, t1], [seg["speed_m_s"]] * 2, color="C1")
        if i % 2:
            for ax in (a, b):
                ax.axvspan(t0, t1, color="0.93", zorder=0)
        if seg["dwell_s"]:
            for ax in (a, b):
                ax.axvspan(t1, t1 + seg["dwell_s"], color="C2", alpha=0.15, zorder=0)
        t0 = t1 + seg["dwell_s"]
    a.set_ylabel("stored energy (J)")
    a.set_title(f"journey {res['route']} ({res['controller']}, eta {res['eta']:g}, mu {res['mu']:g}): "
                f"W {e.get('W', float('nan')):+.1f} J, y_ca {res['journey']['ride']['yca']:.2f} mm/s^2")
    a.legend(fontsize=8, loc="best")
    b.set_ylabel("speed (m/s)")
    b.set_xlabel("time (s)  (grey: alternate segments, green: stops)")
    b.set_ylim(0, max(seg["speed_m_s"] for seg in res["segments"]) * 1.15)
    fig.tight_layout()
    try:
        save_figure(fig, path)
    finally:
        plt.close(fig)


#: a design's journey as the optimiser saw it and as simulate_journey gives it must agree to this (relative)
AGREEMENT_RTOL = 1e-6


@writes_folder(entries=("journey_design.json", "schedule.toml"), what="journey design",
               finished="journey_design.json")
def run_journey_design(problem: JourneyProblem, route: Route, *, solver: AbstractSolver | None = None, out=None,
                       force: bool = False, progress=None, callbacks=(), annotate=None) -> dict:
    """The four designs of a journey (#28), each checked in simulation: the paper's K_o at every speed, K_o's
    family held to the journey's constraints (rho4 alone, the same at every speed), the best single
    (unscheduled) design and the speed-scheduled design (started from the single one), all on ``problem``'s one
    compiled program.

    Arguments:
        problem: the :class:`~railsusp_jax.design.JourneyProblem` (its space's knots: the schedule's).
        route: the route it was built from (the simulation check runs it with ``simulate_journey``).
        solver: default ``SLSQP(strict=False)``.
        out: folder for journey_design.json and schedule.toml (the scheduled design, :func:`read_schedule`).
        progress: a callable given one line per stage; ``callbacks``: the solver's per-iteration callables.
        annotate: completes the result before its files are written.

    Returns:
        JSON-ready: ``designs`` (``K_o``, ``family``, ``single``, ``scheduled``: each its ``schedule``, the
        optimiser's ``objective_mm_s2``, journey ``ride`` (mm/s^2) and ``W_J``, ``max_violation``, ``feasible``,
        ``iterations``, ``message`` and ``simulated`` (simulate_journey's journey y_ca, W and store extremes,
        ``agrees``)), ``improvement_percent`` of the scheduled design over the others, ``stability`` (the
        largest closed-loop real part over the speed grid, 1/s), ``segments`` (the scheduled design's)."""
    say, solver = progress or (lambda s: None), solver or SLSQP(strict=False)
    if not isinstance(problem.actuator, IdealActuator):
        raise ValueError("actuator: the journey design's simulation check needs the ideal actuator (eq 14)")
    eta = float(problem.actuator.eta)
    t0 = time.time()
    rows = {"K_o": _design_row(problem, problem.space.x0(), route, "the paper's K_o at every speed", 0, eta)}
    say(f"K_o at every speed: y_ca {rows['K_o']['ride']['yca']:.3f} mm/s^2, W {rows['K_o']['W_J']:+.2f} J "
        f"({time.time() - t0:.1f} s incl. compilation)")
    stages = (("family", family_design(problem), "K_o's family (rho4 varied, the same at every speed)"),
              ("single", tied_design(problem), "the best single (unscheduled) design"))
    x_single = None
    for key, sub, label in stages:
        rows[key], x = _solve_row(sub, solver, route, label, eta, callbacks)
        say(f"{label}: {_row_line(rows[key])}")
        if key == "single" and x is not None:
            x_single = sub._host(x)
    rows["scheduled"], x_s = _solve_row(problem, solver, route, f"the schedule over {list(problem.space.knots_m_s)} "
                                        "m/s", eta, callbacks, x0=x_single)
    say(f"scheduled: {_row_line(rows['scheduled'])} ({time.time() - t0:.1f} s in all)")
    res = {"route": route.name, "knots_m_s": list(problem.space.knots_m_s), "eta": float(eta),
           "mu": float(problem.store.mu), "budget_J": problem.budget,
           "objective": "worst segment's y_ca (smooth max)" if problem.worst_segment else
           "journey y_ca (RMS over the running time)", "designs": rows,
           "improvement_percent": {k: _gain(rows["scheduled"], rows[k]) for k in ("K_o", "family", "single")},
           "seconds": time.time() - t0}
    if x_s is not None:
        rep = problem.report(x_s)
        res["stability"] = {"max_real_part_1_s": rep["spectral_abscissa"], "speeds_m_s": rep["stability_speeds_m_s"],
                            "stable": rep["spectral_abscissa"] < 0.0}
        res["segments"] = rep["segments"]
    if annotate is not None:
        annotate(res)
    if out is not None:
        save_json(Path(out) / "journey_design.json", res)
        if x_s is not None:
            write_schedule(Path(out) / "schedule.toml", problem.space.schedule(x_s))
    return res


def _solve_row(problem, solver, route, label, eta, callbacks, x0=None):
    try:
        r = optimize(problem, solver, x0=x0, callbacks=callbacks)
    except (OptimizationError, FloatingPointError) as e:
        return {"schedule": None, "message": f"{label}: {e}", "feasible": False}, None
    return _design_row(problem, r.x, route, f"{label}: {r.message}", r.stats.iterations, eta), r.x


def _design_row(problem, x, route, message, iterations, eta) -> dict:
    rep = problem.report(x)
    sched = SpeedSchedule.from_dict(rep["schedule"])
    sim = simulate_journey(route, problem.p, controller=LQR(), rho=sched, eta=eta, mu=problem.store.mu)
    e, r = sim["journey"]["energy"], sim["journey"]["ride"]
    viol = float(max(0.0, max(rep["constraints"].values())))
    agrees = (abs(r["yca"] - rep["journey"]["ride"]["yca"]) <= AGREEMENT_RTOL * abs(r["yca"])
              and abs(e["W"] - rep["journey"]["W_J"]) <= AGREEMENT_RTOL * (abs(e["E_plus"]) + abs(e["E_minus"])))
    return {"schedule": rep["schedule"], "objective_mm_s2": rep["objective"], "ride": rep["journey"]["ride"],
            "W_J": rep["journey"]["W_J"], "max_violation": viol, "feasible": viol <= FEASIBILITY_TOL,
            "iterations": int(iterations), "message": message,
            "simulated": {"yca_mm_s2": r["yca"], "W_J": e["W"], "E_plus_J": e["E_plus"], "E_minus_J": e["E_minus"],
                          "storage_min_J": e["storage_min_J"], "storage_max_J": e["storage_max_J"],
                          "left_window": e["left_window"], "agrees": bool(agrees)}}


def _row_line(row: dict) -> str:
    if row.get("schedule") is None:
        return row["message"]
    return (f"y_ca {row['ride']['yca']:.3f} mm/s^2, W {row['W_J']:+.3f} J, max violation {row['max_violation']:.1e} "
            f"({row['iterations']} iterations)")


def _gain(a: dict, b: dict) -> float | None:
    """% by which design row ``a`` rides better than ``b`` (journey y_ca; None where either has none)."""
    if a.get("schedule") is None or b.get("schedule") is None:
        return None
    return 100.0 * (1.0 - a["ride"]["yca"] / b["ride"]["yca"])
