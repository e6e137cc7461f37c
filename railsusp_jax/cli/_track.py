"""``railsusp track info | synth | import``: inspect, synthesise and import track files."""

from __future__ import annotations

import argparse
import contextlib
from pathlib import Path

from ..track import resolve_track, synthesize_track, write_track
from ..track._import import DEFAULT_MAX_GAP_M, DEFAULT_SPIKE_SIGMA, import_track
from ..track._track import TrackError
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
    t = sub.add_parser("track", help="track files: info, synth, import")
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
    tm = tsub.add_parser("import", parents=[json_parent()],
                         help="a measured file (recording-car export: own columns and units, gaps, spikes, uneven "
                              "spacing, chainage) as a clean distance_m,lateral_mm CSV, with a report of every step",
                         description="Import a measured track file. Delimiter (comma, semicolon, tab) and decimal "
                                     "comma are detected; a BOM and CR LF line ends are accepted. The steps and "
                                     "rules: docs/track_import.md.")
    tm.add_argument("file")
    tm.add_argument("--distance", required=True, metavar="COLUMN[:m|km]",
                    help="the distance or chainage column and its unit (m default; km+m strings such as 57+300.25 "
                         "are read as chainage); the imported distance starts at 0, the first chainage is kept")
    tm.add_argument("--lateral", required=True, metavar="COLUMN[:mm|m] | LEFT+RIGHT:mean[:mm|m]",
                    help="the alignment column and its unit (mm default), or two rails' columns combined into the "
                         "centreline (their mean)")
    tm.add_argument("--max-gap", type=positive, default=DEFAULT_MAX_GAP_M, metavar="M",
                    help="longest stretch without lateral values (NaN, empty, removed spikes, missing rows) that "
                         "is bridged, m (default %(default)g); a longer one is refused naming its chainage")
    tm.add_argument("--spacing", type=positive, default=None, metavar="M",
                    help="spacing of the uniform grid, m (default: the file's median step)")
    tm.add_argument("--spike-sigma", type=positive, default=DEFAULT_SPIKE_SIGMA, metavar="S",
                    help="a value whose second difference is beyond S robust standard deviations is a spike "
                         "(default %(default)g)")
    tm.add_argument("--keep-spikes", action="store_true", help="flag spikes but keep them (default: remove and fill)")
    tm.add_argument("--out", required=True, metavar="CLEAN.csv", help="the imported track (distance_m,lateral_mm)")
    tm.add_argument("--force", action="store_true", help="replace an existing --out file")
    tm.set_defaults(func=run_import)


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


def run_import(args) -> int:
    out = Path(args.out)
    if out.is_dir():
        raise ValueError(f"--out: {out} is a folder (give a CSV file name)")
    if out.exists() and not args.force:
        raise ValueError(f"--out: {out} exists; --force replaces it")
    try:
        t, rep = import_track(args.file, args.distance, args.lateral, max_gap_m=args.max_gap, spacing_m=args.spacing,
                              spike_sigma=args.spike_sigma, keep_spikes=args.keep_spikes, name=out.stem)
    except TrackError as e:  # the library names its parameter; the command line its option
        raise TrackError(str(e).replace("raise max_gap_m", "raise --max-gap").replace("max_gap_m =", "--max-gap"))
    write_track(out, t)
    info = {"import": rep.to_json(), "written": str(out), **t.info(), "synthetic": False}
    info[INPUTS_KEY] = inputs_echo(args, tracks=[t])
    emit(info, args.json, rep.text() + f"wrote {out}\n")
    return 0
