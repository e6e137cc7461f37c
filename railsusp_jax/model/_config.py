"""TOML configuration: ``[vehicle]`` (Table V) and ``[actuator]`` (Table VI) tables."""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path
from typing import Any

from ._actuator_params import ActuatorParams, actuator_from_dict
from ._params import PARAM_INFO, VehicleParams, _check_value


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


def load_config(path: str | Path) -> dict[str, Any]:
    """Read a TOML config. Returns ``{"vehicle", "actuator", "raw"}``.

    Accepted tables: ``[vehicle]`` (fields of :class:`VehicleParams`),
    ``[actuator]`` (fields of :class:`ActuatorParams`) and
    ``[controller]`` (kept raw).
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
    return {"vehicle": vehicle, "actuator": actuator, "raw": raw}
