"""Labels that say what the data is (#27): outputs that use only a user's files never call them synthetic or
a stand-in, and optimize validates on the bundled stand-ins only when asked."""

import json

import numpy as np
import pytest

import railsusp_jax as rs

from .._helpers import cli_json


@pytest.fixture(scope="module")
def user_file(tmp_path_factory):
    """A measured-looking file: distance_m,lateral_mm without any provenance lines."""
    t = rs.bundled_track("section1").crop(0.0, 300.0)
    f = tmp_path_factory.mktemp("user") / "my_line.csv"
    f.write_text("distance_m,lateral_mm\n" + "".join(
        f"{s:.4f},{y * 1e3:.6f}\n" for s, y in zip(np.asarray(t.distance) - float(t.distance[0]), np.asarray(t.lateral))))
    return f


def _no_synthetic_words(d: dict) -> None:
    text = json.dumps({k: v for k, v in d.items() if k != "inputs"}).lower()  # the echo repeats the options
    assert "stand-in" not in text and "synthetic stand" not in text
    assert '"synthetic": true' not in text


@pytest.mark.parametrize("cmd", [["simulate", "--track"], ["track", "info"], ["spectral", "--controller", "passive",
                                                                               "--psd"]])
def test_user_file_is_not_called_synthetic(capsys, user_file, cmd):
    d = cli_json(capsys, *cmd, user_file)
    _no_synthetic_words(d)


def test_optimize_on_a_user_file_validates_only_when_asked(capsys, tmp_path, user_file):
    args = ["optimize", "--tracks", user_file, "--vary", "rho4", "--maxiter", "6", "--lateral-acceleration", "0",
            "--quiet"]
    d = cli_json(capsys, *args, "--out", tmp_path / "o")
    assert "robustness" not in d and "note" not in d and d["per_track"]["my_line"]["synthetic"] is False
    _no_synthetic_words(d)
    _no_synthetic_words(json.loads((tmp_path / "o" / "optimize.json").read_text()))
    # asked (--validate section2): the stand-in is validated on; bundled --tracks keep the other bundled ones
    from argparse import Namespace

    from railsusp_jax.cli._optimize import _validation

    mine = rs.load_track(user_file)
    assert [t.name for t in _validation(Namespace(validate="section2"), [mine])] == ["section2"]
    assert [t.name for t in _validation(Namespace(validate=None), [rs.bundled_track("section1")])] == ["section2",
                                                                                                       "section3"]


def test_spectral_file_psd_keeps_the_files_own_level(capsys, user_file):
    """`spectral --psd FILE` rescaled the file to the default 1.0 mm at 32e2feb; now its own level unless --rms."""
    own = cli_json(capsys, "spectral", "--psd", user_file, "--controller", "passive")
    given = cli_json(capsys, "spectral", "--psd", user_file, "--controller", "passive", "--rms", "1")
    rms_file = cli_json(capsys, "track", "info", user_file)["rms_mm"]
    assert own["rms_from"] == "file" and given["rms_from"] == "--rms" and given["rms_mm"] == 1.0
    assert abs(own["rms_mm"] / rms_file - 1) < 0.15  # Welch's in-band level of a 300 m file
    # the ride scales with the level (linear system): the two runs differ by the ratio of the RMS
    assert own["ride"]["yca"] / given["ride"]["yca"] == pytest.approx(own["rms_mm"] / 1.0, rel=1e-9)
