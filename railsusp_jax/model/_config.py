"""TOML configuration: ``[vehicle]`` (Table V), ``[actuator]`` (Table VI) and ``[controller]`` (the LQR
weights of eqs (10)-(13)) tables."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from ._actuator_params import ActuatorParams, actuator_from_dict
from ._params import PARAM_INFO, VehicleParams, _check_value, check_range, concrete_values


def params_from_dict(values: dict[str, Any], source: str = "config", base: VehicleParams | None = None) -> VehicleParams:
    """Override ``base`` (default: Table V) with ``values``; strict on keys and values."""
    base = base if base is not None else VehicleParams()
    unknown = sorted(set(values) - set(PARAM_INFO))
    if unknown:
        raise ValueError(
            f"{source}: unknown vehicle parameter(s) {unknown}; expected some of: {', '.join(sorted(PARAM_INFO))}"
        )
    clean = {k: _check_value(k, v, source) for k, v in values.items()}
    return dataclasses.replace(base, **clean)


#: the LQR weights of a ``[controller]`` table: name -> (unit, kind) (rho4 weights the forces: > 0)
RHO_INFO = {"rho1": ("-", "nonneg"), "rho2": ("-", "nonneg"), "rho3": ("-", "nonneg"), "rho4": ("N^-2", "positive")}


def controller_from_dict(values: dict[str, Any], source: str = "config [controller]") -> dict[str, float]:
    """The LQR weights a ``[controller]`` table gives: ``rho = [r1, r2, r3, r4]`` or some of ``rho1`` ..
    ``rho4`` (the others are left to the caller: K_o's), not both; unknown keys and bad values refused."""
    unknown = sorted(set(values) - {"rho", *RHO_INFO})
    if unknown:
        raise ValueError(f"{source}: unknown key(s) {unknown}; expected rho = [rho1, rho2, rho3, rho4] or some of "
                         "rho1, rho2, rho3, rho4")
    if "rho" in values:
        if set(values) != {"rho"}:
            raise ValueError(f"{source}: give rho = [...] or rho1..rho4, not both")
        rho = values["rho"]
        if not isinstance(rho, list) or len(rho) != 4:
            raise ValueError(f"{source}: rho must be a list of 4 numbers [rho1, rho2, rho3, rho4], got {rho!r}")
        values = dict(zip(RHO_INFO, rho))
    out = {}
    for name, v in values.items():
        arr = concrete_values(name, v, source)
        if arr is None or arr.ndim:
            raise ValueError(f"{source}: '{name}' must be a single number, got {v!r}")
        unit, kind = RHO_INFO[name]
        check_range(name, arr, kind, name, unit, source)
        out[name] = float(arr)
    return out


def load_config(path: str | Path) -> dict[str, Any]:
    """Read a TOML config. Returns ``{"vehicle", "actuator", "controller", "raw"}``.

    Accepted tables: ``[vehicle]`` (fields of :class:`VehicleParams`),
    ``[actuator]`` (fields of :class:`ActuatorParams`) and
    ``[controller]`` (the LQR weights, :func:`controller_from_dict`; ``"controller"`` is None
    without the table). Unknown tables and keys are refused naming them and the table.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"{path}: cannot read config: {exc}") from exc
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{path}: invalid TOML: {exc}") from exc
    allowed = {"vehicle", "actuator", "controller"}
    bad = sorted(set(raw) - allowed)
    if bad:
        raise ValueError(f"{path}: unknown table(s) or key(s) {bad}; expected tables {sorted(allowed)}")
    vehicle_raw = raw.get("vehicle", {})
    if not isinstance(vehicle_raw, dict):
        raise ValueError(f"{path}: [vehicle] must be a table")
    vehicle = params_from_dict(vehicle_raw, source=f"{path} [vehicle]")
    act_raw = raw.get("actuator", {})
    if not isinstance(act_raw, dict):
        raise ValueError(f"{path}: [actuator] must be a table")
    actuator = actuator_from_dict(act_raw, source=f"{path} [actuator]") if act_raw else ActuatorParams()
    ctrl_raw = raw.get("controller")
    if ctrl_raw is not None and not isinstance(ctrl_raw, dict):
        raise ValueError(f"{path}: [controller] must be a table")
    controller = None if ctrl_raw is None else controller_from_dict(ctrl_raw, source=f"{path} [controller]")
    return {"vehicle": vehicle, "actuator": actuator, "controller": controller, "raw": raw}


def _toml_float(name: str, v) -> str:
    """``name = value`` with the value's repr (the shortest text that reads back to the same float64)."""
    import math

    x = float(v)
    if not math.isfinite(x):
        raise ValueError(f"config: '{name}' must be finite to be written, got {x!r}")
    return f"{name} = {x!r}"


def dump_config(vehicle: VehicleParams, actuator: ActuatorParams | None = None, controller=None,
                comments: tuple[str, ...] = ()) -> str:
    """TOML text that :func:`load_config` reads back to the same numbers (every float by its repr):
    ``[vehicle]`` (every field of ``vehicle``, SI), ``[actuator]`` (every field, where given) and
    ``[controller]`` rho1..rho4 (``controller``: a mapping or a sequence of the four weights, where given);
    ``comments``: lines written first as ``# ...``."""
    lines = [f"# {' '.join(str(c).split())}" for c in comments]  # one line each: a newline would end the comment
    lines += ["[vehicle]", *(_toml_float(k, v) for k, v in vehicle.to_dict().items())]
    if actuator is not None:
        lines += ["", "[actuator]", *(_toml_float(k, v) for k, v in actuator.to_dict().items())]
    if controller is not None:
        rho = controller if isinstance(controller, dict) else dict(zip(RHO_INFO, controller))
        lines += ["", "[controller]", *(_toml_float(k, rho[k]) for k in RHO_INFO)]
    return "\n".join(lines) + "\n"
