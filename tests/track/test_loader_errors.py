"""Track files a new user or a hostile one gives: each is loaded right or refused in one message naming the
file and line. Encodings (a UTF-8 byte-order mark is accepted, Excel's 'CSV UTF-8'; Latin-1, UTF-16 and
binary files are refused naming the line), what is not a regular file (a folder, /dev/zero, a pipe: refused
without reading), overlong lines, separators, and a folder of $RAILSUSP_TRACK_DIR shadowing a bundled track."""

import os
import warnings

import numpy as np
import pytest

from railsusp_jax.track import TrackError, bundled_track, load_track, resolve_track, write_track

GOOD = "distance_m,lateral_mm\n0,1\n0.25,-2\n0.5,0.5\n"


def _file(tmp_path, data, name="t.csv"):
    f = tmp_path / name
    f.write_bytes(data if isinstance(data, bytes) else data.encode("utf-8"))
    return f


def _refused(f, needle, line=None):
    with pytest.raises(TrackError) as e:
        load_track(f)
    msg = str(e.value)
    assert needle in msg and msg.startswith(f"{f}:" if line is None else f"{f}:{line}: "), msg
    assert "\n" not in msg
    return msg


def test_a_utf8_byte_order_mark_is_skipped(tmp_path):
    plain = load_track(_file(tmp_path, GOOD, "plain.csv"))
    bom = load_track(_file(tmp_path, "\ufeff# source: excel\n" + GOOD, "bom.csv"))
    np.testing.assert_array_equal(np.asarray(bom.lateral), np.asarray(plain.lateral))
    assert dict(bom.provenance)["source"] == "excel"


def test_latin1_text_is_refused_naming_the_line_and_the_encoding(tmp_path):
    f = _file(tmp_path, ("# Gleis \u00b6 3, Stra\u00dfe\n" + GOOD).encode("latin-1"))
    msg = _refused(f, "byte 0xb6", line=1)
    assert "not UTF-8" in msg and "UTF-8 text CSV" in msg


def test_a_bad_byte_further_down_names_its_line(tmp_path):
    f = _file(tmp_path, GOOD.encode() + b"0.75,1\xe9\n")
    _refused(f, "byte 0xe9 (column 7) is not UTF-8", line=5)


@pytest.mark.parametrize("data,needle,line", [
    (GOOD.encode("utf-16"), "UTF-16 text", 1),
    (GOOD.encode("utf-16-le"), "NUL byte", 1),
    (b"\x1f\x8b\x08\x00\x00\x00\x00\x00\x00\x03" + bytes(range(256)), "NUL byte", 1),
    ("distance_m,lateral_mm\n0," + "1" * 10000 + "\n", "line longer than 4096 characters", 2),
    ("distance_m;lateral_mm\n0;1\n0.25;2\n", "semicolons", 1),
    ("distance_m,lateral_mm\n0,0\n0,25,1,5\n", "decimal commas", 3),
    ("distance_m\tlateral_mm\n0\t1\n", "tabs", 1),
    ("distance_m,lateral_mm\n0,1\n0,2\n", "non-increasing distance", 3),
    ("distance_m,lateral_mm\n0.5,1\n0.25,2\n", "non-increasing distance", 3),
    ("distance_m,lateral_mm\n0,1\n", "fewer than 2 samples", None),
    ("", "missing header", 1),
    ("distance_m,lateral_mm\n", "fewer than 2 samples (0)", None),
    ("distance_m,lateral_mm\n0,1\n0.25,NaN\n", "NaN or infinite", 3),
    ("distance_m,lateral_mm\n0,1\n0.25,1e400\n", "NaN or infinite", 3),
    ("distance_m,lateral_mm\n0,1,7\n", "expected 2 comma-separated values, got 3", 2),
    ("distance_mm,lateral_m\n0,1\n", "missing header", 1),
    ("distance_m,lateral_mm\n0,1\n0.25,1_0\n", "non-numeric", 3),
    ("distance_m,lateral_mm\n0,1\n0.25,\u22121\n", "non-numeric", 3),
    ("distance_m,lateral_mm\n0,1\n1e300,2\n", "sample spacing 1e+300 m is above 5 m", 3),
    ("distance_m,lateral_mm\n0,1\n0.25,1e200\n0.5,1\n", "at line 3", None),
    ("".join(f"# k{i}: v\n" for i in range(1001)) + GOOD, "more than 1000", 1001),
])
def test_hostile_files_are_refused_in_one_line_naming_file_and_line(tmp_path, data, needle, line):
    _refused(_file(tmp_path, data), needle, line)


@pytest.mark.parametrize("text", [
    GOOD.replace("\n", "\r\n"),  # Windows line ends
    GOOD.replace("\n", "\r"),  # old Mac line ends
    "  distance_m , LATERAL_MM \n\n 0 , 1 \n0.25,-2\n\n0.5,0.5\n\n",  # spaces, blank lines, header case
    "# a: b\n" + GOOD + "# trailing comment\n",
])
def test_harmless_variations_load_the_same_track(tmp_path, text):
    t = load_track(_file(tmp_path, text))
    np.testing.assert_allclose(np.asarray(t.lateral), [1e-3, -2e-3, 0.5e-3])
    assert t.spacing == 0.25


def test_a_directory_is_refused(tmp_path):
    msg = _refused(tmp_path, "is a directory")
    assert msg == f"{tmp_path}: is a directory, not a track file (give a CSV file)"


@pytest.mark.skipif(not os.path.exists("/dev/zero"), reason="no /dev/zero")
def test_dev_zero_is_refused_without_reading(tmp_path):
    _refused("/dev/zero", "not a regular file")
    link = tmp_path / "zero.csv"
    link.symlink_to("/dev/zero")
    _refused(link, "not a regular file")


@pytest.mark.skipif(not hasattr(os, "mkfifo"), reason="no named pipes")
def test_a_named_pipe_is_refused_without_opening_it(tmp_path):
    fifo = tmp_path / "pipe.csv"
    os.mkfifo(fifo)  # opening it for reading would block until a writer comes
    _refused(fifo, "not a regular file")


def test_a_missing_file_is_named(tmp_path):
    _refused(tmp_path / "nosuch.csv", "cannot read track file: No such file")


def test_loading_a_file_beyond_the_memory_limit_is_refused_before_it_is_read(tmp_path, monkeypatch):
    f = _file(tmp_path, "distance_m,lateral_mm\n" + "".join(f"{0.25 * k},1\n" for k in range(20000)))
    monkeypatch.setenv("RAILSUSP_MAX_MEMORY", "0.0002")  # GB: 200 kB, the 20,000 samples need about 1.3 MB
    with pytest.raises(ValueError, match=r"loading about [\d.]+e\+04 samples would need about [\d.]+ MB of memory, "
                                         r"more than the 0\.2 MB limit \(\$RAILSUSP_MAX_MEMORY\)"):
        load_track(f)
    monkeypatch.setenv("RAILSUSP_MAX_MEMORY", "1")
    assert load_track(f).n_samples == 20000


def test_a_file_of_track_dir_shadowing_a_bundled_track_warns_and_names_the_file(tmp_path, monkeypatch):
    from railsusp_jax.track._bundled import TrackShadowWarning

    local = write_track(tmp_path / "section1.csv", bundled_track("section1").crop(0.0, 400.0))
    monkeypatch.setenv("RAILSUSP_TRACK_DIR", str(tmp_path))
    with pytest.warns(TrackShadowWarning, match=f"{local}: track 'section1' is read from this file"):
        t = resolve_track("section1")
    assert t.length == 400.0 and t.source == os.path.abspath(local) and not t.bundled
    monkeypatch.delenv("RAILSUSP_TRACK_DIR")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert resolve_track("section1").bundled
