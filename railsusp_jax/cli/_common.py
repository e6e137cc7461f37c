"""Shared pieces of the subcommands: parent parsers for the options they all repeat,
vehicle/actuator loading, track metadata and output."""

from __future__ import annotations

import argparse
import hashlib
import json
import math
import sys
from pathlib import Path

import numpy as np

from .. import __version__
from .._errors import NumericalError
from ..control import K_O_RHO, RiccatiError, lqr_design_checked
from ..model import ACTUATOR_INFO, DOF_NAMES, PARAM_INFO, ActuatorParams, VehicleParams, load_config
from ..model._config import RHO_INFO
from ..studies import SYNTHETIC_NOTE
from ..track import DEFAULT_BAND_M, PSD_NAMES, available_tracks, measured_psd, resolve_track
from ._text import for_terminal


def _number(text: str) -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"must be finite, got {text!r}")
    return v


def finite(text: str) -> float:
    """argparse type: a finite number."""
    return _number(text)


def positive(text: str) -> float:
    """argparse type: a finite number > 0."""
    v = _number(text)
    if not v > 0:
        raise argparse.ArgumentTypeError(f"must be finite and > 0, got {text!r}")
    return v


def nonneg(text: str) -> float:
    v = _number(text)
    if not v >= 0:
        raise argparse.ArgumentTypeError(f"must be finite and >= 0, got {text!r}")
    return v


def unit_interval(text: str) -> float:
    """argparse type: a loss coefficient in [0, 1]."""
    v = _number(text)
    if not 0.0 <= v <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text!r}")
    return v


def _int_at_least(text: str, lo: int) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer >= {lo}, got {text!r}") from None
    if v < lo:
        raise argparse.ArgumentTypeError(f"must be an integer >= {lo}, got {text!r}")
    return v


def positive_int(text: str) -> int:
    return _int_at_least(text, 1)


def nonneg_int(text: str) -> int:
    return _int_at_least(text, 0)


class _RhoAction(argparse.Action):
    """--rho R1 R2 R3 R4: rho1..rho3 >= 0, rho4 > 0 (it weights the forces: R must be positive definite)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if not values[3] > 0:
            raise argparse.ArgumentError(self, f"rho4 must be > 0 (the force weight makes R positive definite), "
                                               f"got {values[3]:g}")
        setattr(namespace, self.dest, values)


def vehicle_parent() -> argparse.ArgumentParser:
    """--speed, --config."""
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--speed", type=positive, help="vehicle speed V (m/s, > 0); default Table V (50)")
    ap.add_argument("--config", help="TOML file with [vehicle] (Table V) and [actuator] (Table VI) tables")
    return ap


def json_parent() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--json", action="store_true", help="print JSON instead of text")
    return ap


def energy_parent() -> argparse.ArgumentParser:
    """--eta, --mu (eq 14)."""
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--eta", type=unit_interval, default=0.35, help="actuator loss coefficient eta (eq 14), in [0, 1]")
    ap.add_argument("--mu", type=unit_interval, default=0.0, help="storage loss coefficient mu (eq 14), in [0, 1]")
    return ap


def weights_parent() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(add_help=False)
    ap.add_argument("--rho", type=nonneg, nargs=4, metavar=("R1", "R2", "R3", "R4"), action=_RhoAction,
                    help="LQR weights rho1..rho4 (>= 0, rho4 > 0; default K_o: 0.01 0.4 0.01 4e-11)")
    return ap


#: the default wavelength band (m) of every spectral entry point of the command line (``spectral``, ``optimize
#: --domain spectral``, ``optimize --ensemble``, ``track synth``): the library's (docs/outputs.md, "Wavelength band")
SPECTRAL_BAND_M = DEFAULT_BAND_M


def parse_band(s: str) -> tuple[float, float]:
    try:
        a, b = (float(x) for x in s.split(":"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--band expects LMIN:LMAX in metres, got {s!r}") from None
    return a, b


def _config(args) -> dict | None:
    """The ``--config`` file (:func:`railsusp_jax.model.load_config`), read once per command; None without one."""
    path = getattr(args, "config", None)
    if not path:
        return None
    cached = getattr(args, "_loaded_config", None)
    if cached is None or cached[0] != path:
        cached = (path, load_config(path))
        args._loaded_config = cached
    return cached[1]


def _refuse_unread_tables(args, cfg: dict) -> None:
    """A sweep runs K_o's weights (unless swept) and Table VI's actuator: a [controller] or [actuator] table it
    would not read is refused rather than ignored."""
    if getattr(args, "command", None) != "sweep":
        return
    raw = cfg["raw"]
    if "controller" in raw and getattr(args, "controller", "lqr") != "passive":
        raise ValueError(f"{args.config}: [controller]: sweep does not read the LQR weights of a config (it runs "
                         "K_o unless they are swept): sweep rho1..rho4 (e.g. rho4=4e-11:1e-10:5) or drop the table")
    if raw.get("actuator") and getattr(args, "actuator", "ideal") == "electromechanical":
        raise ValueError(f"{args.config}: [actuator]: sweep runs Table VI's actuator: sweep its fields (e.g. "
                         "screw_pitch=7e-4:9e-4:5) or drop the table")


def vehicle(args) -> VehicleParams:
    """The vehicle of ``--config`` [vehicle] (Table V without it) at ``--speed``. The config's [controller] weights
    become the default of ``--rho`` (an explicit ``--rho`` wins) for the commands that take one."""
    cfg = _config(args)
    p = VehicleParams() if cfg is None else cfg["vehicle"]
    if cfg is not None:
        _refuse_unread_tables(args, cfg)
        if hasattr(args, "rho") and args.rho is None and cfg["controller"] is not None:
            args.rho = weights(args)
    if getattr(args, "speed", None) is not None:
        p = p.replace(speed=args.speed)
    return p


def actuator(args) -> ActuatorParams | None:
    cfg = _config(args)
    return None if cfg is None else cfg["actuator"]


def weights(args) -> tuple[float, ...] | None:
    """LQR weights rho1..rho4: ``--rho`` where the command has it and it is given, else the config's
    [controller] table (weights it leaves out are K_o's), else None (K_o)."""
    if getattr(args, "rho", None) is not None:
        return tuple(args.rho)
    cfg = _config(args)
    if cfg is None or cfg["controller"] is None:
        return None
    return tuple(cfg["controller"].get(k, K_O_RHO[i]) for i, k in enumerate(("rho1", "rho2", "rho3", "rho4")))


def emit(obj: dict, as_json: bool, text: str) -> None:
    """Print the result; JSON is strict (a NaN or infinity is refused, not printed as a bare token) and
    ASCII (json.dumps escapes control characters); text has its control characters escaped
    (:func:`for_terminal`: track names, provenance and file names come from files and the command line)."""
    if as_json:
        try:
            s = json.dumps(obj, indent=2, allow_nan=False)
        except ValueError:
            raise NumericalError("the result holds non-finite values (NaN or infinity); refusing to print it") from None
        sys.stdout.write(s + "\n")
    else:
        sys.stdout.write(for_terminal(text))


def track_meta(track) -> dict:
    """Name, size, RMS, where the track came from (``file``: a path, ``bundled:NAME`` or None for one made
    in memory) and, for a synthetic track, the note that fits: the bundled stand-ins' or another's."""
    info = track.info()
    meta = {"name": info["name"], "length_km": info["length_km"], "rms_mm": info["rms_mm"],
            "max_mm": info["max_mm"], "spacing_m": info["spacing_m"], "synthetic": track.synthetic,
            "file": track.source, "bundled": track.bundled}
    if track.synthetic:
        meta["note"] = SYNTHETIC_NOTE if track.bundled else (
            "a synthetic track" + (f" read from {track.source}" if track.source else "")
            + ", not one of the bundled stand-ins; compare ratios and trends, not absolute values")
    return meta


# ---- the inputs echo: every JSON output says what produced it (docs/outputs.md) -------------------------

#: the JSON key of the echo
INPUTS_KEY = "inputs"
#: the gain's sign convention and its state and input order (docs/outputs.md)
GAIN_CONVENTION = ("u = -K x (python-control's sign; the paper prints u = K x for MATLAB's K), u = [U_1, U_2] "
                   "(N, front and rear secondary lateral actuator forces), x = [q, qdot] with q as in eq (9)")


def _units(info: dict) -> dict:
    return {k: v[1] for k, v in info.items()}


def tool_echo() -> dict:
    """{"name", "version"} of the package that wrote the output."""
    return {"name": "railsusp_jax", "version": __version__}


def gain_echo(p: VehicleParams, rho) -> dict:
    """The LQR gain of eqs (10)-(13) for the vehicle ``p`` and weights ``rho`` (None: K_o): the 2 x 34 matrix
    (N/m, N/rad on the displacements, N s/m, N s/rad on the rates), its convention and state order."""
    out = {"convention": GAIN_CONVENTION, "inputs": ["U_1", "U_2"],
           "states": [*DOF_NAMES, *(f"{n}_dot" for n in DOF_NAMES)],
           "units": "N/m (y), N/rad (psi, theta) on the displacements; N s/m, N s/rad on the rates"}
    try:
        sol, diag = lqr_design_checked(p, K_O_RHO if rho is None else tuple(float(r) for r in rho))
    except RiccatiError as exc:  # the echo never ends a finished run: it says why there is no gain
        return {"matrix": None, "error": str(exc), **out}
    return {"matrix": np.asarray(sol.K, dtype=float).tolist(), "riccati_residual": float(diag["residual"]), **out}


def progress_line(msg: str) -> None:
    """One progress line on stderr (a library study's ``progress``)."""
    print(f"  {msg}", file=sys.stderr, flush=True)


def check_plot(args) -> None:
    """--plot: a .png name, not an existing file unless --force (refused before any work)."""
    if args.plot is None:
        return
    if not str(args.plot).lower().endswith(".png"):
        raise ValueError(f"--plot: a .png file name, got {args.plot!r}")
    if Path(args.plot).exists() and not args.force:
        raise ValueError(f"--plot: {args.plot} exists; --force replaces it")


def psd_source(spec: str) -> tuple:
    """--psd: (a PSD name, ()) for a standard spectrum, else (its Welch :class:`MeasuredPSD`, (the track,))
    for a track file (read by the strict loader: ``track import`` first for a recording car's export)."""
    if spec in PSD_NAMES:
        return spec, ()
    if not Path(spec).exists() and spec not in available_tracks():
        raise ValueError(f"psd: unknown spectrum or track {spec!r}; expected one of {', '.join(PSD_NAMES)} or a track "
                         "file (or a bundled track's name)")
    track = resolve_track(spec)
    return measured_psd(track), (track,)


def track_echo(track) -> dict:
    """Provenance of a track as used: name, ``loaded_from`` (a path, ``bundled:NAME`` or None), length (m),
    samples, spacing (m), the sha256 of its samples (distance and lateral in m, float64 little-endian), the
    sha256 of its file where it was read from one, and its ``# key: value`` provenance."""
    out = {"name": track.name, "loaded_from": track.source, "length_m": float(track.length),
           "samples": track.n_samples, "spacing_m": float(track.spacing), "data_sha256": track.data_sha256(),
           "synthetic": track.synthetic,
           "provenance": dict(track.provenance)}
    src = track.source
    if src and not track.bundled and Path(src).is_file():
        out["file_sha256"] = hashlib.sha256(Path(src).read_bytes()).hexdigest()
    return out


def options_echo(args) -> dict:
    """The command line as parsed: every option's value (argparse names; JSON-ready values only)."""
    def ok(v):
        return v is None or isinstance(v, (bool, int, float, str)) or (
            isinstance(v, (list, tuple)) and all(ok(x) for x in v))

    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in sorted(vars(args).items())
            if not k.startswith("_") and k != "func" and ok(v)}


def inputs_echo(args, *, p: VehicleParams | None = None, act=None, rho=False, tracks=(), eta=None, mu=None,
                **more) -> dict:
    """The ``"inputs"`` block of a command's JSON: the vehicle (SI, Table V field names; ``units`` says each
    unit), the actuator (Table VI fields, or the ideal actuator's name), the LQR weights rho1..rho4 and
    their gain K (``rho=None``: K_o; ``rho=False``: the command has no gain), eta and mu (eq 14), the
    tracks' provenance (:func:`track_echo`), the ``--config`` file and the tool; ``more``: the command's
    own inputs (JSON-ready)."""
    out: dict = {}
    units: dict = {}
    if p is not None:
        out["vehicle"] = p.to_dict()
        units["vehicle"] = _units(PARAM_INFO)
    if act is not None:
        if isinstance(act, ActuatorParams):
            out["actuator"] = {"model": "electromechanical", **act.to_dict(), "c_eq": float(act.c_eq)}
            units["actuator"] = {**_units(ACTUATOR_INFO), "c_eq": "N s/m"}
        else:
            out["actuator"] = {"model": str(act)}
    if rho is not False:
        r = K_O_RHO if rho is None else tuple(float(v) for v in rho)
        out["weights"] = dict(zip(RHO_INFO, map(float, r)))
        units["weights"] = {k: u for k, (u, _) in RHO_INFO.items()}
        out["K"] = gain_echo(p if p is not None else VehicleParams(), r)
    if eta is not None or mu is not None:
        out["energy"] = {"eta": eta, "mu": mu}
    if tracks:
        out["tracks"] = [track_echo(t) for t in tracks]
    out.update(more)
    out["config"] = getattr(args, "config", None)
    out["options"] = options_echo(args)
    out["units"] = units
    out["tool"] = tool_echo()
    return out
