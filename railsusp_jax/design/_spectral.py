"""Co-design in the frequency domain: expected ride and expected work ratio of a track PSD.

For the linear LQR closed loop and a stationary Gaussian track with one-sided spatial PSD S,
the RMS ride indices and the expected mechanical powers follow in closed form
(:mod:`railsusp_jax.metrics` ``spectral_ride``, ``expected_energy_rate``: E[p+-] of the product of
two jointly Gaussian signals), with no simulation. :class:`SpectralProblem` minimises the
expected objective subject to

* the expected energy ratio E[W] / (E[E+] + |E[E-]|) <= -``energy_margin`` (level-free: the works
  scale with the amplitude squared, so the sign of E[W] does not depend on the RMS; a margin > 0
  keeps the design self-powered on realisations whose sampled ratio scatters above the expected one);
* peak factor x sigma of the secondary stroke and the primary deflections <= their limits (a
  Gaussian peak factor of 3 by default; these do depend on ``rms_mm``);
* the closed-loop spectral abscissa <= -margin,

with the same interface as :class:`~railsusp_jax.design.CoDesignProblem` for the scipy driver
(:class:`~railsusp_jax.design.CompiledProblem`)
(ideal actuator, eq 14 with eta, mu). The time-domain check of its design on realisations of the
same class is :func:`railsusp_jax.studies.run_spectral_design`.
"""

from __future__ import annotations

import dataclasses
import jax
import jax.numpy as jnp
import numpy as np

from ..control import close_loop, lqr_design
from ..metrics import RIDE_KEYS, expected_energy_rate, spectral_ride, stability_measures
from ..metrics import frequency
from ..model import VehicleParams, active_plant
from ..track import PSD_NAMES
from ._problem import ENERGY_QUANTILE_SCALE, CompiledProblem, Limits, compiled_programs, parse_objective
from ._space import DesignSpace


@dataclasses.dataclass(frozen=True)
class SpectralProblem(CompiledProblem):
    """Best expected ride for a track PSD at E[W] <= 0 (ideal actuator); see the module."""

    psd: str = "german-low"
    band_m: tuple = (3.0, 80.0)
    rms_mm: float = 1.0
    p: VehicleParams = dataclasses.field(default_factory=VehicleParams)
    space: DesignSpace | str | tuple = "rho"
    objective: tuple | str = (("yca", 1.0),)
    limits: Limits = Limits()
    eta: float = 0.35
    mu: float = 0.0
    budget: float = 0.0
    points: int = 1200
    peak_factor: float = 3.0
    actuator_model: str = "ideal"
    #: required E[W] / (E+ + |E-|) <= -energy_margin (0: E[W] <= 0)
    energy_margin: float = 0.0
    smooth_width = None
    substeps = 0

    def __post_init__(self):
        object.__setattr__(self, "space", DesignSpace.from_spec(self.space))
        if isinstance(self.objective, str):
            object.__setattr__(self, "objective", parse_objective(self.objective))
        if self.psd not in PSD_NAMES:
            raise ValueError(f"--psd: unknown spectrum {self.psd!r}; expected one of {', '.join(PSD_NAMES)}")
        if not self.rms_mm > 0:
            raise ValueError(f"--rms: must be > 0 mm, got {self.rms_mm}")
        if self.space.uses_actuator:
            raise ValueError("--domain spectral: the ideal actuator only (free LQR weights, rho...)")
        if float(self.budget) != 0.0:
            raise ValueError("--domain spectral bounds the expected energy ratio: --budget must be 0")
        if not 0.0 <= float(self.energy_margin) < 1.0:
            raise ValueError(f"--energy-margin: a share of E+ + |E-| in [0, 1), got {self.energy_margin}")
        if not self.points >= 50:
            raise ValueError(f"--points: at least 50 frequency points, got {self.points}")
        lo, hi = self.band_m
        if not 0 < lo < hi:
            raise ValueError(f"--band: 0 < LMIN < LMAX, got {self.band_m}")
        with jax.ensure_compile_time_eval():
            V = float(self.p.speed)
            om = np.geomspace(2 * np.pi * V / hi, 2 * np.pi * V / lo, self.points)
            St = np.asarray(frequency.track_psd_time(self.psd, om, V, self.rms_mm, self.band_m))
        self.__dict__["_spectrum_np"] = (om, St)

    tracks = ()

    @property
    def track_names(self) -> list[str]:
        return [f"spectral:{self.psd}"]

    def constraint_names(self) -> list[str]:
        t = self.track_names[0]
        return [f"W_ratio[{t}]", f"secondary_stroke[{t}]", f"primary_deflection[{t}]", "stability"]

    def _spectrum(self):
        """(omega, S(omega / V) / V) as constants, computed once outside any trace."""
        om, St = self.__dict__["_spectrum_np"]
        return jnp.asarray(om), jnp.asarray(St)

    def measures(self, x, eta=None, mu=None, forward_mode=False):
        eta, mu, _ = self._defaults(eta, mu, None)
        sol = lqr_design(active_plant(self.p), self.space.rho_of(jnp.asarray(x)), forward_mode=forward_mode)
        system = close_loop(self.p, sol, None)
        om, St = self._spectrum()
        H = frequency.loop_frequency_response(sol.plant, sol.K, om)  # = frequency_response(system, om)
        o = system.outputs
        sd = lambda n: jnp.sqrt(frequency.covariance(H, St, om, o.index(n), o.index(n)))  # noqa: E731
        out = dict(spectral_ride(system, St, om, H))
        fl = expected_energy_rate(system, St, om, eta, mu, H)
        out["W_rate"], out["E_plus_rate"], out["E_minus_rate"] = fl.W, fl.E_plus, fl.E_minus
        out["W_norm"] = fl.W / (fl.E_plus - fl.E_minus)
        out["secondary_sigma"] = jnp.maximum(sd("z1"), sd("z2"))
        out["primary_sigma"] = jnp.max(jnp.stack([sd(f"primary{i}") for i in range(1, 5)]))
        out["abscissa"], out["min_damping"] = stability_measures(system.A)
        return out

    def from_measures(self, m, budget=None):
        obj = sum(w * m[k] for k, w in self.objective) * 1e3
        L, k = self.limits, self.peak_factor
        c = jnp.stack([(m["W_norm"] + self.energy_margin) * ENERGY_QUANTILE_SCALE,
                       (k * m["secondary_sigma"] - L.secondary_stroke_m) / L.secondary_stroke_m,
                       (k * m["primary_sigma"] - L.primary_deflection_m) / L.primary_deflection_m,
                       (m["abscissa"] + L.stability_margin) * 10.0])
        return obj, c

    def parts(self):
        """(arrays, shape): the vehicle, actuator and spectrum, and the hashable rest (no __post_init__)."""
        shape = object.__new__(SpectralProblem)
        shape.__dict__.update({f.name: getattr(self, f.name) for f in dataclasses.fields(self)})
        shape.__dict__.update(p=None, space=dataclasses.replace(self.space, actuator=None), _spectrum_np=None)
        return (self.p, self.space.actuator, self.__dict__["_spectrum_np"]), shape

    @staticmethod
    def from_parts(arrays, shape: "SpectralProblem") -> "SpectralProblem":
        p, act, spectrum = arrays
        out = object.__new__(SpectralProblem)
        out.__dict__.update(shape.__dict__)
        out.__dict__.update(p=p, space=dataclasses.replace(shape.space, actuator=act), _spectrum_np=spectrum)
        return out

    def report(self, x, eta=None, mu=None) -> dict:
        m = self.compiled_measures(x, eta, mu)
        return {"ride": {k: float(m[k]) * 1e3 for k in RIDE_KEYS}, "W_rate_W": float(m["W_rate"]),
                "E_plus_rate_W": float(m["E_plus_rate"]), "E_minus_rate_W": float(m["E_minus_rate"]),
                "W_ratio": float(m["W_norm"]),
                "secondary_stroke_peak_mm": self.peak_factor * float(m["secondary_sigma"]) * 1e3,
                "primary_deflection_peak_mm": self.peak_factor * float(m["primary_sigma"]) * 1e3,
                "spectral_abscissa": float(m["abscissa"])}


#: a spectral optimisation makes ~30 Jacobian calls of ~20 ms: compilation is most of its time, so its
#: programs are compiled with XLA's backend optimisation off (~1/3 faster to compile, ~20 % slower per
#: call) and values come from the Jacobian program (one program to compile)
SpectralProblem._PROGRAMS = compiled_programs(SpectralProblem, "spectral", {"xla_backend_optimization_level": 0})
SpectralProblem._VALUES_FROM_JACOBIAN = True
