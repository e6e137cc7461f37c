"""Regenerate the bundled synthetic stand-in tracks (section1..3).

The paper's measured Paddington-Bristol data are not public. The stand-ins are seeded
Gaussian realisations of the ERRI/ORE B176 'German' low-disturbance alignment spectrum,
shaped by a Butterworth high-pass corner and a power-law tilt that are *calibrated* per
track to the paper's published responses (railsusp_jax.studies.calibrate_stand_in): the
passive ride y_ca of Table I and the eta at which W = 0 at mu = 10 % in Table II. Length and
RMS are Table I's; the seed (of 0..15) is the one whose maximum is closest to Table I's.
Section 2's last 1.5 km carry 3x the level of the rest ("smooth and rough parts"). Each
file's header records the generator's arguments, the targets and what the fit reached.

    python tracks/make_bundled.py             # calibrate and write tracks/section1..3.csv, stress.csv (~2 min)
    python tracks/make_bundled.py --stress    # only tracks/stress.csv (twice section 3's RMS)
    python tracks/make_bundled.py --check     # regenerate from the recorded arguments, compare bytes
    python tracks/make_bundled.py --legacy D  # the earlier, uncalibrated stand-ins into folder D
"""

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent



def data_lines(path) -> list[str]:
    """The data part of a track CSV (everything after the header line)."""
    lines = Path(path).read_text().splitlines()
    return lines[lines.index("distance_m,lateral_mm") + 1:]


def regenerate(path):
    """The track a bundled file's recorded generator arguments give (railsusp_jax.track)."""
    from railsusp_jax.track import load_track, synthesis_kwargs_from_provenance, synthesize_track

    t = load_track(path)
    return synthesize_track(name=t.name, **synthesis_kwargs_from_provenance(t.provenance))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="regenerate each bundled file and compare its data bytes")
    ap.add_argument("--legacy", metavar="DIR", help="write the earlier uncalibrated stand-ins into DIR")
    ap.add_argument("--stress", action="store_true", help="write only tracks/stress.csv")
    args = ap.parse_args(argv)
    import jax

    jax.config.update("jax_enable_x64", True)
    from railsusp_jax.track import write_track

    from railsusp_jax.track import BUNDLED, EXTRA_BUNDLED

    if args.legacy:
        from railsusp_jax.studies import legacy_stand_in

        out = Path(args.legacy)
        out.mkdir(parents=True, exist_ok=True)
        for name in BUNDLED:
            write_track(out / f"{name}.csv", legacy_stand_in(name))
            print(f"{out / name}.csv (legacy)")
        return 0
    if args.stress:
        write_stress()
        return 0
    if args.check:
        import tempfile

        bad = 0
        with tempfile.TemporaryDirectory() as d:
            for name in BUNDLED + EXTRA_BUNDLED:
                f = HERE / f"{name}.csv"
                same = data_lines(write_track(Path(d) / f.name, regenerate(f))) == data_lines(f)
                bad += not same
                print(f"{name}: {'identical' if same else 'DIFFERENT'}")
        return 1 if bad else 0
    from railsusp_jax.studies import PAPER_TARGETS, calibrate_stand_in

    for name, target in PAPER_TARGETS.items():
        cal = calibrate_stand_in(target, progress=lambda m: print(m, file=sys.stderr, flush=True))
        write_track(HERE / f"{name}.csv", cal.track())
        a, r = cal.achieved, cal.residuals()
        print(f"{name}: seed {cal.seed}, highpass {cal.highpass_m:.2f} m, tilt {cal.tilt:+.3f}; passive y_ca "
              f"{1e3 * a['passive_yca']:.2f} mm/s^2 ({100 * r['passive_yca_rel']:+.2f} %), eta(W=0) "
              f"{100 * a['eta_at_W0']:.2f} % ({r['eta_at_W0_pp']:+.2f} pp), max {a['max_mm']:.2f} mm "
              f"(target {target.max_mm:g}), A+/A- {a['A_plus']:.0f}/{a['A_minus']:.0f} J "
              f"(paper-implied {target.A_plus:.0f}/{target.A_minus:.0f})")
    write_stress()
    return 0


def write_stress():
    """tracks/stress.csv from the (new) section3.csv: twice its RMS, same family, another seed."""
    from railsusp_jax.studies import stress_track
    from railsusp_jax.track import load_track, write_track

    t = stress_track(load_track(HERE / "section3.csv"))
    write_track(HERE / "stress.csv", t)
    i = t.info()
    print(f"stress: RMS {i['rms_mm']:.2f} mm, max {i['max_mm']:.2f} mm, {i['length_km']:g} km")


if __name__ == "__main__":
    sys.exit(main())
