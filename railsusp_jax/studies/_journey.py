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
from ..control import K_O_RHO, LQR, AbstractController, SpeedSchedule, SwitchingSettings, switching_system, write_schedule
from ..design import SLSQP, AbstractSolver, IdealActuator, JourneyProblem, OptimizationError, optimize
from ..design._journey import JOURNEY_FTOL, family_design, tied_design
from ..design._solution import FEASIBILITY_TOL
from ..metrics._energy import actuator_signals
from ..model import VehicleParams, eq14_power_parts
from ..model._power import loss_coefficient
from ..simulate import FOHSimulator, diffrax_simulator, wheelset_inputs
from ..track import Route, StoreWindow, joined_line, route_runs
from ._report import save_figure, save_json

#: the switching laws' store is a smooth state (logistic blends): it counts as inside its window within this (J)
WINDOW_TOL_J = 0.1


def journey_settings(store: StoreWindow, eta: float, mu: float, margin_J: float = 2.0,
                     width_J: float = 1.0) -> SwitchingSettings:
    """Eq (18) settings for a journey's store window (Table III's convention W = -stored): E_ini = -initial_J,
    the threshold E_th = -(min_J + margin + width) (so that the guard's full projection, at E_th + margin, lies
    one guard width above min_J), a full store (E_full = -max_J) sheds its harvest.

    Arguments:
        store: the route's :class:`~railsusp_jax.track.StoreWindow` (its ``min_J`` must be finite).
        eta, mu: the actuator and storage losses of eq (14).
        margin_J, width_J: the guard's margin and width (J).

    Returns:
        the :class:`~railsusp_jax.control.SwitchingSettings`."""
    if not math.isfinite(store.min_J):
        raise ValueError("route [store]: min_J is needed by the switching and guarded controllers (their threshold "
                         "and guard sit above it)")
    return SwitchingSettings(E_ini=-store.initial_J, E_th=-(store.min_J + margin_J + width_J), eta=eta, mu=mu,
                             guard_margin_J=margin_J, guard_width_J=width_J,
                             E_full=-store.max_J if math.isfinite(store.max_J) else None)


def simulate_journey(route: Route, p: VehicleParams | None = None, *, controller: AbstractController | None = None,
                     rho=K_O_RHO, eta: float = 0.35, mu: float = 0.0, settings: SwitchingSettings | None = None,
                     progress=None) -> dict:
    """Run a route (module docstring) with the passive vehicle, the LQR loop (weights ``rho`` at every speed or
    scheduled in speed, the ideal actuator of eq 14 with ``eta``, ``mu``) or eq (18)'s switching law, with or
    without the guard, whose storage state carries the store over the journey.

    Arguments:
        route: the :class:`Route`.
        p: the vehicle (its speed is each segment's).
        controller: ``Passive()``, ``LQR()`` (default), ``Switching()`` or ``Guarded()``.
        rho: the LQR weights (rho1..rho4; K_o of eq 18), the same at every speed, or a function of the speed
            (m/s) giving them (a :class:`~railsusp_jax.control.SpeedSchedule`).
        eta, mu: actuator and storage loss of eq (14), each in [0, 1].
        settings: the switching laws' :class:`~railsusp_jax.control.SwitchingSettings` (default
            :func:`journey_settings` of the route's store; their eta and mu are used).
        progress: a callable given one line after each segment.

    Returns:
        JSON-ready: ``segments`` (per segment: track, speed_m_s, length_m, duration_s, ``ride`` in mm/s^2 and
        mrad/s^2, ``energy`` E_plus/E_minus/W in J of eq 14, with ``store_drawn_J`` for the switching laws),
        ``journey`` (length, duration, time-weighted RMS ``ride``, ``energy`` with ``W`` and the store's
        ``storage_min_J``, ``storage_max_J``, ``storage_final_J``, its window ``min_J``/``max_J`` (null: no bound),
        ``left_window``, ``first_below_min_at_s``), and ``storage`` (time s, stored J) samples.
    """
    controller = LQR() if controller is None else controller
    if not isinstance(controller, AbstractController):
        raise ValueError(f"controller: Passive(), LQR(), Switching() or Guarded() for a journey, got {controller!r}")
    p = VehicleParams() if p is None else p
    eta, mu = float(loss_coefficient("eta", eta)), float(loss_coefficient("mu", mu))
    if controller.switching:
        settings = journey_settings(route.store, eta, mu) if settings is None else settings
        eta, mu = float(settings.eta), float(settings.mu)
    segs, samples, events, t0, state, clock = [], [], [], 0.0, None, time.time()

    def said(seg):
        if progress is not None:
            progress(f"segment {len(segs)}/{len(route.segments)}: {seg['track']} at {seg['speed_m_s']:g} m/s, y_ca "
                     f"{seg['ride']['yca']:.2f} mm/s^2 ({time.time() - clock:.1f} s)")

    for run in route_runs(route):
        t0, state = _run_segments([route.segments[i] for i in run], p, controller, rho, eta, mu, settings, t0, state,
                                  segs, samples, said)
        dwell = route.segments[run[-1]].dwell_s
        events.append((sum(x["dW"].size for x in samples), dwell))
        t0 += dwell
        if state is not None:  # at rest after the stop; the store loses its self-discharge
            n = state.shape[0] - 3
            state = state.at[:n].set(0.0).at[n].add(route.store.self_discharge_W * dwell)
    t = np.concatenate([x["t"] for x in samples])
    if controller.switching:
        stored = np.r_[route.store.initial_J, np.concatenate([x["stored"] for x in samples])]
        tol = WINDOW_TOL_J
    else:
        stored = _store_path(np.concatenate([x["dW"] for x in samples]), events, route.store)
        tol = 0.0
    below = np.flatnonzero(stored < route.store.min_J - tol)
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
                             "max_J": st.max_J if math.isfinite(st.max_J) else None,
                             "left_window": bool(below.size or stored.max() > st.max_J + tol),
                             "window_tolerance_J": tol,
                             "first_below_min_at_s": float(np.r_[0.0, t][below[0]]) if below.size else None}
    return {"route": route.name, "controller": controller.name, "eta": eta, "mu": mu, "segments": segs,
            "journey": journey, "storage": {"t_s": np.r_[0.0, t].tolist(), "stored_J": stored.tolist()}}


#: the ride outputs of a segment, in the order of ``ride`` keys
_RIDE = (("yc", "yc_dd"), ("yc1", "yc1_dd"), ("yc2", "yc2_dd"), ("psic", "psic_dd"), ("thetac", "thetac_dd"))


def _segment_run(controller, p, rho, settings, w, dt, state):
    """(Simulation, final state) of one segment: the FOH run of a linear loop, the diffrax run of eq (18)."""
    weights = rho(p.speed) if callable(rho) else rho
    if controller.switching:
        sysm = switching_system(p, weights_o=weights, settings=settings, guarded=controller.guarded)
        sim = _switching_run(sysm, w, dt, sysm.initial_state() if state is None else state)
    else:
        sysm, _ = controller.system(p, weights)
        sim = _foh(sysm, w, dt, np.zeros(sysm.A.shape[0]) if state is None else state)
    return sim, sim.x_final


def _run_segments(segs, p, controller, rho, eta, mu, settings, t0, state, out, samples, said):
    """One run of consecutive segments on their joined line (module docstring), from ``state`` (None: at rest;
    the switching laws' state carries the store): appends each segment's JSON to ``out`` and its samples
    (times, interval works, squared outputs, dt, stored J) to ``samples``; returns (time at its end s, the
    switching laws' final state or None)."""
    line, starts = joined_line([s.track for s in segs])
    w_line = np.asarray(wheelset_inputs(line, p)[0])  # spatial: the speed only sets dt
    x = state if controller.switching else None
    for j, (s, a, b) in enumerate(zip(segs, starts, starts[1:] + [w_line.shape[0]])):
        lo = a - 1 if j else 0  # the interval into a segment's first sample is the segment's
        dt = float(line.spacing) / s.speed
        sim, x = _segment_run(controller, p.replace(speed=float(s.speed)), rho, settings, w_line[lo:b], dt, x)
        y, names = np.asarray(sim.y), sim.outputs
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
        row = {"t": t0 + dt * np.arange(1, n + 1), "dW": 0.5 * dt * (power[1:] + power[:-1]), "sq": acc ** 2,
               "dt": np.full(acc.shape[0], dt)}
        if controller.switching:
            W = y[:, names.index("storage_J")]
            energy["store_drawn_J"] = float(W[-1] - W[0])  # eq (14) through the smooth store, shedding included
            row["stored"] = -W[1:]
        out.append({"track": s.track.name, "speed_m_s": s.speed, "length_m": n * float(line.spacing),
                    "duration_s": n * dt, "dwell_s": s.dwell_s, "ride": ride, "energy": energy})
        samples.append(row)
        said(out[-1])
        t0 += n * dt
    return t0, x if controller.switching else None


@eqx.filter_jit
def _foh(system, w, dt, x0):
    return FOHSimulator()(system, w, dt, x0=x0)


@eqx.filter_jit
def _switching_run(system, w, dt, x0):
    return diffrax_simulator(rtol=SWITCHING_RTOL, atol=SWITCHING_ATOL)(system, w, dt, x0=x0)


#: tolerances of the switching laws' diffrax runs over a journey
SWITCHING_RTOL, SWITCHING_ATOL = 1e-8, 1e-10


def _store_path(dW, events, store: StoreWindow):
    """Stored energy (J) before every interval and after the last: initial - sum of W, held at max_J when full,
    self-discharge at each stop."""
    s = np.empty(dW.size + 1)
    s[0] = store.initial_J
    stops = {i: d for i, d in events}
    cur = store.initial_J
    for i, d in enumerate(dW):
        cur = min(cur - d, store.max_J)
        if i + 1 in stops:
            cur -= store.self_discharge_W * stops[i + 1]
        s[i + 1] = cur
    return s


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
        solver: default ``SLSQP(tol=JOURNEY_FTOL, strict=False)``.
        out: folder for journey_design.json and schedule.toml (the scheduled design, :func:`read_schedule`).
        progress: a callable given one line per stage; ``callbacks``: the solver's per-iteration callables.
        annotate: completes the result before its files are written.

    Returns:
        JSON-ready: ``designs`` (``K_o``, ``family``, ``single``, ``scheduled``: each its ``schedule``, the
        optimiser's ``objective_mm_s2``, journey ``ride`` (mm/s^2) and ``W_J``, ``max_violation``, ``feasible``,
        ``iterations``, ``message`` and ``simulated`` (simulate_journey's journey y_ca, W and store extremes,
        ``agrees``)), ``improvement_percent`` of the scheduled design over the others, ``stability`` (the
        largest closed-loop real part over the speed grid, 1/s), ``segments`` (the scheduled design's)."""
    say, solver = progress or (lambda s: None), solver or SLSQP(tol=JOURNEY_FTOL, strict=False)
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
