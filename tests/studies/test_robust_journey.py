"""Robust journeys (#28 item 4): the journeys are reproducible realisations of each segment's class at the speed
levels, and (slow tier) the robust designs meet their share on fresh journeys, through the command line."""

import json

import numpy as np
import pytest

from railsusp_jax.cli import main
from railsusp_jax.studies._robust_journey import journey_realisations, segment_classes, speed_factors
from railsusp_jax.track import Route, Segment, load_route


@pytest.fixture(scope="module")
def branch_line():
    return load_route("branch_line")


def test_journeys_are_seeded_realisations_at_the_speed_levels(branch_line):
    route = branch_line
    classes = segment_classes(route)
    train = journey_realisations(route, range(6), training=True, classes=classes)
    again = journey_realisations(route, range(6), training=True, classes=classes)
    assert [f for _, f, _ in train] == [0.9, 1.0, 1.1, 0.9, 1.0, 1.1]  # the levels in turn
    np.testing.assert_allclose(speed_factors(0.1, 3), [0.9, 1.0, 1.1], rtol=1e-15)
    for (s, f, r), (_, _, r2), j in zip(train, again, range(6)):
        assert s == j
        for seg, base, seg2 in zip(r.segments, route.segments, r2.segments):
            assert seg.speed == pytest.approx(base.speed * f, rel=1e-15) and seg.dwell_s == base.dwell_s
            assert seg.track.name == base.track.name and seg.track.n_samples == base.track.n_samples
            np.testing.assert_array_equal(np.asarray(seg.track.lateral), np.asarray(seg2.track.lateral))
    # every segment's realisations carry its class's RMS (3-70 m band), and differ from journey to journey
    for i, c in enumerate(classes):
        rms = [1e3 * np.sqrt(np.mean(np.asarray(r.segments[i].track.lateral)[400:] ** 2)) for _, _, r in train]
        assert np.mean(rms) == pytest.approx(c.rms_mm, rel=0.25)
        assert np.std(rms) > 0
    fresh = journey_realisations(route, range(10_000, 10_030), classes=classes)
    levels = [f for _, f, _ in fresh]
    assert set(levels) == {0.9, 1.0, 1.1}  # drawn from the seeds
    assert levels == [f for _, f, _ in journey_realisations(route, range(10_000, 10_030), classes=classes)]


def test_speed_scatter_out_of_range_is_refused(branch_line):
    with pytest.raises(ValueError, match=r"speed scatter: 0 <= scatter < 0.5"):
        speed_factors(0.6, 3)
    fast = Route(tuple(Segment(s.track, 80.0, s.dwell_s) for s in branch_line.segments), branch_line.store)
    with pytest.raises(ValueError, match=r"segment 1 at 80 m/s x 1.3 = 104 m/s leaves 1..100 m/s"):
        journey_realisations(fast, range(3), scatter=0.3, levels=3, training=True)


@pytest.mark.parametrize("args, needle", [
    (["--robust", "0.9"], "--robust: with --route only"),
    (["--route", "branch_line", "--robust", "0.99,0.9"], "--robust: increasing shares in 0.5..0.999"),
    (["--route", "branch_line", "--robust", "0.9", "--journeys", "12"], "--journeys: at least 20 training journeys"),
    (["--route", "branch_line", "--robust", "0.9", "--speed-levels", "12"], "--speed-levels: 1..9"),
    (["--route", "branch_line", "--fresh", "10"], "--fresh: with --route ROUTE --robust Q1,Q2,... only"),
])
def test_robust_options_one_line_errors(args, needle, capsys):
    assert main(["optimize", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err


@pytest.mark.slow
def test_robust_designs_meet_their_share_on_fresh_journeys(tmp_path, capsys):
    """`optimize --route branch_line --robust 0.9 --journeys 24 --fresh 64`: every design held to the bound is
    self-powered on at least the count of fresh journeys that does not reject Q = 0.9 at 1 %, is feasible on its
    training journeys (the bound <= 0 there), and the nested design spaces order the training ride (the schedule
    contains the single design, which contains K_o's family)."""
    out = tmp_path / "robust"
    assert main(["optimize", "--route", "branch_line", "--robust", "0.9", "--journeys", "24", "--fresh", "64",
                 "--mu", "0.1", "--lateral-acceleration", "0", "--quiet", "--json", "--out", str(out)]) == 0
    d = json.loads(capsys.readouterr().out)
    assert json.loads((out / "robust_journeys.json").read_text()) == d
    (row,) = d["curve"]
    train = {k: v["training"]["mean_yca_mm_s2"] for k, v in row["designs"].items()}
    for key, v in row["designs"].items():
        assert v["max_violation"] <= 1e-6, (key, v["message"])
        f = v["fresh"]
        assert f["journeys"] == 64 and f["meets_target"] and f["self_powered"] >= f["count_needed_at_1pct"], (key, f)
        assert v["training"]["journeys"] == 24 and v["training"]["tolerance_factor"] > 1.2816
    assert train["scheduled"] <= train["single"] * (1 + 1e-6) and train["single"] <= train["family"] * (1 + 1e-6)
    assert row["family_at_fresh_count"]["self_powered"] >= row["designs"]["scheduled"]["fresh"]["self_powered"]
