"""Design vector of the co-design optimiser: LQR weights, actuator and PI parameters.

Every entry lives in log coordinates inside the optimiser (``x = log value``) and has
bounds. Names follow the paper:

=========  ===========================================  ======================
name       meaning (symbol)                              default bounds
=========  ===========================================  ======================
rho1..4    LQR weights of eqs (10)-(13)                  see ``DEFAULT_BOUNDS``
rho13      rho1 = rho3 tied (one entry for both)
k_t        motor torque constant k_t (N m/A); k_e = k_t  0.05 .. 2
n          ball-screw pitch n (m/rad)                    1e-4 .. 5e-3
r_arm      winding resistance r_arm (ohm)                0.2 .. 10
pi_kp      PI force-loop proportional gain (V/N)         0.5 .. 50  (alias K_p)
pi_ki      PI force-loop integral gain (V/(N s))         1e-3 .. 50 (alias K_i)
c_eq       equivalent damping (k_t/n)^2/r_arm (N s/m)    1e4 .. 1e6
=========  ===========================================  ======================

Scale gauge. Q, R and N of eqs (10)-(13) are linear in (rho1..rho4), so K(c rho) = K(rho)
for every c > 0: the weights carry one redundant scale, and with all of them free the
optimum is a ray, not a point. When the free weights span that scale (rho1..rho4, or
rho13, rho2, rho4), rho2 is held at its start value (the paper's 0.4): nothing is lost,
and the optimum is unique (``DesignSpace.gauge`` says so; ``fix_scale=False`` keeps it).

``c_eq`` follows from k_t, n and r_arm (eq 17). Setting it moves the screw pitch,
n = k_t / sqrt(c_eq r_arm), everywhere in the project (``ActuatorParams.with_c_eq``,
sweeps, designs), so it cannot be freed together with ``n``; with the ``eq17``
actuator model (ideal force, eq 17 losses) it is the actuator's only parameter.
"""

from __future__ import annotations

import dataclasses
import math

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ..control import K_O_RHO, OutputWeights
from ..model import ActuatorParams

ACTUATOR_FIELDS = {"k_t": "torque_constant", "n": "screw_pitch", "r_arm": "winding_resistance",
                   "pi_kp": "pi_proportional_gain", "pi_ki": "pi_integral_gain"}
#: second JSON "design" keys of the PI gains (the CLI's JSON contract writes both)
LEGACY_KEYS = {"pi_kp": "K_p", "pi_ki": "K_i"}
ALIASES = {"torque_constant": "k_t", "screw_pitch": "n", "winding_resistance": "r_arm",
           "pi_proportional_gain": "pi_kp", "pi_integral_gain": "pi_ki", "K_p": "pi_kp", "K_i": "pi_ki",
           "rho": "rho1,rho2,rho3,rho4", "pi": "pi_kp,pi_ki", "actuator": "k_t,n,r_arm"}
RHO_NAMES = ("rho1", "rho2", "rho3", "rho4")
DEFAULT_BOUNDS = {
    "rho1": (1e-7, 10.0), "rho2": (1e-3, 100.0), "rho3": (1e-7, 10.0), "rho13": (1e-7, 10.0),
    "rho4": (1e-13, 1e-8), "k_t": (0.05, 2.0), "n": (1e-4, 5e-3), "r_arm": (0.2, 10.0),
    "pi_kp": (0.5, 50.0), "pi_ki": (1e-3, 50.0), "c_eq": (1e4, 1e6),
}
UNITS = {"rho1": "-", "rho2": "-", "rho3": "-", "rho4": "N^-2", "k_t": "N m/A", "n": "m/rad",
         "r_arm": "ohm", "pi_kp": "V/N", "pi_ki": "V/(N s)", "c_eq": "N s/m"}
KNOWN = tuple(DEFAULT_BOUNDS)


def parse_vary(spec: str) -> tuple[str, ...]:
    """'rho,c_eq' -> ('rho1','rho2','rho3','rho4','c_eq'); aliases expanded, order kept; a variable given
    twice (also through an alias: 'rho,rho4') is refused."""
    out: list[str] = []
    for raw in [s.strip() for s in spec.split(",") if s.strip()]:
        for name in ALIASES.get(raw, raw).split(","):
            if name not in KNOWN:
                raise ValueError(f"vary: unknown design variable {raw!r}; expected some of "
                                 f"{', '.join(KNOWN + ('rho', 'pi', 'actuator', 'K_p', 'K_i'))}")
            if name in out:
                raise ValueError(f"vary: design variable {name!r} given twice (in {spec!r}; 'rho' is rho1..rho4, "
                                 "'pi' pi_kp,pi_ki, 'actuator' k_t,n,r_arm)")
            out.append(name)
    if not out:
        raise ValueError("vary: no design variable given")
    return tuple(out)


def parse_bounds(spec: str | None) -> dict:
    """'k_t=0.1:1,rho4=1e-12:1e-9' -> {'k_t': (0.1, 1.0), ...}."""
    out = {}
    for item in [s.strip() for s in (spec or "").split(",") if s.strip()]:
        try:
            name, rng = item.split("=")
            lo, hi = (float(v) for v in rng.split(":"))
        except ValueError:
            raise ValueError(f"bounds: {item!r} is not NAME=LO:HI") from None
        name = ALIASES.get(name, name)
        if name not in KNOWN:
            raise ValueError(f"bounds: unknown design variable {name!r}; expected one of {', '.join(KNOWN)}")
        out[name] = (lo, hi)
    return out


def _check_bounds_names(bounds: dict, names: tuple, gauge: str | None) -> None:
    """Refuse bounds of a variable that is not free (they would be ignored), naming it and the free ones."""
    for nm in bounds:
        if nm in names:
            continue
        why = (f"{nm} is held at its start value to fix the common scale of rho1..rho4 (the gauge)" if nm == gauge
               else f"{nm} is not varied")
        raise ValueError(f"bounds: a bound for {nm!r}, but {why}; the varied design variables are "
                         f"{', '.join(names)}")


class DesignSpace(eqx.Module):
    """Which parameters are free, their bounds and the fixed values of the rest.

    ``rho`` and ``actuator`` hold the fixed (and starting) values (arrays of the pytree);
    ``names`` the free entries in order and ``bounds`` their (lo, hi) in raw units (static).
    Build one with :meth:`create` or :meth:`from_spec`.
    """

    names: tuple[str, ...] = eqx.field(static=True)
    rho: tuple = K_O_RHO
    actuator: ActuatorParams = eqx.field(default_factory=ActuatorParams)
    bounds: tuple[tuple[float, float], ...] = eqx.field(static=True, default=())
    tie_back_emf: bool = eqx.field(static=True, default=True)  #: k_e follows k_t (SI motor constants are equal)
    #: weight held fixed to remove the common scale of rho1..rho4 (None: none held)
    gauge: str | None = eqx.field(static=True, default=None)

    @classmethod
    def create(cls, names, rho=K_O_RHO, actuator: ActuatorParams | None = None, bounds: dict | None = None,
               tie_back_emf: bool = True, fix_scale: bool = True) -> "DesignSpace":
        names = tuple(ALIASES.get(nm, nm) if nm in ("K_p", "K_i") else nm for nm in names)
        for nm in names:
            if nm not in KNOWN:
                raise ValueError(f"unknown design variable {nm!r}; expected some of {', '.join(KNOWN)}")
        if len(set(names)) != len(names):
            raise ValueError(f"design variables repeated: {names}")
        if "rho13" in names and ("rho1" in names or "rho3" in names):
            raise ValueError("'rho13' ties rho1 = rho3: do not free rho1 or rho3 as well")
        if "c_eq" in names and "n" in names:
            raise ValueError("c_eq = (k_t/n)^2/r_arm: free c_eq or the screw pitch n, not both")
        gauge = None
        spans = {"rho2", "rho4"} <= set(names) and ("rho13" in names or {"rho1", "rho3"} <= set(names))
        if fix_scale and spans:
            names, gauge = tuple(nm for nm in names if nm != "rho2"), "rho2"
        bounds = {ALIASES[k] if k in ("K_p", "K_i") else k: v for k, v in (bounds or {}).items()}
        _check_bounds_names(bounds, names, gauge)
        bounds = {**DEFAULT_BOUNDS, **bounds}
        for nm in names:
            lo, hi = bounds[nm]
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo < hi):
                raise ValueError(f"bounds: design variable {nm!r} needs finite 0 < lo < hi, got ({lo}, {hi})")
        rho = tuple(OutputWeights.of(rho).to_dict().values())  # four weights, each in its range
        if "rho13" in names:
            rho = (rho[0], rho[1], rho[0], rho[3])
        return cls(names=names, rho=rho, actuator=actuator or ActuatorParams(),
                   bounds=tuple(tuple(float(b) for b in bounds[nm]) for nm in names), tie_back_emf=tie_back_emf,
                   gauge=gauge)

    @classmethod
    def from_spec(cls, vary, actuator: ActuatorParams | None = None, bounds=None, rho=None) -> "DesignSpace":
        """A DesignSpace as given, or one built from ``--vary``-style names ("rho,k_t" or a sequence),
        ``--bounds``-style bounds ("k_t=0.1:1" or a dict) and the fixed/start weights ``rho`` (None: K_o)."""
        if isinstance(vary, DesignSpace):
            return vary
        names = parse_vary(vary) if isinstance(vary, str) else tuple(vary)
        return cls.create(names, rho=K_O_RHO if rho is None else rho, actuator=actuator,
                          bounds=parse_bounds(bounds) if isinstance(bounds, str) else bounds)

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def uses_actuator(self) -> bool:
        return any(nm in ACTUATOR_FIELDS or nm == "c_eq" for nm in self.names)

    def initial_value(self, name: str, c_eq: float | None = None) -> float:
        if name in RHO_NAMES:
            return self.rho[RHO_NAMES.index(name)]
        if name == "rho13":
            return self.rho[0]
        if name == "c_eq":
            return float(self.actuator.c_eq) if c_eq is None else float(c_eq)
        return float(getattr(self.actuator, ACTUATOR_FIELDS[name]))

    def x0(self, c_eq: float | None = None) -> np.ndarray:
        """Log of the starting values, clipped into the bounds."""
        v = np.array([self.initial_value(nm, c_eq) for nm in self.names])
        lo, hi = self.log_bounds()
        return np.clip(np.log(v), lo, hi)

    def log_bounds(self) -> tuple[np.ndarray, np.ndarray]:
        b = np.log(np.asarray(self.bounds, dtype=float).reshape(-1, 2))
        return b[:, 0], b[:, 1]

    def values(self, x) -> dict:
        """Raw (SI) values of the free entries (host arithmetic for a NumPy x: no JAX dispatch)."""
        exp = np.exp if isinstance(x, np.ndarray) else jnp.exp
        return {nm: exp(x[i]) for i, nm in enumerate(self.names)}

    def rho_of(self, x) -> jnp.ndarray:
        v = self.values(x)
        r = [v.get(nm, jnp.asarray(self.rho[i])) for i, nm in enumerate(RHO_NAMES)]
        if "rho13" in v:
            r[0] = r[2] = v["rho13"]
        return jnp.stack(r)

    def actuator_of(self, x) -> ActuatorParams:
        """Actuator with the free entries applied (a pytree: differentiable in x)."""
        v = self.values(x)
        act = self.actuator
        changes = {ACTUATOR_FIELDS[k]: val for k, val in v.items() if k in ACTUATOR_FIELDS}
        if self.tie_back_emf and "k_t" in v:
            changes["back_emf_constant"] = v["k_t"]
        act = dataclasses.replace(act, **changes)
        return act.with_c_eq(v["c_eq"]) if "c_eq" in v else act

    def c_eq_of(self, x, default: float | None = None):
        """c_eq for the eq (17) model (a free entry, or the actuator's)."""
        v = self.values(x)
        if "c_eq" in v:
            return v["c_eq"]
        return self.actuator_of(x).c_eq if default is None else jnp.asarray(default)

    def describe(self, x, actuator_entries: bool = False, c_eq=None) -> dict:
        """JSON 'design': raw values of rho1..rho4 always; with ``actuator_entries`` (or free actuator
        entries) also k_t, n, r_arm, the PI gains and c_eq (``c_eq``: a callable x -> c_eq that
        overrides the actuator's, for the eq (17) model)."""
        v = {nm: float(np.exp(xi)) for nm, xi in zip(self.names, np.asarray(x, dtype=float))}
        r = [v.get(nm, self.rho[i]) for i, nm in enumerate(RHO_NAMES)]
        if "rho13" in v:
            r[0] = r[2] = v["rho13"]
        out = {nm: float(r[i]) for i, nm in enumerate(RHO_NAMES)}  # host arithmetic: no JAX dispatch per call
        if actuator_entries or self.uses_actuator:
            x = np.asarray(x, dtype=float)
            act = self.actuator_of(x)
            for k, f in ACTUATOR_FIELDS.items():
                out[k] = float(getattr(act, f))
                if k in LEGACY_KEYS:
                    out[LEGACY_KEYS[k]] = out[k]
            out["c_eq"] = float(act.c_eq if c_eq is None else c_eq(x))
        return out
