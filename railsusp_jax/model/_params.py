"""Vehicle parameters of Table V as an immutable pytree (SI units).

Every field is a float leaf, so ``jax.grad`` / ``jax.vmap`` apply to any of them,
speed ``V`` included. The paper's values are the defaults. Stiffness and damping
values are "double" values as in Table V, i.e. per wheelset (primary) or per bogie
(secondary), both sides together.

Concrete values are validated on construction and by ``.replace``: a ``ValueError``
names the parameter, its symbol, the value and the allowed range. A traced value (inside
``jit``/``grad``/``vmap``) cannot raise there without a host callback, which would keep the
package's compiled programs from being exported: it is checked by :func:`guard_traced`
instead, which turns a value outside its range into NaN (the returned status: every result
built from it is NaN, and the eager entry points refuse non-finite results). Derivatives
of valid values are unchanged.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

# name: (symbol, unit, kind, description). kind drives validation:
#   "positive": > 0, "nonneg": >= 0, "any": any finite real.
PARAM_INFO: dict[str, tuple[str, str, str, str]] = {
    "wheelset_mass": ("M_w", "kg", "positive", "wheelset mass"),
    "bogie_mass": ("M_t", "kg", "positive", "bogie frame mass"),
    "car_body_mass": ("M_c", "kg", "positive", "car body mass"),
    "wheelset_yaw_inertia": ("I_wz", "kg m^2", "positive", "wheelset yaw inertia"),
    "bogie_yaw_inertia": ("I_tz", "kg m^2", "positive", "bogie yaw inertia"),
    "car_body_yaw_inertia": ("I_cz", "kg m^2", "positive", "car body yaw inertia"),
    "bogie_roll_inertia": ("I_tx", "kg m^2", "positive", "bogie roll inertia"),
    "car_body_roll_inertia": ("I_cx", "kg m^2", "positive", "car body roll inertia"),
    "primary_longitudinal_stiffness": ("K_px", "N/m", "nonneg", "primary longitudinal stiffness (double)"),
    "primary_lateral_stiffness": ("K_py", "N/m", "nonneg", "primary lateral stiffness (double)"),
    "primary_vertical_stiffness": ("K_pz", "N/m", "nonneg", "primary vertical stiffness (double)"),
    "primary_longitudinal_damping": ("C_px", "N s/m", "nonneg", "primary longitudinal damping (double)"),
    "primary_lateral_damping": ("C_py", "N s/m", "nonneg", "primary lateral damping (double)"),
    "primary_vertical_damping": ("C_pz", "N s/m", "nonneg", "primary vertical damping (double)"),
    "secondary_longitudinal_stiffness": ("K_sx", "N/m", "nonneg", "secondary longitudinal stiffness (double)"),
    # > 0: with K_sy = 0 the car body's lateral position is a free integrator and the LQR design has no
    # stabilising Riccati solution (NaN gains, gradients and ride)
    "secondary_lateral_stiffness": ("K_sy", "N/m", "positive", "secondary lateral stiffness (double)"),
    "secondary_vertical_stiffness": ("K_sz", "N/m", "nonneg", "secondary vertical stiffness (double)"),
    "secondary_longitudinal_damping": ("C_sx", "N s/m", "nonneg", "secondary longitudinal damping (double)"),
    "secondary_lateral_damping": ("C_sy", "N s/m", "nonneg", "secondary lateral damping (double); passive vehicle only"),
    "secondary_vertical_damping": ("C_sz", "N s/m", "nonneg", "secondary vertical damping (double)"),
    "bogie_pivot_half_spacing": ("l", "m", "positive", "half of bogie centre pin spacing"),
    "half_wheelbase": ("a", "m", "positive", "half of wheelbase"),
    "half_contact_distance": ("b", "m", "positive", "half of wheelset contact distance"),
    "primary_longitudinal_half_spacing": ("b_1", "m", "positive", "half spacing of primary longitudinal suspension"),
    "secondary_longitudinal_half_spacing": ("b_2", "m", "positive", "half spacing of secondary longitudinal suspension"),
    "primary_vertical_half_spacing": ("b_3", "m", "positive", "half spacing of primary vertical suspension"),
    "secondary_vertical_half_spacing": ("b_4", "m", "positive", "half spacing of secondary vertical suspension"),
    "body_cg_to_secondary_lateral": ("h_cs", "m", "any", "vertical distance car body CG to secondary lateral suspension"),
    "bogie_cg_to_secondary_lateral": ("h_ts", "m", "any", "vertical distance bogie frame CG to secondary lateral suspension"),
    "bogie_cg_to_primary_lateral": ("h_tp", "m", "any", "vertical distance bogie frame CG to primary lateral suspension (paper: -0.2085, taken literally: docs/conventions.md)"),
    "speed": ("V", "m/s", "positive", "vehicle speed"),
    "wheel_radius": ("r_0", "m", "positive", "wheel rolling radius"),
    "longitudinal_creep_coefficient": ("f_11", "N", "positive", "longitudinal Kalker creep coefficient"),
    "lateral_creep_coefficient": ("f_22", "N", "positive", "lateral Kalker creep coefficient"),
    "conicity": ("lambda", "-", "positive", "effective wheel conicity"),
}


class VehicleParams(eqx.Module):
    """Table V of the paper, SI units. Symbols as in eqs (1)-(8)."""

    wheelset_mass: float = 1750.0  #: M_w
    bogie_mass: float = 3296.0  #: M_t
    car_body_mass: float = 32000.0  #: M_c
    wheelset_yaw_inertia: float = 1400.0  #: I_wz
    bogie_yaw_inertia: float = 2100.0  #: I_tz
    car_body_yaw_inertia: float = 2.24e6  #: I_cz
    bogie_roll_inertia: float = 1900.0  #: I_tx
    car_body_roll_inertia: float = 75000.0  #: I_cx
    primary_longitudinal_stiffness: float = 2.9e7  #: K_px
    primary_lateral_stiffness: float = 1.5e7  #: K_py
    primary_vertical_stiffness: float = 1.33e6  #: K_pz
    primary_longitudinal_damping: float = 0.0  #: C_px
    primary_lateral_damping: float = 0.0  #: C_py
    primary_vertical_damping: float = 3.0e4  #: C_pz
    secondary_longitudinal_stiffness: float = 3.4e5  #: K_sx
    secondary_lateral_stiffness: float = 3.5e5  #: K_sy
    secondary_vertical_stiffness: float = 6.8e5  #: K_sz
    secondary_longitudinal_damping: float = 5.0e5  #: C_sx
    secondary_lateral_damping: float = 5.2e4  #: C_sy
    secondary_vertical_damping: float = 1.6e5  #: C_sz
    bogie_pivot_half_spacing: float = 9.0  #: l
    half_wheelbase: float = 1.25  #: a
    half_contact_distance: float = 0.7465  #: b
    primary_longitudinal_half_spacing: float = 1.0  #: b_1
    secondary_longitudinal_half_spacing: float = 1.0  #: b_2
    primary_vertical_half_spacing: float = 1.0  #: b_3
    secondary_vertical_half_spacing: float = 1.0  #: b_4
    body_cg_to_secondary_lateral: float = 0.78  #: h_cs
    bogie_cg_to_secondary_lateral: float = 0.22  #: h_ts
    bogie_cg_to_primary_lateral: float = -0.2085  #: h_tp
    speed: float = 50.0  #: V
    wheel_radius: float = 0.4575  #: r_0
    longitudinal_creep_coefficient: float = 1.12e7  #: f_11
    lateral_creep_coefficient: float = 9.98e6  #: f_22
    conicity: float = 0.05  #: lambda

    def __post_init__(self):
        guard_fields(self, PARAM_INFO)

    def __check_init__(self):
        validate(self, source="VehicleParams")

    def replace(self, **changes: Any) -> "VehicleParams":
        """A copy with some fields changed; concrete values are validated."""
        unknown = set(changes) - set(PARAM_INFO)
        if unknown:
            raise KeyError(f"unknown vehicle parameter(s) {sorted(unknown)}; known: {sorted(PARAM_INFO)}")
        return dataclasses.replace(self, **changes)

    @property
    def wheelset_offsets(self):
        """d = [0, 2a, 2l, 2l + 2a] (m): distance of each wheelset behind the leading one."""
        return wheelset_offsets(self)

    def to_dict(self) -> dict[str, float]:
        return {k: float(getattr(self, k)) for k in PARAM_INFO}


def is_traced(value: Any) -> bool:
    """Whether ``value`` is a JAX tracer (inside ``jit``/``grad``/``vmap``): not checkable on the host."""
    return isinstance(value, jax.core.Tracer)


def guard_traced(value, kind: str):
    """A traced value with NaN where it is outside its range (kind "positive", "nonneg", "any": finite), so
    that every result built from it is NaN (``jnp.where``: derivatives of valid values are unchanged, and
    no host callback keeps a compiled program from being exported). Concrete values pass unchanged."""
    if not is_traced(value):
        return value
    ok = jnp.isfinite(value)
    if kind == "positive":
        ok = ok & (value > 0)
    elif kind == "nonneg":
        ok = ok & (value >= 0)
    return jnp.where(ok, value, jnp.nan)


def guard_fields(module, info: dict) -> None:
    """:func:`guard_traced` on every traced field of a module being initialised (``__post_init__``); ``info``:
    name -> (symbol, unit, kind, ...) as for :func:`check_fields`."""
    for name, (_, _, kind, *_) in info.items():
        value = getattr(module, name)
        if is_traced(value):
            object.__setattr__(module, name, guard_traced(value, kind))


def concrete_values(name: str, value: Any, where: str) -> np.ndarray | None:
    """The concrete value(s) of a field as a float array; None for a tracer (guarded by :func:`guard_traced`
    where it is built) or None itself (a pytree prefix such as a vmap ``in_axes`` spec)."""
    if is_traced(value) or value is None:
        return None
    if isinstance(value, (bool, str, bytes)):
        raise ValueError(f"{where}: '{name}' must be a number, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{where}: '{name}' must be a number, got {value!r}") from None
    return arr


def check_range(name: str, arr: np.ndarray, kind: str, symbol: str, unit: str, where: str) -> None:
    """Raise naming the parameter, the offending value and the allowed range (arrays: every element)."""
    bad = ~np.isfinite(arr)
    if kind == "positive":
        bad |= ~(arr > 0)
        allowed = "finite and > 0"
    elif kind == "nonneg":
        bad |= ~(arr >= 0)
        allowed = "finite and >= 0"
    else:
        allowed = "finite"
    if np.any(bad):
        v = float(np.ravel(arr)[np.argmax(np.ravel(bad))])
        raise ValueError(f"{where}: '{name}' ({symbol}, {unit}) must be {allowed}, got {v:g}")


def _check_value(name: str, value: Any, where: str) -> float:
    """Validate one scalar field value (config files, CLI); returns it as float."""
    arr = concrete_values(name, value, where)
    if arr is None or arr.ndim:
        raise ValueError(f"{where}: '{name}' must be a single number, got {value!r}")
    sym, unit, kind, _ = PARAM_INFO[name]
    check_range(name, arr, kind, sym, unit, where)
    return float(arr)


def check_fields(obj, info: dict, source: str) -> None:
    """Reject non-physical concrete values of ``obj``'s fields, element-wise for batches; ``info``: name ->
    (symbol, unit, kind, ...) (traced values: :func:`guard_traced`)."""
    for name, (sym, unit, kind, *_) in info.items():
        arr = concrete_values(name, getattr(obj, name), source)
        if arr is not None:
            check_range(name, arr, kind, sym, unit, source)


def validate(p: VehicleParams, source: str = "VehicleParams") -> VehicleParams:
    """Reject non-physical concrete values, element-wise for batches (traced values: :func:`guard_traced`)."""
    check_fields(p, PARAM_INFO, source)
    return p


def value_repr(obj) -> str:
    """``Name(field=value, ...)`` with concrete scalars printed as numbers (for small result modules)."""
    parts = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        try:
            parts.append(f"{f.name}={float(v):.6g}")
        except (TypeError, ValueError, jax.errors.ConcretizationTypeError):
            parts.append(f"{f.name}={getattr(v, 'shape', v)}")
    return f"{type(obj).__name__}({', '.join(parts)})"


def wheelset_offsets(p: VehicleParams):
    """d = [0, 2a, 2l, 2l + 2a] (m): distance of each wheelset behind the leading one."""
    a, l = p.half_wheelbase, p.bogie_pivot_half_spacing
    return jnp.stack([jnp.asarray(0.0 * a, dtype=jnp.float64), 2 * a, 2 * l, 2 * l + 2 * a])
