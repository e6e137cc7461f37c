"""A library warning reaches the CLI's user as one escaped line (``railsusp: warning: ...``), not as
Python's two-line ``file:line: Category: text`` plus a source line."""

import os
import shutil
import subprocess
import sys

from railsusp_jax.cli import main
from railsusp_jax.studies._standins import bundled_tracks_dir


def test_a_shadowing_track_file_warns_in_one_line(tmp_path):
    """The console script's way (python -m railsusp_jax.cli); an in-process main() leaves warnings to the caller."""
    d = tmp_path / "my\x1btracks"
    d.mkdir()
    shutil.copy(bundled_tracks_dir() / "section3.csv", d / "section3.csv")
    env = dict(os.environ, RAILSUSP_TRACK_DIR=str(d), RAILSUSP_CACHE_DIR="off")
    r = subprocess.run([sys.executable, "-m", "railsusp_jax.cli", "track", "info", "section3", "--json"], env=env,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    err = r.stderr.splitlines()
    warn = [ln for ln in err if "warning" in ln.lower()]
    assert len(warn) == 1 and warn[0].startswith("railsusp: warning: "), err
    assert "section3" in warn[0] and "\x1b" not in warn[0] and "\\x1b" in warn[0]
    assert not any("TrackShadowWarning" in ln or ".py:" in ln for ln in err), err


def test_in_process_main_leaves_warnings_to_the_caller(tmp_path, monkeypatch):
    import pytest
    d = tmp_path / "tracks"
    d.mkdir()
    shutil.copy(bundled_tracks_dir() / "section3.csv", d / "section3.csv")
    monkeypatch.setenv("RAILSUSP_TRACK_DIR", str(d))
    with pytest.warns(UserWarning, match="section3"):
        assert main(["track", "info", "section3", "--json"]) == 0


def test_main_takes_paths_and_numbers_as_arguments(tmp_path, capsys):
    """main([...]) in a notebook: a pathlib.Path or a number is an argument, not an internal error."""
    from railsusp_jax.track import synthesize_track, write_track
    f = write_track(tmp_path / "t.csv", synthesize_track(length_m=300.0, rms_mm=1.0, seed=1, name="t"))
    assert main(["track", "info", f, "--json"]) == 0
    assert '"length_km"' in capsys.readouterr().out
    assert main(["track", "synth", "--length", 300, "--out", tmp_path / "s.csv"]) == 0
