"""Shared pieces of the subcommands: parent parsers for the options they all repeat,
vehicle/actuator loading, track metadata and output."""

from __future__ import annotations

import argparse
import json
import sys

from ..model import ActuatorParams, VehicleParams, load_config
from ..studies import SYNTHETIC_NOTE


def vehicle_parent() -> argparse.ArgumentParser:
    """--speed, --config."""
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--speed", type=float, help="vehicle speed V (m/s); default Table V (50)")
    ap.add_argument("--config", help="TOML file with [vehicle] (Table V) and [actuator] (Table VI) tables")
    return ap


def json_parent() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--json", action="store_true", help="print JSON instead of text")
    return ap


def energy_parent() -> argparse.ArgumentParser:
    """--eta, --mu (eq 14)."""
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--eta", type=float, default=0.35, help="actuator loss coefficient eta (eq 14)")
    ap.add_argument("--mu", type=float, default=0.0, help="storage loss coefficient mu (eq 14)")
    return ap


def weights_parent() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--rho", type=float, nargs=4, metavar=("R1", "R2", "R3", "R4"),
                    help="LQR weights rho1..rho4 (default K_o: 0.01 0.4 0.01 4e-11)")
    return ap


def parse_band(s: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in s.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--band expects LMIN:LMAX in metres, got {s!r}") from None
    return a, b


def vehicle(args) -> VehicleParams:
    p = load_config(args.config)["vehicle"] if getattr(args, "config", None) else VehicleParams()
    if getattr(args, "speed", None) is not None:
        p = p.replace(speed=args.speed)
    return p


def actuator(args) -> ActuatorParams | None:
    return load_config(args.config)["actuator"] if getattr(args, "config", None) else None


def emit(obj: dict, as_json: bool, text: str) -> None:
    if as_json:
        json.dump(obj, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        sys.stdout.write(text)


def track_meta(track) -> dict:
    info = track.info()
    meta = {"name": info["name"], "length_km": info["length_km"], "rms_mm": info["rms_mm"],
            "max_mm": info["max_mm"], "spacing_m": info["spacing_m"], "synthetic": track.synthetic}
    if track.synthetic:
        meta["note"] = SYNTHETIC_NOTE
    return meta
