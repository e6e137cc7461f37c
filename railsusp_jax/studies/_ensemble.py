"""Robust self-powered design over a track class (``railsusp optimize --ensemble PSD:realisations=N:length=L``)
and the spectral-mode design checked on such a class (``--domain spectral``).

A track class is a PSD with a wavelength band, an RMS level and a length; its realisations are the
seeded Gaussian tracks of :func:`railsusp_jax.track.synthesize_track` (seeds 0..N-1 for training,
``VALIDATION_SEED0`` + k for validation: never the same). The ensemble design minimises the mean
ride over the N training realisations (simulated as one vmapped batch) subject to the energy
constraint on every realisation (``all``) or on a Gaussian quantile of the level-free ratio
W / (E+ + |E-|) (``quantile:Q``); it is then checked on fresh realisations beside the optimum on
a single realisation and the paper's K_o: the share that stays self-powered, the worst and mean W,
and the ride.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from ..design import CoDesignProblem, DesignSpace, Limits, SpectralProblem, energy_quantile, solve
from ..model import VehicleParams
from ..track import PSD_NAMES, synthesize_track
from ._report import md_table, save_json, write_csv

VALIDATION_SEED0 = 10_000
ENSEMBLE_NOTE = "ensemble tracks are seeded synthetic realisations of a standard PSD, not measured track"


@dataclasses.dataclass(frozen=True)
class TrackClass:
    """PSD name, realisations, length (m), RMS (mm) and wavelength band (m) of a synthetic track class."""

    psd: str = "german-low"
    realisations: int = 16
    length_m: float = 2500.0
    rms_mm: float = 1.0
    band_m: tuple = (3.0, 80.0)
    spacing_m: float = 0.25

    def track(self, seed: int, name: str | None = None):
        return synthesize_track(self.psd, self.length_m, self.spacing_m, self.rms_mm, tuple(self.band_m), seed=seed,
                                name=name or f"{self.psd}-{seed}")

    def training(self) -> list:
        return [self.track(k) for k in range(self.realisations)]

    def validation(self, n: int) -> list:
        return [self.track(VALIDATION_SEED0 + k) for k in range(n)]

    def to_dict(self) -> dict:
        return {"psd": self.psd, "realisations": self.realisations, "length_m": self.length_m, "rms_mm": self.rms_mm,
                "band_m": list(self.band_m), "spacing_m": self.spacing_m,
                "training_seeds": [0, self.realisations - 1], "validation_seed0": VALIDATION_SEED0}


def parse_ensemble(spec: str) -> TrackClass:
    """'german-low:realisations=16:length=2500[:rms=1:band=3:80]' -> TrackClass."""
    tokens = [t.strip() for t in spec.split(":")]
    psd, items = tokens[0], []
    for t in tokens[1:]:
        if "=" in t or not items:
            items.append(t)
        else:  # band=3:80 - the upper wavelength follows its own colon
            items[-1] += ":" + t
    if psd not in PSD_NAMES:
        raise ValueError(f"--ensemble: unknown PSD {psd!r}; expected one of {', '.join(PSD_NAMES)}")
    kw = {}
    for it in items:
        key, _, val = it.partition("=")
        try:
            if key == "realisations":
                kw["realisations"] = int(val)
                if not 2 <= kw["realisations"] <= 1024:
                    raise ValueError
            elif key == "length":
                kw["length_m"] = float(val)
                if not 10.0 <= kw["length_m"] <= 1e6:
                    raise ValueError
            elif key == "rms":
                kw["rms_mm"] = float(val)
                if not 0 < kw["rms_mm"] <= 100:
                    raise ValueError
            elif key == "band":
                lo, hi = (float(v) for v in val.split(":"))
                if not 0.5 <= lo < hi <= 1e4:
                    raise ValueError
                kw["band_m"] = (lo, hi)
            else:
                raise ValueError(f"--ensemble: unknown key {key!r}; expected realisations, length, rms, band")
        except ValueError as e:
            if str(e).startswith("--ensemble"):
                raise
            raise ValueError(f"--ensemble: {it!r}: expected realisations=2..1024, length=10..1e6 (m), "
                             "rms=(0, 100] (mm), band=LMIN:LMAX with 0.5 <= LMIN < LMAX (m)") from None
    if "realisations" not in kw or "length_m" not in kw:
        raise ValueError("--ensemble: give PSD:realisations=N:length=L (optionally :rms=MM:band=LMIN:LMAX)")
    return TrackClass(psd, **kw)


#: W (J) at or below which a run counts as self-powered: the solver's feasibility tolerance (1e-6 of the
#: normalised constraint W / 10 J), so a design on the constraint (W = +1e-10 J) is not counted as spending
SELF_POWERED_TOL_J = 1e-5


def _stats(m, tracks) -> dict:
    W = np.asarray(m["W"])
    y = np.asarray(m["yca"]) * 1e3
    ok = W <= SELF_POWERED_TOL_J
    return {"self_powered_share": float(np.mean(ok)), "self_powered": int(np.sum(ok)),
            "realisations": len(tracks), "worst_W_J": float(W.max()), "mean_W_J": float(W.mean()),
            "W_ratio_mean": float(np.mean(np.asarray(m["W_norm"]))),
            "W_ratio_std": float(np.std(np.asarray(m["W_norm"]), ddof=1)),
            "mean_yca_mm_s2": float(y.mean()), "max_stroke_mm": float(np.asarray(m["secondary_max"]).max() * 1e3)}


def run_ensemble(track_class: TrackClass, p: VehicleParams | None = None, *, eta=0.35, mu=0.0, vary="rho",
                 bounds=None, objective="yca", constraint="all", validation=64, out=None, force=False,
                 progress=None, limits: Limits | None = None, maxiter: int = 200) -> dict:
    """Ensemble optimum vs single-realisation optimum vs K_o, on ``validation`` fresh realisations."""
    p = VehicleParams() if p is None else p
    if out is not None and not force and (Path(out) / "ensemble.json").exists():
        raise ValueError(f"{out}: holds an ensemble design (ensemble.json); --force overwrites it")
    if validation < 1:
        raise ValueError(f"--validate-realisations: at least 1, got {validation}")
    energy_quantile(constraint)  # refuse a bad --ensemble-constraint before any work
    say = progress or (lambda s: None)
    space = DesignSpace.from_spec(vary, bounds=bounds)
    t0 = time.time()
    say(f"ensemble: {track_class.realisations} + {validation} realisations of {track_class.psd}, "
        f"{track_class.length_m:g} m each (synthetic)")
    train, fresh = track_class.training(), track_class.validation(validation)
    base = dict(p=p, space=space, objective=objective, limits=limits or Limits(), eta=eta, mu=mu)
    single_p = CoDesignProblem((train[0],), **base)
    ens_p = CoDesignProblem(tuple(train), batch_tracks=True, energy_constraint=constraint, **base)
    val_p = CoDesignProblem(tuple(fresh), batch_tracks=True, **base)
    say("ensemble: single-realisation optimum (seed 0)")
    single = solve(single_p, eta, mu, 0.0, maxiter=maxiter)
    say(f"ensemble: single-realisation optimum {single.objective:.4f} ({single.iterations} iterations, "
        f"{time.time() - t0:.1f} s); optimising over all {len(train)} realisations ({constraint})")
    t1 = time.time()
    ens = solve(ens_p, eta, mu, 0.0, x0=single.x, maxiter=maxiter,
                progress=lambda e: say(f"  iter {e['iteration']:3d}: objective {e['objective']:.6f}, max violation "
                                       f"{e['max_violation']:.2e} ({e['seconds']:.1f} s)"))
    t_ens = time.time() - t1
    say(f"ensemble: optimum {ens.objective:.4f} ({ens.iterations} iterations, {t_ens:.1f} s); validating on "
        f"{validation} fresh realisations")
    designs = {"ensemble": ens.x, "single_realisation": single.x, "paper_K_o": space.x0()}
    val = {k: _stats(val_p.compiled_measures(x, eta, mu), fresh) for k, x in designs.items()}
    train_m = {k: _stats(ens_p.compiled_measures(x, eta, mu), train) for k, x in designs.items()}
    for k in val:
        val[k]["ride_cost_over_single_pct"] = 100 * (val[k]["mean_yca_mm_s2"] / val["single_realisation"]["mean_yca_mm_s2"] - 1)
    res = {"track_class": track_class.to_dict(), "energy_constraint": constraint, "eta": eta, "mu": mu,
           "free_variables": list(space.names), "speed_m_s": float(p.speed),
           "design": ens.design, "objective": ens.objective, "active": ens.active, "kkt_residual": ens.kkt_residual,
           "solver": {"iterations": ens.iterations, "success": ens.success, "message": ens.message, "seconds": t_ens},
           "single_realisation": {"design": single.design, "objective": single.objective,
                                  "iterations": single.iterations},
           "paper_design": space.describe(space.x0()), "validation": val, "training": train_m,
           "seconds": time.time() - t0, "note": ENSEMBLE_NOTE}
    if out is not None:
        out = Path(out)
        rows = [[k, v["self_powered"], v["realisations"], 100 * v["self_powered_share"], v["worst_W_J"], v["mean_W_J"],
                 v["mean_yca_mm_s2"], v["ride_cost_over_single_pct"]] for k, v in val.items()]
        write_csv(out / "robustness.csv", ["design", "self_powered", "realisations", "self_powered_pct", "worst_W_J",
                                           "mean_W_J", "mean_yca_mm_s2", "ride_cost_over_single_pct"], rows)
        save_json(out / "ensemble.json", res)
    return res


def robustness_table(res: dict) -> str:
    v = res["validation"]
    label = {"ensemble": f"ensemble optimum ({res['energy_constraint']})", "single_realisation":
             "single-realisation optimum", "paper_K_o": "paper K_o"}
    return md_table(["design", "self-powered on fresh", "worst W (J)", "mean W (J)", "mean y_ca (mm/s^2)",
                     "ride vs single (%)"],
                    [[label[k], f"{d['self_powered']}/{d['realisations']}", d["worst_W_J"], d["mean_W_J"],
                      d["mean_yca_mm_s2"], d["ride_cost_over_single_pct"]] for k, d in v.items()])


def ensemble_text(res: dict) -> str:
    v = res["validation"]
    e, s = v["ensemble"], v["single_realisation"]
    tc = res["track_class"]
    return (f"ensemble design over {tc['realisations']} realisations of {tc['psd']} ({tc['length_m']:g} m, "
            f"{res['energy_constraint']}): objective {res['objective']:.4f} ({res['solver']['iterations']} iterations, "
            f"{res['solver']['seconds']:.1f} s)\n"
            "design: " + ", ".join(f"{k} = {x:.5g}" for k, x in res["design"].items()) + "\n"
            f"on {e['realisations']} fresh realisations: ensemble self-powered on {e['self_powered']} "
            f"({100 * e['self_powered_share']:.1f} %, worst W {e['worst_W_J']:+.2f} J), single-realisation optimum on "
            f"{s['self_powered']} ({100 * s['self_powered_share']:.1f} %, worst W {s['worst_W_J']:+.2f} J); ride cost "
            f"{e['ride_cost_over_single_pct']:+.2f} % over the single-realisation optimum\n"
            f"note: {res['note']}\n")


def run_spectral_design(psd="german-low", p: VehicleParams | None = None, *, rms_mm=1.0, band_m=(3.0, 80.0),
                        eta=0.35, mu=0.0, vary="rho", bounds=None, objective="yca", points=600, check=16,
                        length_m=2500.0, out=None, force=False, progress=None, maxiter: int = 200,
                        energy_margin: float = 0.0) -> dict:
    """Spectral-mode optimum (expected ride at E[W] / (E+ + |E-|) <= -``energy_margin`` from the PSD, no
    simulation), checked in the time domain on ``check`` seeded realisations of the same class, and used as a
    warm start of the time-domain optimisation on the first of them (beside a start from K_o)."""
    p = VehicleParams() if p is None else p
    if out is not None and not force and (Path(out) / "spectral_design.json").exists():
        raise ValueError(f"{out}: holds a spectral design (spectral_design.json); --force overwrites it")
    say = progress or (lambda s: None)
    space = DesignSpace.from_spec(vary, bounds=bounds)
    sp = SpectralProblem(psd, tuple(band_m), rms_mm, p, space, objective, eta=eta, mu=mu, points=points,
                         energy_margin=energy_margin)
    t0 = time.time()
    r = solve(sp, eta, mu, 0.0, maxiter=maxiter)
    t_spec = time.time() - t0
    pred = sp.report(r.x)
    say(f"spectral optimum {r.objective:.4f} ({r.iterations} iterations, {t_spec:.2f} s incl. compilation); "
        f"time-domain check on {check} realisations")
    tc = TrackClass(psd, check, float(length_m), float(rms_mm), tuple(band_m))
    tracks = tc.training()
    base = dict(p=p, space=space, objective=objective, eta=eta, mu=mu)
    td = CoDesignProblem(tuple(tracks), batch_tracks=True, **base)
    checks = {"spectral": _stats(td.compiled_measures(r.x, eta, mu), tracks),
              "paper_K_o": _stats(td.compiled_measures(space.x0(), eta, mu), tracks)}
    one = CoDesignProblem((tracks[0],), **base)
    t1 = time.time()
    warm = solve(one, eta, mu, 0.0, x0=r.x, maxiter=maxiter)
    t_warm = time.time() - t1
    t1 = time.time()
    cold = solve(one, eta, mu, 0.0, maxiter=maxiter)
    t_cold = time.time() - t1
    res = {"psd": psd, "rms_mm": rms_mm, "band_m": list(band_m), "frequency_points": points, "eta": eta, "mu": mu,
           "energy_margin": float(energy_margin),
           "speed_m_s": float(p.speed), "design": r.design, "objective": r.objective, "active": r.active,
           "kkt_residual": r.kkt_residual, "iterations": r.iterations, "seconds": t_spec, "predicted": pred,
           "paper_design_predicted": sp.report(space.x0()),
           "time_domain_check": {"realisations": check, "length_m": float(length_m), "seeds": [0, check - 1],
                                 **checks, "predicted_yca_mm_s2": pred["ride"]["yca"],
                                 "yca_relative_difference": checks["spectral"]["mean_yca_mm_s2"] / pred["ride"]["yca"] - 1},
           "warm_start": {"track": tracks[0].name, "from_spectral": {"objective": warm.objective,
                                                                    "iterations": warm.iterations, "seconds": t_warm},
                          "from_paper_K_o": {"objective": cold.objective, "iterations": cold.iterations,
                                             "seconds": t_cold}},
           "note": ENSEMBLE_NOTE}
    if out is not None:
        save_json(Path(out) / "spectral_design.json", res)
    return res


def spectral_text(res: dict) -> str:
    c = res["time_domain_check"]
    s = c["spectral"]
    w = res["warm_start"]
    return (f"spectral optimum ({res['psd']}, RMS {res['rms_mm']:g} mm, band {res['band_m'][0]:g}-{res['band_m'][1]:g} m): "
            f"expected y_ca {res['objective']:.4f} mm/s^2 at "
            + (f"E[W] / (E+ + |E-|) <= -{res['energy_margin']:g}" if res.get("energy_margin") else "E[W] <= 0")
            + f" ({res['iterations']} iterations, "
            f"{res['seconds']:.2f} s)\n"
            "design: " + ", ".join(f"{k} = {x:.5g}" for k, x in res["design"].items()) + "\n"
            f"time domain, {c['realisations']} realisations of {c['length_m']:g} m: mean y_ca {s['mean_yca_mm_s2']:.3f} "
            f"({100 * c['yca_relative_difference']:+.2f} % vs expected), self-powered on {s['self_powered']}/"
            f"{s['realisations']}, mean W/(E+ + |E-|) {s['W_ratio_mean']:+.4f} (sd {s['W_ratio_std']:.4f}), worst W "
            f"{s['worst_W_J']:+.2f} J\n"
            f"as a warm start on {w['track']}: {w['from_spectral']['iterations']} iterations "
            f"({w['from_spectral']['seconds']:.1f} s) vs {w['from_paper_K_o']['iterations']} from K_o "
            f"({w['from_paper_K_o']['seconds']:.1f} s), objective {w['from_spectral']['objective']:.5f} vs "
            f"{w['from_paper_K_o']['objective']:.5f}\nnote: {res['note']}\n")
