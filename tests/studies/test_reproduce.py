import json

import pytest

from railsusp_jax.cli import main


@pytest.mark.slow
def test_reproduce_quick(tmp_path, capsys):
    # the paper's experiments; "optimised" (issue #5) is covered by tests/design/test_optimize.py and tests/studies/test_codesign.py
    rc = main(["reproduce", "--quick", "--out", str(tmp_path), "--only", "tracks", "table1", "table2", "fig3", "fig4",
               "fig6", "fig7", "section6", "comfort_spectral", "predictions"])
    assert rc == 0
    report = (tmp_path / "report.md").read_text()
    for needle in ("Table I", "Table II", "Fig 3", "Fig 4", "Fig 6", "Fig 7", "Table III", "Table IV", "Fig 8", "Sperling",
                   "synthetic stand-ins", "paper", "Predictions", "calibrated", "paper-implied"):
        assert needle in report
    for f in ("table1/table1.csv", "table2/table2.csv", "fig3/fig3.png", "fig4/fig4.png", "fig6/fig6.png",
              "fig7/fig7.png", "section6/fig8.png", "section6/fig9.png", "section6/table3.csv",
              "comfort_spectral/psd_yc.png", "comfort_spectral/comfort.csv", "summary.json", "tracks/tracks.png",
              "tracks/calibration.csv", "predictions/predictions.csv"):
        assert (tmp_path / f).stat().st_size > 0
    s = json.loads((tmp_path / "summary.json").read_text())
    # the predictions table has every item it needs and says which differ by more than 10 %
    assert s["predictions"]["missing"] == [] and s["predictions"]["items"] >= 15
    # the calibrated stand-ins: eta at W = 0 within 1 point of Table II, ordering as in the paper
    e = s["tracks"]["eta_at_W0"]
    assert abs(e["section1"] - 0.286) < 0.01 and e["section1"] < e["section2"] < e["section3"]
    # Table I ratio within 10 % of the paper's on every track
    paper = {"section1": 27.8 / 64.0, "section2": 44.3 / 99.2, "section3": 90.1 / 199.0}
    for k, v in s["table1"]["yca_ratio"].items():
        assert abs(v / paper[k] - 1) < 0.1
    # Fig 4: the eta limit at mu = 0 near the paper's 35 %
    assert 0.30 < s["fig4"]["eta_at_W0_mu0"] < 0.42
    assert not list(tmp_path.rglob(".*.tmp"))
    # Fig 6: c_eq threshold near the paper's 7.65e4; Fig 7: equivalent eta in the paper's range
    assert 6.0e4 < s["fig6"]["c_eq_at_W0"]["section1"] < 9.0e4
    for v in s["fig7"]["eta_equivalent"].values():
        assert 0.15 < v < 0.40
    # Section VI (quick: ideal actuator, section1): the guarded law holds the store within 5 J of E_th (the
    # paper's law alone rises 5.6 J above it on the calibrated section1; reported beside it)
    assert s["section6"]["guarded"]["section1"]["max_rise_J"] <= 5.0
    assert s["section6"]["guarded"]["section1"]["ride_between_B_and_C"]
    assert "max_rise_A_J" in s["section6"]


@pytest.mark.slow
def test_reproduce_journey_quick(tmp_path):
    """The journey section (#28) in quick mode: the four designs checked in simulation, the guarded store inside its
    window, the figure written."""
    rc = main(["reproduce", "--quick", "--out", str(tmp_path), "--only", "journey"])
    assert rc == 0
    report = (tmp_path / "report.md").read_text()
    for needle in ("K_o at every speed", "best single design", "speed-scheduled design", "synthetic", "guarded"):
        assert needle in report
    assert (tmp_path / "journey/journey_storage.png").stat().st_size > 0
    assert (tmp_path / "journey/design/schedule.toml").stat().st_size > 0
    s = json.loads((tmp_path / "summary.json").read_text())["journey"]
    assert s["guarded_inside_window"]
    d = json.loads((tmp_path / "journey/journey.json").read_text())["design"]["designs"]
    assert all(d[k]["simulated"]["agrees"] for k in d) and d["scheduled"]["feasible"]


@pytest.mark.slow
def test_reproduce_robust_journeys_quick(tmp_path):
    """The robust-journeys section (#28 item 4) in quick mode (20 training, 16 fresh journeys, Q 0.9): its table
    names the synthetic journeys and the three designs at the bound, the figure is written, every design's fresh
    count is in the JSON."""
    rc = main(["reproduce", "--quick", "--out", str(tmp_path), "--only", "robust_journeys"])
    assert rc == 0
    report = (tmp_path / "report.md").read_text()
    for needle in ("synthetic", "K_o's family (rho4) at the bound", "speed-scheduled design at the bound",
                   "tuned on the fresh journeys"):
        assert needle in report
    assert (tmp_path / "robust_journeys/robust_journeys.png").stat().st_size > 0
    d = json.loads((tmp_path / "robust_journeys/robust_journeys.json").read_text())
    assert [r["Q"] for r in d["curve"]] == [0.9] and d["journeys"]["fresh"] == 16
    for v in d["curve"][0]["designs"].values():
        assert 0 <= v["fresh"]["self_powered"] <= 16 and v["training"]["journeys"] == 20
