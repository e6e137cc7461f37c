"""``railsusp optimize``: one co-design run, JSON-ready, with baselines and robustness.

Builds the :class:`~railsusp_jax.design.CoDesignProblem` from names, solves it (SLSQP,
trust-constr or the JAX augmented Lagrangian), checkpoints every iteration into
``out/checkpoint.json`` and reports the optimum against the paper's hand-tuned design
(K_o with Table VI) and the passive vehicle per track, the energy without smoothing,
and the same design on tracks that were not used in the optimisation (robustness).
``baselines`` (#26) holds K_o as it is and K_o's family held to the same constraints
(:func:`~railsusp_jax.design._baselines.paper_baselines`); the improvement is quoted against both.
"""

from __future__ import annotations

import csv
import io
import json
import time
from pathlib import Path

import equinox as eqx
import numpy as np

from ..design import LEGACY_KEYS, SLSQP, AbstractSolver, CoDesignProblem, optimize
from ..design._baselines import improvement_percent, paper_baselines
from ..metrics import RIDE_KEYS
from ..track import BUNDLED
from .._outdir import writes_folder
from ._batch import passive_study
from ._report import atomic_write_text, save_json, save_figure, synthetic_note


def _summary(prob, vprob, x_opt, x_paper) -> tuple:
    """(per problem: the evaluations at the optimum and at the paper's design, per track of each problem: the
    passive run's summary): the problems' own measures programs (compiled once per problem structure, shared
    with the baselines and every other report of that structure) and the passive study program per track."""
    probs = (prob,) if vprob is None else (prob, vprob)
    return ([(q.compiled_evaluation(x_opt), q.compiled_evaluation(x_paper)) for q in probs],
            [passive_study(q.p, t) for q in probs for t in q.tracks])


def _track_blocks(problem, vprob, r, x_paper, evaluations, passive_rides):
    """per_track and robustness blocks of the JSON (paper units)."""
    rep_opt = problem.report(r.x, evaluations[0][0])
    rep_paper = problem.report(x_paper, evaluations[0][1])
    per_track = {}
    for t in problem.tracks:
        o, pp, pas = rep_opt["per_track"][t.name], rep_paper["per_track"][t.name], passive_rides[t.name]
        o["improvement_over_passive_pct"] = {k: 100 * (1 - o["ride"][k] / pas[k]) for k in RIDE_KEYS}
        o["improvement_over_paper_pct"] = {k: 100 * (1 - o["ride"][k] / pp["ride"][k]) for k in RIDE_KEYS}
        o["passive_ride"] = pas
        o["synthetic"] = bool(getattr(t, "synthetic", False))
        per_track[t.name] = o
    robustness = {}
    if vprob is not None:
        v_opt = vprob.report(r.x, evaluations[1][0])
        v_pap = vprob.report(x_paper, evaluations[1][1])
        for t in vprob.tracks:
            o = v_opt["per_track"][t.name]
            o["paper_design"] = v_pap["per_track"][t.name]
            o["self_powered"] = o["W_J"] <= 0.0
            o["improvement_over_passive_pct"] = 100 * (1 - o["ride"]["yca"] / passive_rides[t.name]["yca"])
            o["synthetic"] = bool(getattr(t, "synthetic", False))
            robustness[t.name] = o
    return rep_opt, rep_paper, per_track, robustness


def eqx_replace_tracks(problem, tracks):
    """The same problem on other tracks."""
    return eqx.tree_at(lambda q: q.tracks, problem, tuple(tracks))


#: the files of ``out`` (:mod:`railsusp_jax._outdir`: one run at a time, ``force`` replaces them only on success)
OPTIMIZE_FILES = ("optimize.json", "checkpoint.json", "history.csv", "convergence.png")


@writes_folder(entries=OPTIMIZE_FILES, what="optimisation", finished="optimize.json", unfinished="checkpoint.json")
def run(problem: CoDesignProblem, solver: AbstractSolver | None = None, *, validate=(), out=None,
        resume: bool = False, force: bool = False, callbacks=(), annotate=None) -> dict:
    """Optimise ``problem``; JSON-ready result (paper units) with the paper's design (K_o, Table VI: the
    space's start) and the passive vehicle per track and on the ``validate`` tracks (robustness).

    ``out`` holding an earlier run is refused unless ``resume`` (continue it, in place) or ``force`` (start
    over: the new run replaces the old files only when it succeeds; an interrupted or failing one leaves
    them as they were); a folder another run is writing is refused. ``annotate(res)``, where given, completes
    the result before its files are written (the command line's inputs echo)."""
    solver = SLSQP(strict=False) if solver is None else solver
    t0 = time.time()
    r = optimize(problem, solver, checkpoint=None if out is None else Path(out) / "checkpoint.json", resume=resume,
                 callbacks=callbacks)
    seconds = time.time() - t0
    space, validate = problem.space, list(validate or [])
    x_paper = space.x0()
    vprob = eqx_replace_tracks(problem, validate) if validate else None
    evaluations, pas = _summary(problem, vprob, np.asarray(r.x), np.asarray(x_paper))
    all_tracks = tuple(problem.tracks) + tuple(validate)
    passive_rides = {t.name: {k: float(s[k]) * 1e3 for k in RIDE_KEYS} for t, s in zip(all_tracks, pas)}
    rep_opt, rep_paper, per_track, robustness = _track_blocks(problem, vprob, r, x_paper, evaluations,
                                                              passive_rides)
    res = {
        "design": r.design, "objective": r.objective, "constraints": r.constraints_json(),
        "objective_definition": " + ".join(f"{w:g} * {k}" for k, w in problem.objective)
                                + " (mm/s^2 or mrad/s^2, mean over the tracks)",
        "constraint_convention": "c <= 0 feasible, normalised: W/10 J, stroke/60 mm, primary/10 mm, "
                                 "speed/3000 rpm, torque/limit; stability 10*(max Re + margin); curving_stroke: "
                                 "(settled + peak dynamic stroke)/limit - 1; peak_force, peak_power: value/limit - 1",
        "curving": rep_opt.get("curving"),
        "free_variables": list(space.names), "scale_gauge": space.gauge,
        "bounds": {n: list(b) for n, b in zip(space.names, space.bounds)},
        "tracks": problem.track_names, "actuator_model": problem.actuator.name, "eta": problem.eta,
        "mu": float(problem.mu), "energy_budget_J": problem.budget, "speed_m_s": float(problem.p.speed),
        "per_track": per_track, "spectral_abscissa": rep_opt["spectral_abscissa"],
        "paper_design": {"design": problem.describe(x_paper), "objective": rep_paper["objective"],
                         "per_track": rep_paper["per_track"],
                         "max_violation": max(0.0, max(rep_paper["constraints"].values()))},
        "improvement_over_paper_pct": 100 * (1 - r.objective / rep_paper["objective"]),
        "kkt_residual": r.kkt_residual, "active": r.active, "at_bounds": r.at_bounds,
        "solver": {"method": solver.name, "success": r.success, "result": r.result.value, "message": r.message,
                   "iterations": r.stats.iterations, "seconds": seconds},
        "history": [{k: v for k, v in h.items() if k != "x"} for h in r.history],
        "x": [float(v) for v in r.x],
    }
    res.update(baselines_json(problem, r.objective))
    if validate:
        res["robustness"] = robustness
    note = synthetic_note(problem.tracks)  # the optimisation's own tracks (validation tracks carry "synthetic")
    if note:
        res["note"] = note
    if annotate is not None:  # e.g. the command line's inputs echo, in the files as in the printed result
        annotate(res)
    if out is not None:
        write_outputs(Path(out), res)
    return res


def baselines_json(problem, objective: float) -> dict:
    """JSON ``baselines`` {"paper_K_o", "paper_family"} (:func:`paper_baselines`) and the improvement of
    ``objective`` (mm/s^2) over each: ``improvement_vs_paper_family_percent`` (the fair one: K_o's rho4 line
    under the same constraints) and ``improvement_vs_paper_K_o_percent`` (K_o as it is, whatever its W)."""
    b = paper_baselines(problem)
    return {"baselines": {k: v.to_json() for k, v in b.items()},
            "improvement_vs_paper_family_percent": improvement_percent(objective, b["paper_family"]),
            "improvement_vs_paper_K_o_percent": improvement_percent(objective, b["paper_K_o"])}


def write_outputs(out: Path, res: dict) -> None:
    save_json(out / "optimize.json", res)
    buf = io.StringIO()
    w = csv.writer(buf)
    keys = [k for k in res["design"] if k not in LEGACY_KEYS.values()]  # no duplicate PI-gain columns
    w.writerow(["iteration", "objective", "max_violation", *keys])
    for h in res["history"]:
        w.writerow([h["iteration"], h["objective"], h["max_violation"], *[h["design"][k] for k in keys]])
    atomic_write_text(out / "history.csv", buf.getvalue())
    plot_convergence(res, out / "convergence.png")


def plot_convergence(res: dict, path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    h = [e for e in res["history"] if not e.get("rejected", False)]  # penalised trial points would squash the curves
    n_rejected = len(res["history"]) - len(h)
    it = [e["iteration"] for e in h]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(it, [e["objective"] for e in h], "o-", label="optimiser")
    paper_label = ("paper design (K_o weights of Section III, Table VI actuator)"
                   if "k_t" in res["paper_design"]["design"] else "paper design K_o (Section III weights)")
    ax[0].axhline(res["paper_design"]["objective"], color="k", ls="--", label=paper_label)
    ax[0].set_xlabel("iteration")
    ax[0].set_ylabel(f"objective ({res['objective_definition'].split(' (')[0]}) [mm/s$^2$]")
    ax[0].legend(fontsize=8, loc="center right")
    ax[1].semilogy(it, [max(e["max_violation"], 1e-16) for e in h], "o-")
    ax[1].set_xlabel("iteration")
    ax[1].set_ylabel("max constraint violation (normalised)")
    syn = " (synthetic tracks)" if res.get("note") else ""
    rej = f"; {n_rejected} rejected (unstable) trial iterate(s) not shown" if n_rejected else ""
    eta = "" if res["eta"] is None else f"eta {res['eta']:.2f}, "
    fig.suptitle(f"{res['solver']['method']} on {', '.join(res['tracks'])}, {res['actuator_model']}, "
                 f"{eta}mu {res['mu']:.2f}{syn}{rej}")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def default_validation(train_names) -> list[str]:
    return [n for n in BUNDLED if n not in train_names]


def read_result(out) -> dict:
    return json.loads((Path(out) / "optimize.json").read_text())
