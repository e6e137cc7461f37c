"""The bundled stand-ins: each regenerates bit for bit from the generator arguments recorded in
its header, and the legacy (uncalibrated) generator is still available."""

import numpy as np
import pytest

from railsusp_jax.track import BUNDLED, EXTRA_BUNDLED, bundled_track, synthesis_kwargs_from_provenance, synthesize_track, write_track
from tracks.make_bundled import data_lines, regenerate

from pathlib import Path

TRACKS = Path(__file__).resolve().parents[2] / "tracks"


@pytest.mark.parametrize("name", BUNDLED + EXTRA_BUNDLED)
def test_bundled_track_regenerates_bit_for_bit(name, tmp_path):
    f = TRACKS / f"{name}.csv"
    written = write_track(tmp_path / f.name, regenerate(f))
    assert data_lines(written) == data_lines(f)
    prov = dict(bundled_track(name).provenance)
    assert prov["synthetic"].startswith("yes") and ("calibration" in prov or "stress" in prov)


def test_provenance_round_trip_and_a_changed_seed_differs():
    t = bundled_track("section1")
    kw = synthesis_kwargs_from_provenance(t.provenance)
    again = synthesize_track(name="x", **kw)
    other = synthesize_track(name="x", **dict(kw, seed=kw["seed"] + 1))
    np.testing.assert_allclose(np.asarray(again.lateral), np.asarray(t.lateral), atol=5.1e-10)  # CSV: 1 nm
    assert np.max(np.abs(np.asarray(other.lateral) - np.asarray(t.lateral))) > 1e-4


def test_legacy_generator_is_the_plain_band_limited_spectrum():
    from railsusp_jax.studies import legacy_stand_in

    t = legacy_stand_in("section1")
    prov = dict(t.provenance)
    assert prov["highpass_m"] == "none" and prov["tilt"] == "0.0" and prov["band_m"] == "3.0:70.0"
    y = np.asarray(t.lateral)
    assert abs(np.sqrt(np.mean(y**2)) - 1e-3) < 1e-15


def test_provenance_from_another_generator_is_refused():
    with pytest.raises(ValueError, match="synthesize_track"):
        synthesis_kwargs_from_provenance({"generator": "measured"})
