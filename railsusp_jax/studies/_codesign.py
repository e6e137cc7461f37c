"""``railsusp optimize``: one co-design run, JSON-ready, with baselines and robustness.

Builds the :class:`~railsusp_jax.design.CoDesignProblem` from names, solves it (SLSQP,
trust-constr or the JAX augmented Lagrangian), checkpoints every iteration into
``out/checkpoint.json`` and reports the optimum against the paper's hand-tuned design
(K_o with Table VI) and the passive vehicle per track, the energy without smoothing,
and the same design on tracks that were not used in the optimisation (robustness).
"""

from __future__ import annotations

import csv
import io
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from ..design import LEGACY_KEYS, METHODS, CoDesignProblem, DesignSpace, Limits, optimize
from ..metrics import RIDE_KEYS
from ..model import VehicleParams
from ..track import BUNDLED
from .._programs import Program
from ..control import build_system
from ..simulate import simulate
from ._batch import summarise
from ._report import SYNTHETIC_NOTE, atomic_write_text, save_json, save_figure


def _summary(arrays, x_opt, x_paper, eta, mu, *, shape):
    prob = CoDesignProblem.from_parts(arrays, shape)
    passive = [summarise(simulate(build_system(prob.p, "passive")[0], t)) for t in prob.tracks]
    return prob.measures(x_opt, eta, mu), prob.measures(x_paper, eta, mu), passive


#: the optimum, the paper's design and the passive vehicle on every track: one compiled program
_SUMMARY = Program("codesign_summary", _summary)


def _per_track(m: dict, idx: slice) -> dict:
    m = {k: np.asarray(v) for k, v in m.items()}  # host slices: no JAX dispatch
    return {k: (v if v.ndim == 0 else v[idx]) for k, v in m.items()}


def run(tracks, p: VehicleParams | None = None, actuator_model="ideal", eta=0.35, mu=0.0, vary="rho",
        bounds=None, objective="yca", budget=0.0, method="SLSQP", maxiter=200, validate=None, out=None,
        resume=False, progress=None, actuator=None, exact_check=True, limits: Limits | None = None,
        strict=False, tol=1e-10, force=False) -> dict:
    """Optimise on ``tracks`` (Track objects); JSON-ready result (paper units).

    ``out`` holding an earlier run is refused unless ``resume`` (continue it) or ``force`` (start over)."""
    if method not in METHODS:
        raise ValueError(f"--method {method!r}: expected one of {METHODS}")
    if resume and out is None:
        raise ValueError("--resume needs --out (the folder holding checkpoint.json)")
    p = VehicleParams() if p is None else p
    space = DesignSpace.from_spec(vary, actuator, bounds)
    problem = CoDesignProblem(tuple(tracks), p, space, actuator_model=actuator_model, objective=objective,
                              limits=limits or Limits(), eta=eta, mu=mu, budget=budget)
    checkpoint = None if out is None else Path(out) / "checkpoint.json"
    if out is not None and not resume and not force:
        if (Path(out) / "optimize.json").exists():
            raise ValueError(f"{out}: holds a finished optimisation (optimize.json); --force overwrites it, "
                             "--resume continues it")
        if checkpoint.exists():
            raise ValueError(f"{out}: holds an unfinished optimisation (checkpoint.json); --resume continues it, "
                             "--force starts over")
    t0 = time.time()
    r = optimize(problem, method, maxiter=maxiter, tol=tol, checkpoint=checkpoint, resume=resume, progress=progress,
                 strict=strict)
    seconds = time.time() - t0

    # the paper's design (the start point: K_o, Table VI) on the same problem; the optimum and the paper's
    # design on the training and validation tracks in one compiled program, the passive rides in another
    x_paper = space.x0()
    validate = [] if validate is None else list(validate)
    nt = len(tracks)
    arrays, shape = problem.replace(tracks=tuple(tracks) + tuple(validate)).parts()
    m_opt, m_pap, pas = _SUMMARY(arrays, np.asarray(r.x), np.asarray(x_paper), eta, mu, shape=shape)
    passive = {t.name: {k: float(s[k]) * 1e3 for k in RIDE_KEYS} for t, s in zip(tuple(tracks) + tuple(validate), pas)}
    rep_opt = problem.report(r.x, eta, mu, budget, measures=_per_track(m_opt, slice(0, nt)))
    rep_paper = problem.report(x_paper, eta, mu, budget, measures=_per_track(m_pap, slice(0, nt)))
    per_track = {}
    for t in tracks:
        o, pp = rep_opt["per_track"][t.name], rep_paper["per_track"][t.name]
        pas = passive[t.name]
        o["improvement_over_passive_pct"] = {k: 100 * (1 - o["ride"][k] / pas[k]) for k in RIDE_KEYS}
        o["improvement_over_paper_pct"] = {k: 100 * (1 - o["ride"][k] / pp["ride"][k]) for k in RIDE_KEYS}
        o["passive_ride"] = pas
        o["synthetic"] = bool(getattr(t, "synthetic", False))
        per_track[t.name] = o
    res = {
        "design": r.design, "objective": r.objective, "constraints": r.constraints,
        "objective_definition": " + ".join(f"{w:g} * {k}" for k, w in problem.objective)
                                + " (mm/s^2 or mrad/s^2, mean over the tracks)",
        "constraint_convention": "c <= 0 feasible, normalised: W/10 J, stroke/60 mm, primary/10 mm, "
                                 "speed/3000 rpm, torque/limit; stability 10*(max Re + margin)",
        "free_variables": list(space.names), "scale_gauge": space.gauge,
        "bounds": {n: list(b) for n, b in zip(space.names, space.bounds)},
        "tracks": [t.name for t in tracks], "actuator_model": actuator_model, "eta": eta, "mu": mu,
        "energy_budget_J": budget, "speed_m_s": float(p.speed),
        "per_track": per_track, "spectral_abscissa": rep_opt["spectral_abscissa"],
        "paper_design": {"design": space.describe(x_paper, actuator_model), "objective": rep_paper["objective"],
                         "per_track": rep_paper["per_track"],
                         "max_violation": max(0.0, max(rep_paper["constraints"].values()))},
        "improvement_over_paper_pct": 100 * (1 - r.objective / rep_paper["objective"]),
        "kkt_residual": r.kkt_residual, "active": r.active, "at_bounds": r.at_bounds,
        "solver": {"method": r.method, "success": r.success, "message": r.message,
                   "iterations": r.iterations, "seconds": seconds},
        "history": [{k: v for k, v in h.items() if k != "x"} for h in r.history],
        "x": [float(v) for v in r.x],
    }
    if validate:
        vprob = problem.replace(tracks=tuple(validate))
        v_opt = vprob.report(r.x, eta, mu, budget, measures=_per_track(m_opt, slice(nt, None)))
        v_pap = vprob.report(x_paper, eta, mu, budget, measures=_per_track(m_pap, slice(nt, None)))
        res["robustness"] = {}
        for t in validate:
            o = v_opt["per_track"][t.name]
            o["paper_design"] = v_pap["per_track"][t.name]
            o["self_powered"] = o["W_J"] <= 0.0
            o["improvement_over_passive_pct"] = 100 * (1 - o["ride"]["yca"] / passive[t.name]["yca"])
            o["synthetic"] = bool(getattr(t, "synthetic", False))
            res["robustness"][t.name] = o
    if any(getattr(t, "synthetic", False) for t in list(tracks) + list(validate)):
        res["note"] = SYNTHETIC_NOTE
    if out is not None:
        write_outputs(Path(out), res)
    return res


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
                   if res["actuator_model"] == "electromechanical" else "paper design K_o (Section III weights)")
    ax[0].axhline(res["paper_design"]["objective"], color="k", ls="--", label=paper_label)
    ax[0].set_xlabel("iteration")
    ax[0].set_ylabel(f"objective ({res['objective_definition'].split(' (')[0]}) [mm/s$^2$]")
    ax[0].legend(fontsize=8, loc="center right")
    ax[1].semilogy(it, [max(e["max_violation"], 1e-16) for e in h], "o-")
    ax[1].set_xlabel("iteration")
    ax[1].set_ylabel("max constraint violation (normalised)")
    syn = " (synthetic stand-in tracks)" if res.get("note") else ""
    rej = f"; {n_rejected} rejected (unstable) trial iterate(s) not shown" if n_rejected else ""
    fig.suptitle(f"{res['solver']['method']} on {', '.join(res['tracks'])}, {res['actuator_model']}, "
                 f"eta {res['eta']:.2f}, mu {res['mu']:.2f}{syn}{rej}")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def summary_text(res: dict) -> str:
    d = res["design"]
    warn = "" if res["solver"]["success"] else (f"WARNING: the solver stopped without convergence "
                                                 f"({res['solver']['message']}); the point is feasible\n")
    lines = [f"{warn}optimum ({res['solver']['method']}, {res['solver']['iterations']} iterations, "
             f"{res['solver']['seconds']:.1f} s): objective {res['objective']:.4f} "
             f"(paper design {res['paper_design']['objective']:.4f}, {res['improvement_over_paper_pct']:+.2f} %)",
             "design: " + ", ".join(f"{k} = {v:.5g}" for k, v in d.items()),
             "active constraints: " + (", ".join(res["active"]) or "none")
             + (f"; at bounds: {', '.join(res['at_bounds'])}" if res["at_bounds"] else ""),
             f"KKT residual {res['kkt_residual']:.2e}"]
    for name, t in res["per_track"].items():
        lines.append(f"  {name}: y_ca {t['ride']['yca']:.2f} mm/s^2 ({t['improvement_over_passive_pct']['yca']:.1f} % "
                     f"below passive), W {t['W_J']:+.3f} J")
    for name, t in res.get("robustness", {}).items():
        lines.append(f"  unseen {name}: y_ca {t['ride']['yca']:.2f} mm/s^2, W {t['W_J']:+.3f} J "
                     f"(paper design {t['paper_design']['W_J']:+.3f} J)")
    if res.get("note"):
        lines.append(f"note: {res['note']}")
    return "\n".join(lines) + "\n"


def default_validation(train_names) -> list[str]:
    return [n for n in BUNDLED if n not in train_names]


def read_result(out) -> dict:
    return json.loads((Path(out) / "optimize.json").read_text())
