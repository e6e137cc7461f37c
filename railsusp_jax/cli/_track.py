"""``railsusp track info | synth``: inspect and synthesise track files."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path

from ..track import resolve_track, synthesize_track, write_track
from ..track._resources import MEMORY_ENV, MemoryEstimateError
from ._common import (INPUTS_KEY, SPECTRAL_BAND_M, emit, inputs_echo, json_parent, nonneg, nonneg_int, parse_band,
                      positive)


def add_max_memory(parser) -> None:
    """--max-memory GB: the memory limit of the estimate (default: the machine's available memory)."""
    parser.add_argument("--max-memory", type=positive, metavar="GB", default=None,
                        help=f"refuse a job estimated to need more memory than this (GB; default ${MEMORY_ENV}, "
                             "else the machine's available memory)")


def max_memory_of(args) -> float | None:
    return None if args.max_memory is None else args.max_memory * 1e9


@contextlib.contextmanager
def memory_in_options():
    """A memory refusal naming the command-line ways to raise the limit."""
    try:
        yield
    except MemoryEstimateError as e:
        raise e.reworded(f"--max-memory GB or ${MEMORY_ENV} (GB)") from None


def _parse_envelope(s: str):
    segs = []
    for part in s.split(","):
        try:
            a, b, c = (float(x) for x in part.split(":"))
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"--envelope expects START:END:LEVEL[,...] (m, m, relative level), got {part!r}") from None
        segs.append((a, b, c))
    return segs


def add_parser(sub):
    t = sub.add_parser("track", help="track files: info, synth")
    tsub = t.add_subparsers(dest="track_command", required=True)
    ti = tsub.add_parser("info", help="length, RMS, max and provenance of a track", parents=[json_parent()])
    ti.add_argument("file")
    ti.set_defaults(func=run_info)
    ts = tsub.add_parser("synth", help="synthesise a track from a standard spectrum", parents=[json_parent()])
    ts.add_argument("--psd", default="german-low", help="german-low|german-high|fra-1..fra-6")
    ts.add_argument("--length", type=positive, default=2500.0, help="length (m)")
    ts.add_argument("--spacing", type=positive, default=0.25, help="sample spacing (m)")
    ts.add_argument("--rms", type=positive, default=1.0, help="target RMS (mm)")
    ts.add_argument("--band", type=parse_band, default=SPECTRAL_BAND_M,
                    help="wavelength band LMIN:LMAX (m; default %(default)s)")
    ts.add_argument("--seed", type=nonneg_int, default=0, help="random seed (an integer >= 0)")
    ts.add_argument("--fade-in", type=nonneg, default=50.0, help="raised-cosine fade-in length (m)")
    ts.add_argument("--envelope", type=_parse_envelope, default=None,
                    help="relative level segments START:END:LEVEL,... (m)")
    ts.add_argument("--out", required=True)
    add_max_memory(ts)
    ts.set_defaults(func=run_synth)


def run_info(args) -> int:
    t = resolve_track(args.file)
    info = t.info()
    info["synthetic"] = t.synthetic
    text = "".join(f"{k}: {v}\n" for k, v in info.items() if k != "provenance")
    text += "".join(f"  {k}: {v}\n" for k, v in info["provenance"].items())
    info[INPUTS_KEY] = inputs_echo(args, tracks=[t])
    emit(info, args.json, text)
    return 0


def run_synth(args) -> int:
    with memory_in_options():
        t = synthesize_track(psd=args.psd, length_m=args.length, spacing_m=args.spacing, rms_mm=args.rms,
                             band_m=args.band, seed=args.seed, name=Path(args.out).stem, envelope=args.envelope,
                             fade_in_m=args.fade_in, max_memory=max_memory_of(args))
    write_track(args.out, t)
    info = t.info()
    info[INPUTS_KEY] = inputs_echo(args, tracks=[t])
    emit(info, args.json, f"wrote {args.out}: {info['length_km']:.3f} km, RMS {info['rms_mm']:.3f} mm, "
                          f"max {info['max_mm']:.3f} mm\n")
    return 0
