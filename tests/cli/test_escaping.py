"""Text from files and the command line reaches the terminal escaped: a track's name (its file's stem), its
provenance comments and file names in messages carry no terminal control sequence to stdout or stderr
(railsusp_jax/cli/_text.py; docs/reliability.md, "The cache folder and the files written")."""

import json
import os

import pytest

from railsusp_jax.cli import main

TITLE = "\x1b]0;pwned\x07"  # an OSC sequence: retitles the terminal window
RAW = ["\x1b", "\x07", "\x9b", "\r", "\x08", "\u202e"]  # ESC, BEL, CSI (C1), CR, backspace, right-to-left override


def run(capsys, *args):
    rc = main(list(args))
    out = capsys.readouterr()
    return rc, out.out, out.err


def _no_raw(*texts):
    for text in texts:
        hits = [c for c in RAW if c in text]
        assert not hits, f"raw control characters {hits!r} in {text!r}"


def _track_file(folder, stem, source=TITLE):
    path = folder / f"{stem}.csv"
    rows = "\n".join(f"{0.25 * i:.2f},{0.5 * (-1) ** i:.3f}" for i in range(2000))
    path.write_text(f"# source: {source}\n# note: a\x9b2Jb\x08\u202ed\n# n: 3\ndistance_m,lateral_mm\n{rows}\n")
    return path


def test_track_info_text_escapes_the_name_and_provenance(capsys, tmp_path):
    path = _track_file(tmp_path, f"track{TITLE}")
    rc, out, err = run(capsys, "track", "info", str(path))
    assert rc == 0, err
    _no_raw(out, err)
    assert "name: track\\x1b]0;pwned\\x07\n" in out and "  source: \\x1b]0;pwned\\x07\n" in out
    assert "  note: a\\x9b2Jb\\x08\\u202ed\n" in out


def test_track_info_json_escapes_and_round_trips(capsys, tmp_path):
    path = _track_file(tmp_path, f"track{TITLE}")
    rc, out, err = run(capsys, "track", "info", str(path), "--json")
    assert rc == 0, err
    _no_raw(out, err)
    info = json.loads(out)
    assert info["name"] == f"track{TITLE}" and info["provenance"]["source"] == TITLE  # exact after decoding


@pytest.mark.parametrize("stem", [f"missing{TITLE}", "two\nlines", "surrogate\udcff"],
                         ids=["osc", "newline", "undecodable-byte"])
def test_a_file_name_in_an_error_is_escaped_on_one_line(capsys, tmp_path, stem):
    rc, out, err = run(capsys, "track", "info", str(tmp_path / f"{stem}.csv"))
    assert rc == 2 and out == ""
    _no_raw(err)
    assert "\udcff" not in err and err.count("\n") == 1 and err.startswith("railsusp: error: ")
    # the escapes name the characters; a message's whitespace (a newline too) is folded into one space
    assert (repr(stem)[1:-1] if "\n" not in stem else stem.replace("\n", " ")) in err


def test_a_bad_line_in_a_file_is_quoted_escaped(capsys, tmp_path):
    path = tmp_path / f"bad{TITLE}.csv"
    path.write_text(f"distance_m,lateral_mm\n0,{TITLE}\n")
    rc, _, err = run(capsys, "track", "info", str(path))
    assert rc == 2
    _no_raw(err)
    assert f"bad\\x1b]0;pwned\\x07.csv:2:" in err


@pytest.mark.parametrize("stem", [f"synth{TITLE}\x1b[2J", "synth\udcff"], ids=["osc-csi", "undecodable-byte"])
def test_an_out_path_with_control_characters_is_escaped(capsys, tmp_path, stem):
    out_path = tmp_path / f"{stem}.csv"
    rc, out, err = run(capsys, "track", "synth", "--length", "200", "--out", str(out_path))
    assert rc == 0, err
    _no_raw(out, err)
    assert out_path.exists() and f"wrote {tmp_path}/{repr(stem)[1:-1]}.csv:" in out


def test_a_cache_folder_name_with_control_characters_is_escaped(capsys, tmp_path, monkeypatch):
    d = tmp_path / f"cache{TITLE}"
    d.mkdir()
    os.chmod(d, 0o777)
    monkeypatch.setenv("RAILSUSP_CACHE_DIR", str(d))
    rc, out, err = run(capsys, "track", "info", "section1")
    assert rc == 2
    _no_raw(err)
    assert "cache\\x1b]0;pwned\\x07" in err


@pytest.mark.parametrize("text,want,lines", [
    ("unicode é ü 漢字, a back\\slash\tand a tab\n", "unicode é ü 漢字, a back\\slash\tand a tab\n", True),
    ("a\nb\r", "a\\nb\\r", False), ("a\nb", "a\nb", True), ("\x00\x1f\x7f\x80\x9f", "\\x00\\x1f\\x7f\\x80\\x9f", True),
    ("\u202ertl\u2066x\u2069\u200e\u061c", "\\u202ertl\\u2066x\\u2069\\u200e\\u061c", True),
    ("\udcff", "\\udcff", True),
], ids=["plain", "newline-escaped", "newline-kept", "c0-del-c1", "bidi", "surrogate"])
def test_for_terminal(text, want, lines):
    from railsusp_jax.cli._text import for_terminal  # here, not above: the tests above run at older commits too
    assert for_terminal(text, lines=lines) == want
