"""The plausibility rules of track data (railsusp_jax.track._plausibility): sample spacing 1 cm .. 5 m,
lateral RMS 1 micrometre .. 50 mm, no value beyond 500 mm. One implementation for the loader, the
synthesis and the ensembles' track classes; each refusal names the file and line (or the parameter),
the value found, the allowed range and the likely unit mix-up. Every bundled track passes."""

import os

import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.track import BUNDLED, EXTRA_BUNDLED, TrackError, bundled_track, load_track, write_track


def _csv(tmp_path, distance, lateral_mm, name="t.csv"):
    f = tmp_path / name
    rows = "".join(f"{float(s)!r},{float(y)!r}\n" for s, y in zip(distance, lateral_mm))
    f.write_text("distance_m,lateral_mm\n" + rows)
    return f


def _wave(n=2001, rms=1.0):
    k = np.arange(n)
    return rms * np.sqrt(2) * np.sin(2 * np.pi * k / 97.0)


@pytest.mark.parametrize("scale,needles", [
    (1000.0, ["above 50 mm", "1000x too large", "micrometres", "lateral_mm column must hold millimetres"]),
    (1e-3, ["below 0.001 mm", "1000x too small", "metres where millimetres"]),
    (1e6, ["above 50 mm", "far too large"]),
    (0.0, ["every value is zero"]),
])
def test_lateral_rms_out_of_range_is_refused_with_the_likely_cause(tmp_path, scale, needles):
    d = 0.25 * np.arange(2001)
    f = _csv(tmp_path, d, scale * _wave())
    with pytest.raises(TrackError) as e:
        load_track(f)
    msg = str(e.value)
    assert msg.startswith(f"{f}:") and "allowed 0.001 .. 50 mm" in msg
    for needle in needles:
        assert needle in msg, msg


@pytest.mark.parametrize("spacing,needles", [
    (250.0, ["above 5 m", "millimetres", "distance_m column must hold metres"]),
    (25.0, ["above 5 m", "centimetres"]),
    (0.00025, ["below 0.01 m", "kilometres"]),
    (1e300, ["above 5 m", "no track is sampled that coarsely"]),
])
def test_spacing_out_of_range_is_refused_naming_the_line(tmp_path, spacing, needles):
    f = _csv(tmp_path, spacing * np.arange(50), _wave(50))
    with pytest.raises(TrackError) as e:
        load_track(f)
    msg = str(e.value)
    assert msg.startswith(f"{f}:3: sample spacing") and "allowed 0.01 .. 5 m" in msg, msg  # line 3: the first step
    for needle in needles:
        assert needle in msg, msg


def test_one_huge_value_is_refused_naming_its_line(tmp_path):
    y = _wave(400)
    y[123] = 1e200  # mm: the RMS overflowed to inf before (exit 3 "non-finite values")
    f = _csv(tmp_path, 0.25 * np.arange(400), y)
    with pytest.raises(TrackError, match=r"lateral RMS .* above 50 mm .*largest \|value\| 1e\+200 mm at line 125"):
        load_track(f)


def test_a_single_spike_beyond_half_a_metre_is_refused_naming_its_line(tmp_path):
    y = _wave(4000)
    y[1000] = 800.0  # RMS stays plausible (13 mm), the spike does not
    f = _csv(tmp_path, 0.25 * np.arange(4000), y)
    with pytest.raises(TrackError, match=f"{f}:1002: lateral value 800 mm is beyond"):
        load_track(f)


def test_values_at_the_limits_are_accepted(tmp_path):
    for spacing, rms in ((0.01, 49.0), (5.0, 0.0011)):
        t = load_track(_csv(tmp_path, spacing * np.arange(2001), _wave(rms=rms)))
        assert t.spacing == pytest.approx(spacing) and t.info()["rms_mm"] == pytest.approx(rms, rel=1e-2)


@pytest.mark.parametrize("name", BUNDLED + EXTRA_BUNDLED)
def test_every_bundled_track_passes_the_rules_and_records_its_source(name):
    t = bundled_track(name)
    assert 0.01 <= t.spacing <= 5 and 1e-3 <= t.info()["rms_mm"] <= 50
    assert t.source == f"bundled:{name}" and t.bundled


def test_a_written_track_records_the_file_it_is_loaded_from_not_the_old_source(tmp_path):
    t = bundled_track("section3").crop(0.0, 200.0)
    f = write_track(tmp_path / "crop.csv", t)
    assert "loaded_from" not in f.read_text()  # where a track came from is not written into a file
    again = load_track(f)
    assert again.source == os.path.abspath(f) and not again.bundled and again.synthetic


@pytest.mark.parametrize("kw,param,needle", [
    (dict(spacing_m=250.0, band_m=(600.0, 8000.0), length_m=1e6), "spacing_m", "millimetres"),
    (dict(spacing_m=0.001, band_m=(3.0, 80.0), length_m=100.0), "spacing_m", "below 0.01 m"),
    (dict(rms_mm=1000.0), "rms_mm", "1000x too large"),
    (dict(rms_mm=1e-4), "rms_mm", "below 0.001 mm"),
    (dict(seed=-1), "seed", "integer >= 0"),
    (dict(seed=1.5), "seed", "integer >= 0"),
    (dict(envelope=[(0.0, 100.0, -1.0)]), "envelope", "level"),
    (dict(envelope=[(0.0, 100.0, 0.0)]), "envelope", "level"),
    (dict(envelope=[(0.0, 60.0, 1.0), (50.0, 100.0, 2.0)]), "envelope", "overlap"),
    (dict(envelope=[(0.0, 150.0, 1.0)]), "envelope", "length 100 m"),
    (dict(envelope=[(-10.0, 50.0, 1.0)]), "envelope", "0 <= start < end"),
    (dict(envelope=[(0.0, float("nan"), 1.0)]), "envelope", "finite"),
    (dict(length_m=float("inf")), "length_m", "must be finite"),
    (dict(fade_in_m=float("nan")), "fade_in_m", ">= 0"),
])
def test_synthesis_refuses_implausible_arguments_naming_the_parameter(kw, param, needle):
    with pytest.raises(ValueError) as e:
        rs.synthesize_track(**{"length_m": 100.0, **kw})
    assert str(e.value).startswith(f"{param}:") and needle in str(e.value), str(e.value)


def test_synthesis_accepts_an_ordered_envelope():
    t = rs.synthesize_track(length_m=2000.0, envelope=[(0.0, 1000.0, 1.0), (1000.0, 2000.0, 3.0)], seed=2)
    y = np.asarray(t.lateral)
    rms = lambda a, b: np.sqrt(np.mean(y[int(a / 0.25):int(b / 0.25)] ** 2))  # noqa: E731
    assert 2 < rms(1100, 1900) / rms(100, 900) < 4.5  # the second half at three times the level
