"""Track data at the command line: implausible files refused (exit 2, one line naming the file and line,
the value, the allowed range and the likely unit mix-up), unclear errors made clear, `track synth` and
`--ensemble` arguments refused before any work, and a $RAILSUSP_TRACK_DIR file shadowing a bundled track
named in the output (not called the bundled stand-in)."""

import json
import os

import numpy as np
import pytest

import railsusp_jax as rs
from tests.cli.test_bad_inputs import one_line_error, run


def _section1_csv(tmp_path, name="t.csv", d_scale=1.0, y_scale=1.0, length=200.0, edit=None, prefix=""):
    """The first ``length`` m of section1 as a CSV, distances and lateral values (mm) scaled."""
    t = rs.bundled_track("section1").crop(0.0, length)
    d, y = np.asarray(t.distance) * d_scale, np.asarray(t.lateral) * 1e3 * y_scale
    rows = [f"{float(a)!r},{float(b)!r}" for a, b in zip(d, y)]
    if edit:
        edit(rows)
    f = tmp_path / name
    f.write_bytes((prefix + "distance_m,lateral_mm\n" + "\n".join(rows) + "\n").encode("utf-8"))
    return f


@pytest.fixture
def no_synthesis(monkeypatch):
    """Synthesis fails if called: a refusal must come before any track is synthesised."""
    def fail(*a, **k):
        raise AssertionError("synthesis was called")
    import railsusp_jax.studies._ensemble as ens
    import railsusp_jax.track._synthesis as syn
    monkeypatch.setattr(syn, "base_amplitudes", fail)
    monkeypatch.setattr(ens, "synthesize_track", fail)


def test_lateral_values_1000x_too_large_are_refused(tmp_path, capsys):
    f = _section1_csv(tmp_path, y_scale=1000.0)  # micrometres in the mm column: RMS ~1000 mm
    rc, _, err = run(capsys, "simulate", "--track", str(f), "--json")
    line = one_line_error(err)
    assert rc == 2 and str(f) in line and "above 50 mm" in line and "1000x too large" in line


def test_distances_in_millimetres_are_refused_naming_the_line(tmp_path, capsys):
    f = _section1_csv(tmp_path, d_scale=1000.0)  # 0.25 m written as 250: a "200 km" track
    rc, _, err = run(capsys, "simulate", "--track", str(f), "--json")
    line = one_line_error(err)
    assert rc == 2 and f"{f}:3:" in line and "spacing 250 m" in line and "millimetres" in line


def test_a_byte_order_mark_is_accepted(tmp_path, capsys):
    f = _section1_csv(tmp_path, prefix="\ufeff")
    rc, out, err = run(capsys, "track", "info", str(f), "--json")
    assert rc == 0, err
    assert json.loads(out)["samples"] == 801


def test_a_latin1_file_is_refused_naming_file_line_and_encoding(tmp_path, capsys):
    f = tmp_path / "latin1.csv"
    f.write_bytes("# Strecke: K\u00f6ln \u00b6 2\ndistance_m,lateral_mm\n0,1\n0.25,2\n".encode("latin-1"))
    rc, _, err = run(capsys, "simulate", "--track", str(f))
    line = one_line_error(err)
    assert rc == 2 and f"{f}:1:" in line and "0xf6" in line and "UTF-8" in line


@pytest.mark.parametrize("edit,where", [
    (lambda rows: rows.__setitem__(slice(None), ["0,1", "1e300,2"]), 3),  # two samples 1e300 m apart
    (lambda rows: rows.__setitem__(100, rows[100].split(",")[0] + ",1e200"), 102),  # one value 1e200 mm
])
def test_huge_values_are_bad_input_naming_the_line_not_a_numerical_failure(tmp_path, capsys, edit, where):
    f = _section1_csv(tmp_path, edit=edit)
    rc, _, err = run(capsys, "simulate", "--track", str(f), "--json")
    line = one_line_error(err)
    assert rc == 2 and str(f) in line and (f":{where}:" in line or f"at line {where}" in line), line


@pytest.mark.parametrize("args,needle", [
    (["--envelope", "0:100:-1"], "--envelope"),
    (["--envelope", "0:100:0"], "--envelope"),
    (["--envelope", "0:300:1,200:400:2"], "overlap"),
    (["--envelope", "0:900:1"], "length"),
    (["--seed", "-1"], "--seed"),
    (["--spacing", "250", "--band", "600:8000"], "--spacing"),
    (["--rms", "1000"], "--rms"),
])
def test_track_synth_refuses_bad_arguments_naming_the_option(tmp_path, capsys, args, needle):
    out = tmp_path / "s.csv"
    rc, _, err = run(capsys, "track", "synth", "--length", "400", "--out", str(out), *args)
    line = one_line_error(err)
    assert rc == 2 and needle in line and not out.exists(), line


@pytest.mark.parametrize("length,needle", [("10", "50 m fade-in"), ("60", "need more than 70.5 m")])
def test_ensemble_too_short_is_refused_before_any_work(capsys, no_synthesis, length, needle):
    rc, _, err = run(capsys, "optimize", "--ensemble", f"german-low:realisations=4:length={length}", "--quiet")
    line = one_line_error(err)
    assert rc == 2 and "--ensemble" in line and needle in line, line


@pytest.mark.parametrize("spec,needle", [
    ("german-low:realisations=4:length=500:rms=1000", "1000x too large"),
    ("german-low:realisations=4:length=500:rms=1e-5", "below 0.001 mm"),
])
def test_ensemble_implausible_rms_is_refused(capsys, no_synthesis, spec, needle):
    rc, _, err = run(capsys, "optimize", "--ensemble", spec, "--quiet")
    line = one_line_error(err)
    assert rc == 2 and "--ensemble" in line and needle in line, line


def test_track_dir_file_shadowing_a_bundled_track_is_named_not_called_bundled(tmp_path, capsys, monkeypatch):
    folder = tmp_path / "tracks"
    folder.mkdir()
    f = rs.write_track(folder / "section1.csv", rs.bundled_track("section1").crop(0.0, 100.0))  # "synthetic: yes"
    monkeypatch.setenv("RAILSUSP_TRACK_DIR", str(folder))
    with pytest.warns(UserWarning, match="section1.csv: track 'section1' is read from this file"):
        rc, out, err = run(capsys, "simulate", "--track", "section1", "--json")
    assert rc == 0, err
    meta = json.loads(out)["track"]
    assert meta["length_km"] == pytest.approx(0.1) and meta["file"] == os.path.abspath(f) and not meta["bundled"]
    assert not meta["note"].startswith("bundled") and str(f) in meta["note"]
