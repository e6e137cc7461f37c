"""Regenerate the bundled synthetic stand-in tracks (section1..3, stress).

The paper's measured Paddington-Bristol data are not public. The stand-ins are seeded
Gaussian realisations of the ERRI/ORE B176 'German' low-disturbance alignment spectrum,
shaped by a Butterworth high-pass corner and a power-law tilt that are *calibrated* per
track to the paper's published responses (:func:`calibrate_stand_in`): the passive ride
y_ca of Table I and the eta at which W = 0 at mu = 10 % in Table II. Length and RMS are
Table I's; the seed (of 0..15) is the one whose maximum is closest to Table I's. Section 2's
last 1.5 km carry 3x the level of the rest ("smooth and rough parts"). Each file's header
records the generator's arguments, the targets and what the fit reached.

The files are written into the folder the package reads its bundled tracks from
(``railsusp_jax._data.tracks``; in a checkout or an editable install, the repository's
top-level ``tracks/``) unless ``--out DIR`` names another::

    python -m railsusp_jax.studies._standins             # calibrate, write section1..3.csv and stress.csv (~2 min)
    python -m railsusp_jax.studies._standins --stress    # only stress.csv (twice section 3's RMS)
    python -m railsusp_jax.studies._standins --check     # regenerate from the recorded arguments, compare bytes

The module is not re-exported by ``railsusp_jax.studies``: import it by its full path.
"""

from __future__ import annotations

import argparse
import importlib.resources
import sys
import tempfile
from pathlib import Path

import jax

from ..track import BUNDLED, EXTRA_BUNDLED, Track, load_track, synthesis_kwargs_from_provenance, synthesize_track, write_track
from ._calibration import PAPER_TARGETS, Calibration, calibrate_stand_in, stress_track

#: the package that ships the bundled track CSVs (pyproject.toml maps the repository's tracks/ to it)
TRACKS_PACKAGE = "railsusp_jax._data.tracks"


def bundled_tracks_dir() -> Path:
    """The folder the bundled track CSVs are read from (the checkout's ``tracks/`` in a checkout or
    an editable install, ``.../site-packages/railsusp_jax/_data/tracks`` in an installed wheel)."""
    return Path(str(importlib.resources.files(TRACKS_PACKAGE)))


def data_lines(path) -> list[str]:
    """The data part of a track CSV (everything after the header line)."""
    lines = Path(path).read_text().splitlines()
    return lines[lines.index("distance_m,lateral_mm") + 1:]


def regenerate(path) -> Track:
    """The track a bundled file's recorded generator arguments give (railsusp_jax.track)."""
    t = load_track(path)
    return synthesize_track(name=t.name, **synthesis_kwargs_from_provenance(t.provenance))


def _require_x64():
    if not jax.config.jax_enable_x64:
        raise RuntimeError("the bundled tracks are generated in float64: call "
                           "jax.config.update('jax_enable_x64', True) first")


def _out(out_dir) -> Path:
    out = bundled_tracks_dir() if out_dir is None else Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    return out


def calibration_summary(cal: Calibration) -> str:
    """One line: what the fit of a stand-in chose and reached, beside its targets."""
    target, a, r = cal.target, cal.achieved, cal.residuals()
    return (f"{target.name}: seed {cal.seed}, highpass {cal.highpass_m:.2f} m, tilt {cal.tilt:+.3f}; passive y_ca "
            f"{1e3 * a['passive_yca']:.2f} mm/s^2 ({100 * r['passive_yca_rel']:+.2f} %), eta(W=0) "
            f"{100 * a['eta_at_W0']:.2f} % ({r['eta_at_W0_pp']:+.2f} pp), max {a['max_mm']:.2f} mm "
            f"(target {target.max_mm:g}), A+/A- {a['A_plus']:.0f}/{a['A_minus']:.0f} J "
            f"(paper-implied {target.A_plus:.0f}/{target.A_minus:.0f})")


def write_stress_track(out_dir=None, log=None) -> Path:
    """``stress.csv`` in ``out_dir`` from the ``section3.csv`` there (the bundled one if there is none):
    twice its RMS, same spectral family, another seed (:func:`stress_track`)."""
    _require_x64()
    out = _out(out_dir)
    base = out / "section3.csv"
    t = stress_track(load_track(base) if base.is_file() else None)
    path = write_track(out / "stress.csv", t)
    if log is not None:
        i = t.info()
        log(f"stress: RMS {i['rms_mm']:.2f} mm, max {i['max_mm']:.2f} mm, {i['length_km']:g} km")
    return path


def make_bundled_tracks(out_dir=None, progress=None, log=None) -> dict[str, Path]:
    """Calibrate the stand-ins of section1..3 to the paper's targets (:data:`PAPER_TARGETS`), write
    ``NAME.csv`` into ``out_dir`` (default: :func:`bundled_tracks_dir`), then ``stress.csv`` from the new
    section 3 (about 2 minutes on a CPU).

    Arguments:
        out_dir: the folder to write into (made if missing).
        progress: called with a line per seed fitted (:func:`calibrate_stand_in`'s ``progress``).
        log: called with a line per file written (the fit's result beside its targets).

    Returns:
        The written files by track name (section1..3, stress).
    """
    _require_x64()
    out = _out(out_dir)
    written = {}
    for name, target in PAPER_TARGETS.items():
        cal = calibrate_stand_in(target, progress=progress)
        written[name] = write_track(out / f"{name}.csv", cal.track())
        if log is not None:
            log(calibration_summary(cal))
    written["stress"] = write_stress_track(out, log=log)
    return written


def check_bundled_tracks(tracks_dir=None, log=None) -> dict[str, bool]:
    """Regenerate each bundled file (section1..3, stress) in ``tracks_dir`` (default:
    :func:`bundled_tracks_dir`) from the arguments its header records; whether its data bytes are identical."""
    _require_x64()
    folder = bundled_tracks_dir() if tracks_dir is None else Path(tracks_dir)
    same = {}
    with tempfile.TemporaryDirectory() as d:
        for name in BUNDLED + EXTRA_BUNDLED:
            f = folder / f"{name}.csv"
            same[name] = data_lines(write_track(Path(d) / f.name, regenerate(f))) == data_lines(f)
            if log is not None:
                log(f"{name}: {'identical' if same[name] else 'DIFFERENT'}")
    return same


def main(argv=None) -> int:
    """The command line (``python -m railsusp_jax.studies._standins --help``); returns the exit status."""
    ap = argparse.ArgumentParser(prog="python -m railsusp_jax.studies._standins", description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="regenerate each bundled file and compare its data bytes")
    ap.add_argument("--stress", action="store_true", help="write only stress.csv")
    ap.add_argument("--out", metavar="DIR", help="the tracks folder to write (or --check); default: the one the "
                                                 f"package reads ({TRACKS_PACKAGE}, a checkout's tracks/)")
    args = ap.parse_args(argv)
    jax.config.update("jax_enable_x64", True)
    if args.stress:
        write_stress_track(args.out, log=print)
        return 0
    if args.check:
        return 0 if all(check_bundled_tracks(args.out, log=print).values()) else 1
    make_bundled_tracks(args.out, progress=lambda m: print(m, file=sys.stderr, flush=True), log=print)
    return 0


if __name__ == "__main__":
    sys.exit(main())
