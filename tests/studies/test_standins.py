"""The stand-in generator (railsusp_jax.studies._standins, ``python -m railsusp_jax.studies._standins``):
each bundled track regenerates bit for bit from the generator arguments recorded in its header. The bundled files are read from the installed
package (importlib.resources), so these tests run from any directory."""

import importlib.resources

import pytest

from railsusp_jax.studies._standins import TRACKS_PACKAGE, bundled_tracks_dir, data_lines, main, regenerate
from railsusp_jax.track import BUNDLED, EXTRA_BUNDLED, bundled_track, write_track


@pytest.mark.parametrize("name", BUNDLED + EXTRA_BUNDLED)
def test_bundled_track_regenerates_bit_for_bit(name, tmp_path):
    with importlib.resources.as_file(importlib.resources.files(TRACKS_PACKAGE).joinpath(f"{name}.csv")) as f:
        written = write_track(tmp_path / f.name, regenerate(f))
        assert data_lines(written) == data_lines(f)
    prov = dict(bundled_track(name).provenance)
    assert prov["synthetic"].startswith("yes") and ("calibration" in prov or "stress" in prov)


def test_command_line_writes_the_bundled_stress_track(tmp_path, capsys):
    assert main(["--stress", "--out", str(tmp_path)]) == 0
    assert data_lines(tmp_path / "stress.csv") == data_lines(bundled_tracks_dir() / "stress.csv")
    assert "stress: RMS" in capsys.readouterr().out
