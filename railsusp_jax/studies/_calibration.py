"""Stand-in tracks calibrated to the paper's published responses.

The paper's measured Paddington-Bristol tracks are not public, but it publishes enough of
the vehicle's response to them to pin down their spectral content: per track the RMS and
maximum irregularity and the passive ride (Table I), and the energy W against eta at
mu = 10 % (Table II), whose W = 0 crossing fixes the ratio A+/A- of the K_o design's
mechanical works (W = (1 + eta) A+ - (1 - mu)(1 - eta) A-, eq 14).

:func:`calibrate_stand_in` fits a two-parameter spectral family (the ERRI B176 shape with a
Butterworth high-pass corner ``highpass_m`` and a power-law ``tilt``,
:func:`railsusp_jax.track.spectral_shape`) to two of these: the passive y_ca and the eta at
W = 0. The realisation's RMS is exact by construction; among the seeds tried the one whose
maximum comes closest to the published maximum is kept. The fit is Gauss-Newton
(scipy's ``least_squares``) on the responses of the seeded realisation itself, with the
Jacobian by forward-mode differentiation through the synthesis, the Riccati solve and the
simulation. The works A+, A- that Table II implies are *not* fitted (two parameters, two
targets); they are reported beside the fitted track's works as a check.
"""

from __future__ import annotations

import dataclasses
import time

import jax
import jax.numpy as jnp
import numpy as np

from ..control import K_O_RHO, LQR, Passive
from ..metrics import eta_at_zero_W
from ..model import VehicleParams
from ..track import Track, bundled_track, make_track, synthesis_kwargs_from_provenance, synthesize_track
from ..track._synthesis import base_amplitudes, gaussian_coefficients, shape_realisation, spectral_shape
from ._batch import _study, lqr_study, passive_study

#: Table II of the paper: W (J) at mu = 10 % for these eta, per track
TABLE2_ETAS = (0.25, 0.285, 0.315, 0.325, 0.35)
TABLE2_MU = 0.10
TABLE2_W = {
    "section1": (-13.60, -0.29, 10.93, 14.92, 24.43),
    "section2": (-148.87, -68.40, -0.57, 23.57, 81.05),
    "section3": (-126.01, -67.46, -18.12, -0.55, 41.27),
}


def paper_eta_at_zero_W(Ws, etas=TABLE2_ETAS) -> float:
    """The eta at which a Table II row crosses W = 0 (linear interpolation of the row)."""
    for (e0, w0), (e1, w1) in zip(zip(etas, Ws), zip(etas[1:], Ws[1:])):
        if w0 <= 0 <= w1:
            return e0 + (e1 - e0) * (-w0) / (w1 - w0)
    return float("nan")


def paper_implied_works(Ws, etas=TABLE2_ETAS, mu=TABLE2_MU) -> tuple[float, float]:
    """(A+, A-) in J that a Table II row implies: least squares of W = (1 + eta) A+ - (1 - mu)(1 - eta) A-."""
    e = np.asarray(etas)
    M = np.stack([1 + e, -(1 - mu) * (1 - e)], axis=1)
    (ap, am), *_ = np.linalg.lstsq(M, np.asarray(Ws, dtype=float), rcond=None)
    return float(ap), float(am)


@dataclasses.dataclass(frozen=True)
class StandInTarget:
    """What the paper publishes about one measured track (SI inside: y_ca in m/s^2)."""

    name: str
    length_m: float
    rms_mm: float
    max_mm: float
    passive_yca: float  #: Table I passive RMS y_ca, m/s^2
    eta_at_W0: float  #: Table II's W = 0 crossing at mu = TABLE2_MU
    A_plus: float | None = None  #: works implied by Table II (reported, not fitted), J
    A_minus: float | None = None
    envelope: tuple | None = None  #: relative-level segments [(start_m, end_m, level)]


def _paper_target(name, length_km, rms, mx, yca_mm, envelope=None):
    ap, am = paper_implied_works(TABLE2_W[name])
    return StandInTarget(name, 1000.0 * length_km, rms, mx, 1e-3 * yca_mm, paper_eta_at_zero_W(TABLE2_W[name]),
                         ap, am, envelope)


#: the three measured sections (Table I: max, RMS, length, passive y_ca; Table II). Section 2
#: "includes both smooth and rough parts": its last 1.5 km carry 3x the level of the rest. (Fitting
#: that level to the published maximum 13.4 mm fails: with the ride and eta matched, a Gaussian
#: realisation reaches 10.7 mm at most, even at 10x over the last 1 km; measured maxima come from
#: local defects that a stationary Gaussian model does not have.)
PAPER_TARGETS = {
    "section1": _paper_target("section1", 2.5, 1.0, 3.7, 64.0),
    "section2": _paper_target("section2", 6.0, 1.5, 13.4, 99.2, ((0.0, 4500.0, 1.0), (4500.0, 6000.0, 3.0))),
    "section3": _paper_target("section3", 1.0, 3.2, 12.8, 199.0),
}

#: the family the bundled stand-ins are drawn from (besides the fitted highpass_m and tilt)
FAMILY = {"psd": "german-low", "spacing_m": 0.25, "band_m": (3.0, 1000.0), "highpass_order": 2.0, "fade_in_m": 50.0}


@dataclasses.dataclass(frozen=True)
class Calibration:
    """A fitted stand-in: the generator's arguments and the responses of the realisation."""

    target: StandInTarget
    seed: int
    highpass_m: float
    tilt: float
    achieved: dict  #: passive_yca (m/s^2), eta_at_W0, A_plus, A_minus (J), rms_mm, max_mm
    seeds: tuple  #: per seed tried: (seed, highpass_m, tilt, max_mm, fit residual norm)
    family: dict = dataclasses.field(default_factory=lambda: dict(FAMILY))

    def synthesis_kwargs(self) -> dict:
        t = self.target
        return dict(self.family, length_m=t.length_m, rms_mm=t.rms_mm, seed=self.seed, highpass_m=self.highpass_m,
                    tilt=self.tilt, envelope=None if t.envelope is None else [tuple(e) for e in t.envelope])

    def residuals(self) -> dict:
        t, a = self.target, self.achieved
        out = {"passive_yca_rel": a["passive_yca"] / t.passive_yca - 1, "eta_at_W0_pp": 100 * (a["eta_at_W0"] - t.eta_at_W0),
               "max_mm_rel": a["max_mm"] / t.max_mm - 1}
        if t.A_plus is not None:
            out["A_plus_rel"], out["A_minus_rel"] = a["A_plus"] / t.A_plus - 1, a["A_minus"] / t.A_minus - 1
        return out

    def track(self) -> Track:
        """The calibrated realisation, with the fit's targets and residuals in its provenance."""
        tr = synthesize_track(name=self.target.name, **self.synthesis_kwargs())
        prov = dict(tr.provenance)
        t, a = self.target, self.achieved
        prov.update({
            "calibration": "spectral family fitted to the paper's published responses (railsusp_jax.studies.calibrate_stand_in)",
            "calibration_fitted": "highpass_m, tilt to passive y_ca (Table I) and eta at W = 0, mu 10 % (Table II); "
                                  + "seed: closest max among the fits",
            "calibration_target_passive_yca_mm_s2": f"{1e3 * t.passive_yca:.2f}",
            "calibration_passive_yca_mm_s2": f"{1e3 * a['passive_yca']:.3f}",
            "calibration_target_eta_at_W0_pct": f"{100 * t.eta_at_W0:.3f}",
            "calibration_eta_at_W0_pct": f"{100 * a['eta_at_W0']:.3f}",
            "calibration_target_max_mm": f"{t.max_mm:g}",
            "calibration_paper_implied_works_J": f"A+ {t.A_plus:.1f}, A- {t.A_minus:.1f} (not fitted)",
            "calibration_works_J": f"A+ {a['A_plus']:.1f}, A- {a['A_minus']:.1f}",
            "calibration_seeds_tried": ";".join(f"{r[0]}:max {r[3]:.2f}" + ("" if r[4] < _FIT_TOL else ":no fit")
                                                for r in self.seeds),
        })
        return make_track(np.asarray(tr.distance), np.asarray(tr.lateral), name=tr.name, provenance=prov)


def _responses_fn(p, target: StandInTarget, family: dict, rho):
    """theta = (log highpass_m, tilt), coefficients -> (passive y_ca, eta at W = 0, max |y|)."""
    n = int(round(target.length_m / family["spacing_m"])) + 1
    om, amp0 = base_amplitudes(family["psd"], n, family["spacing_m"], family["band_m"])
    om_safe = np.where(om > 0, om, 1.0)
    s = np.arange(n) * family["spacing_m"]
    envelope = None if target.envelope is None else [tuple(e) for e in target.envelope]

    def responses(theta, g):
        shape = spectral_shape(jnp.asarray(om_safe), jnp.exp(theta[0]), family["highpass_order"], theta[1], xp=jnp)
        y = jnp.fft.irfft(0.5 * n * amp0 * jnp.sqrt(shape) * g, n=n)
        y = shape_realisation(y, s, target.rms_mm, envelope, family["fade_in_m"], xp=jnp)
        track = Track(distance=jnp.asarray(s), lateral=y, spacing=family["spacing_m"], name=target.name)
        a = _study(p, track, None, None, controller=Passive(), substeps=1)
        b = _study(p, track, rho, None, controller=LQR(), substeps=1)
        return jnp.stack([a["yca"], eta_at_zero_W(b["A_plus"], b["A_minus"], TABLE2_MU), jnp.max(jnp.abs(y))])

    return responses, n


#: a seed's fit counts as converged when the residual norm (log y_ca, eta in points) is below this
_FIT_TOL = 1e-6

#: bounds of (log highpass_m, tilt): corners 10-500 m, tilt within +-2 (a seed whose fit cannot reach the
#: targets inside them is not used)
_LOWER, _UPPER = [np.log(10.0), -2.0], [np.log(500.0), 2.0]


def calibrate_stand_in(target: StandInTarget, p: VehicleParams | None = None, seeds=range(16), rho=K_O_RHO,
                       family: dict | None = None, progress=None) -> Calibration:
    """Fit ``highpass_m`` and ``tilt`` of the stand-in family for each seed; keep the seed whose
    realisation's maximum is closest to ``target.max_mm`` among the fits that converged."""
    from scipy.optimize import least_squares

    p = VehicleParams() if p is None else p
    family = dict(FAMILY if family is None else family)
    rho = jnp.asarray(rho, dtype=jnp.float64)
    responses, n = _responses_fn(p, target, family, rho)
    f = jax.jit(responses)
    jac = jax.jit(jax.jacfwd(responses))
    goal = np.array([np.log(target.passive_yca), 100 * target.eta_at_W0])

    def resid(r):
        return np.array([np.log(r[0]), 100 * r[1]]) - goal

    rows, t0 = [], time.perf_counter()
    for seed in seeds:
        g = jnp.asarray(gaussian_coefficients(n, seed))
        memo = {}

        def ev(th):
            key = tuple(th)
            if key not in memo:
                memo[key] = np.asarray(f(jnp.asarray(th), g))
            return memo[key]

        def J(th):
            r, d = ev(th), np.asarray(jac(jnp.asarray(th), g))
            return np.stack([d[0] / r[0], 100 * d[1]])

        sol = least_squares(lambda th: resid(ev(th)), x0=[np.log(55.0), 0.0], jac=J, bounds=(_LOWER, _UPPER),
                            xtol=1e-12, ftol=1e-12, gtol=1e-12)
        hp, tilt = float(np.exp(sol.x[0])), float(sol.x[1])
        mx = float(1e3 * ev(sol.x)[2])
        rows.append((int(seed), hp, tilt, mx, float(np.linalg.norm(sol.fun))))
        if progress is not None:
            progress(f"calibrate {target.name}: seed {seed}: highpass {hp:.2f} m, tilt {tilt:+.3f}, max {mx:.2f} mm "
                     f"(target {target.max_mm:g}), residual {np.linalg.norm(sol.fun):.1e}, {time.perf_counter() - t0:.0f} s")
    ok = [r for r in rows if r[4] < _FIT_TOL]
    if not ok:
        raise RuntimeError(f"calibration of {target.name}: no seed of {list(seeds)} fits the targets "
                           f"(smallest residual {min(r[4] for r in rows):.2e})")
    seed, hp, tilt, _, _ = min(ok, key=lambda r: (abs(r[3] - target.max_mm), r[0]))
    cal = Calibration(target, seed, hp, tilt, {}, tuple(rows), family)
    track = synthesize_track(name=target.name, **cal.synthesis_kwargs())
    return dataclasses.replace(cal, achieved=stand_in_responses(track, p, rho))


def stand_in_responses(track: Track, p: VehicleParams | None = None, rho=K_O_RHO) -> dict:
    """The calibration quantities of a track: passive y_ca, K_o's works and eta at W = 0 (mu 10 %), RMS, max."""
    p = VehicleParams() if p is None else p
    a, b = passive_study(p, track), lqr_study(p, track, jnp.asarray(rho, dtype=jnp.float64))
    info = track.info()
    ap, am = float(b["A_plus"]), float(b["A_minus"])
    return {"passive_yca": float(a["yca"]), "eta_at_W0": float(eta_at_zero_W(ap, am, TABLE2_MU)), "A_plus": ap,
            "A_minus": am, "rms_mm": info["rms_mm"], "max_mm": info["max_mm"]}


#: the stress track: section 3's calibrated family at twice its RMS, another seed
STRESS = {"base": "section3", "rms_factor": 2.0, "seed": 101}


def stress_track(section3: Track | None = None) -> Track:
    """Twice section 3's RMS in section 3's fitted spectral family (a fresh seed): the track on which
    the energy guard is stressed (bundled as ``stress``)."""
    base = bundled_track(STRESS["base"]) if section3 is None else section3
    kw = synthesis_kwargs_from_provenance(base.provenance)
    kw.update(rms_mm=STRESS["rms_factor"] * kw["rms_mm"], seed=STRESS["seed"])
    t = synthesize_track(name="stress", **kw)
    prov = dict(t.provenance)
    prov["stress"] = (f"{STRESS['rms_factor']:g}x the RMS of {STRESS['base']} in its calibrated spectral family, "
                      f"seed {STRESS['seed']} (railsusp_jax.studies.stress_track)")
    return make_track(np.asarray(t.distance), np.asarray(t.lateral), name="stress", provenance=prov)
