import numpy as np
import pytest
import scipy.signal

import railsusp_jax as rs
from railsusp_jax.track import TrackError, load_track, make_track, spectra, synthesize_track, write_track


def _write(tmp_path, text, name="t.csv"):
    f = tmp_path / name
    f.write_text(text)
    return f


@pytest.mark.parametrize("text,needle,line", [
    ("0,1\n1,2\n", "missing header", 1),
    ("# comment\ndistance_m,lateral_mm\n0,1\n1,abc\n", "non-numeric", 4),
    ("distance_m,lateral_mm\n0,1\n1,nan\n", "NaN", 3),
    ("distance_m,lateral_mm\n0,1\n1,2\n1,3\n", "non-increasing", 4),
    ("distance_m,lateral_mm\n0,1\n1,2\n2.5,3\n", "uneven spacing", 4),
    ("distance_m,lateral_mm\n0,1\n", "fewer than 2 samples", None),
    ("distance_m,lateral_mm\n0,1,3\n", "expected 2", 2),
])
def test_loader_rejects_bad_input(tmp_path, text, needle, line):
    f = _write(tmp_path, text)
    with pytest.raises(TrackError) as e:
        load_track(f)
    msg = str(e.value)
    assert needle in msg and str(f) in msg
    if line is not None:
        assert f"{f}:{line}:" in msg


def test_loader_accepts_comments_and_any_spacing(tmp_path):
    f = _write(tmp_path, "# source: test\ndistance_m,lateral_mm\n# mid comment\n10,1\n10.5,-2\n11.0,0.5\n")
    t = load_track(f)
    assert t.spacing == 0.5 and t.length == 1.0
    np.testing.assert_allclose(np.asarray(t.lateral), [1e-3, -2e-3, 0.5e-3])
    assert t.info()["provenance"]["source"] == "test"


def test_write_roundtrip_atomic(tmp_path):
    t = synthesize_track(length_m=100.0, rms_mm=2.0, seed=3)
    f = write_track(tmp_path / "x.csv", t)
    assert not list(tmp_path.glob(".*tmp"))
    t2 = load_track(f)
    np.testing.assert_allclose(np.asarray(t2.lateral), np.asarray(t.lateral), atol=1e-9)
    assert t2.synthetic


def test_bundled_tracks_match_table_I():
    for name, L, rms in [("section1", 2.5, 1.0), ("section2", 6.0, 1.5), ("section3", 1.0, 3.2)]:
        t = rs.bundled_track(name)
        i = t.info()
        assert abs(i["length_km"] - L) < 1e-9 and abs(i["rms_mm"] - rms) < 1e-4
        assert t.synthetic and i["provenance"]["spectrum"] == "german-low"
        assert i["provenance"]["band_m"] == "3.0:1000.0" and float(i["provenance"]["highpass_m"]) > 0


def test_synth_rms_and_psd_match_target():
    band = (3.0, 70.0)
    t = synthesize_track("german-low", length_m=40000.0, spacing_m=0.25, rms_mm=1.0, band_m=band, seed=11,
                         fade_in_m=0.0)
    y = np.asarray(t.lateral)
    assert abs(np.sqrt(np.mean(y**2)) * 1e3 - 1.0) < 1e-9
    # Welch estimate (one-sided, per cycle/m) -> per rad/m
    nper = 4096
    f, P = scipy.signal.welch(y, fs=1 / t.spacing, nperseg=nper)
    om, S_est = 2 * np.pi * f, P / (2 * np.pi)
    S = spectra.german(om, "low")
    inb = (om > 2 * np.pi / band[1] * 1.3) & (om < 2 * np.pi / band[0] / 1.1)
    # the realisation is scaled to the target RMS: compare with the target scaled the same way
    om_f = 2 * np.pi * np.fft.rfftfreq(y.size, d=t.spacing)
    sel = (om_f >= 2 * np.pi / band[1]) & (om_f <= 2 * np.pi / band[0])
    var_target = np.sum(spectra.german(om_f[sel])) * (om_f[1] - om_f[0])
    S_scaled = S * (1e-6 / var_target)
    ratio = S_est[inb] / S_scaled[inb]
    # octave-averaged log-ratio within +-15 %
    edges = np.geomspace(om[inb][0], om[inb][-1], 7)
    for lo, hi in zip(edges[:-1], edges[1:]):
        m = (om[inb] >= lo) & (om[inb] < hi)
        assert abs(np.exp(np.mean(np.log(ratio[m]))) - 1) < 0.15, (lo, hi)
    # and nothing outside the band
    out = om > 2 * np.pi / band[0] * 1.3
    assert np.max(S_est[out]) < 1e-3 * np.max(S_est[inb])


def test_spectra_reference_values():
    # German low at Omega = Omega_c: A Oc^2 / ((Oc^2 + Or^2) 2 Oc^2)
    oc, orr = 0.8246, 0.0206
    assert np.isclose(spectra.german(oc, "low"), 2.119e-7 / (2 * (oc**2 + orr**2)))
    assert np.isclose(spectra.german(1.0, "high") / spectra.german(1.0, "low"), 6.125 / 2.119)
    # FRA class 6: 0.25 * 0.0339 * Oc^2 / (Om^2 (Om^2 + Oc^2)) cm^2 -> m^2
    assert np.isclose(spectra.fra(1.0, 6), 0.25 * 0.0339 * 0.8245**2 / (1.0 * (1 + 0.8245**2)) * 1e-4)
    with pytest.raises(ValueError):
        spectra.get_psd("fra-9")


def test_resolve_unknown_bundled_name_is_a_path(tmp_path):
    from railsusp_jax.track import resolve_track
    with pytest.raises(TrackError, match="cannot read"):
        resolve_track(str(tmp_path / "nope.csv"))


def test_crop_keeps_the_samples_in_range(section1):
    t = section1.crop(100.0, 350.0)
    d = np.asarray(t.distance)
    assert t.n_samples == 1001  # (350 - 100) / 0.25 + 1, both ends included
    assert d[0] == pytest.approx(100.0) and d[-1] == pytest.approx(350.0)
    assert t.spacing == pytest.approx(section1.spacing) and t.name == section1.name
    i0 = int(round((100.0 - float(section1.distance[0])) / section1.spacing))
    np.testing.assert_array_equal(np.asarray(t.lateral), np.asarray(section1.lateral)[i0:i0 + 1001])
    assert t.info()["provenance"]["cropped_m"] == "100:350"
    # open ends: from the start / to the end of the track
    assert t.crop(end_m=200.0).n_samples == 401 and float(t.crop(start_m=300.0).distance[-1]) == pytest.approx(350.0)
    # a range between samples keeps only the samples inside it
    t2 = section1.crop(100.1, 100.9)
    np.testing.assert_allclose(np.asarray(t2.distance), [100.25, 100.5, 100.75])


def test_crop_of_a_padded_track_ignores_the_padding(section1):
    from railsusp_jax.track import pad_track
    t = make_track(section1.distance[:401], section1.lateral[:401], name="s100")
    tp = pad_track(t, 1000)
    c = tp.crop(50.0, None)
    assert c.n_samples == 201 and float(c.distance[-1]) == pytest.approx(float(t.distance[-1]))


@pytest.mark.parametrize("start,end,needle", [
    (200.0, 100.0, "start < end"),
    (100.0, 100.0, "start < end"),
    (float("nan"), 100.0, "finite"),
    (100.05, 100.2, "fewer than 2 samples"),  # between two samples: none inside
    (100.1, 100.3, "fewer than 2 samples"),  # one sample (100.25) is not a track
    (5000.0, 6000.0, "fewer than 2 samples"),  # beyond the track's end
])
def test_crop_rejects_an_empty_range(section1, start, end, needle):
    with pytest.raises(ValueError, match=needle):
        section1.crop(start, end)
