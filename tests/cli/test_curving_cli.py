"""`optimize --lateral-acceleration` (#26): the curving constraint is on by default (1.0 m/s^2), reported per
track, dropped by 0, and a bad value is refused before any work."""

import pytest

import railsusp_jax as rs
from railsusp_jax.track import write_track

from .._helpers import cli_json, cli_run


@pytest.fixture(scope="module")
def track300(tmp_path_factory):
    t = rs.bundled_track("section2").crop(0.0, 300.0)
    f = tmp_path_factory.mktemp("tracks") / "s2_300.csv"
    write_track(f, t)
    return f


def _opt(capsys, track, *more):
    return cli_json(capsys, "optimize", "--tracks", track, "--vary", "rho4", "--validate", "none", "--quiet", *more)


def test_curving_constraint_is_on_by_default_and_met(capsys, track300):
    d = _opt(capsys, track300)
    name = d["tracks"][0]
    assert f"curving_stroke[{name}]" in d["constraints"]
    t = d["per_track"][name]
    assert t["curving_stroke_mm"] <= 60.0 * (1 + 1e-6)
    assert d["curving"]["lateral_acceleration_m_s2"] == 1.0 and d["curving"]["constrained"] is True
    # the design's own limit is at least the constraint's acceleration; K_o's (the paper's) is reported too
    assert t["curving_acceleration_limit_m_s2"] >= 1.0 - 1e-6
    assert "curving_acceleration_limit_m_s2" in d["paper_design"]["per_track"][name]


def test_zero_lateral_acceleration_drops_the_constraint(capsys, track300):
    d = _opt(capsys, track300, "--lateral-acceleration", "0")
    name = d["tracks"][0]
    assert not any(k.startswith("curving_stroke") for k in d["constraints"])
    assert d["curving"]["constrained"] is False and d["curving"]["quasi_static_stroke_mm"] == [0.0, 0.0]
    assert d["inputs"]["options"]["lateral_acceleration"] == 0.0


@pytest.mark.parametrize("bad,needle", [("-1", ">= 0"), ("nan", "finite"), ("abc", "number")])
def test_bad_lateral_acceleration_is_refused(capsys, track300, bad, needle):
    rc, _, err = cli_run(capsys, "optimize", "--tracks", track300, f"--lateral-acceleration={bad}", "--json")
    assert rc == 2 and "--lateral-acceleration" in err and needle in err and len(err.strip().splitlines()) == 1
