"""`railsusp journey ROUTE` (#28): the JSON contract ("segments" with "ride" and "energy" as simulate gives them,
"journey" with "ride" and "energy": W, storage_min_J, storage_max_J), the inputs echo, one-line errors."""

import json

import pytest

from railsusp_jax.cli import main


ROUTE = """[[segment]]
track = "section1"
speed = 50.0
end_m = 300.0

[[segment]]
track = "section1"
speed = 35.0
start_m = 300.25
end_m = 500.0
dwell_s = 20.0

[[segment]]
track = "section2"
speed = 45.0
end_m = 300.0

[store]
initial_J = 30.0
min_J = 0.0
max_J = 80.0
"""


def test_journey_json_contract(tmp_path, capsys):
    f = tmp_path / "line.toml"
    f.write_text(ROUTE)
    assert main(["journey", str(f), "--json", "--mu", "0.1"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert [s["speed_m_s"] for s in d["segments"]] == [50.0, 35.0, 45.0]
    for s in d["segments"]:
        assert set(s["ride"]) >= {"yca", "psic", "thetac"} and set(s["energy"]) == {"E_plus", "E_minus", "W"}
    e = d["journey"]["energy"]
    assert {"W", "storage_min_J", "storage_max_J"} <= set(e) and e["storage_max_J"] <= 80.0
    assert abs(e["W"] - sum(s["energy"]["W"] for s in d["segments"])) < 1e-9
    assert d["inputs"]["route"] == str(f) and len(d["inputs"]["tracks"]) == 3 and d["inputs"]["energy"]["mu"] == 0.1
    assert main(["journey", str(f), "--controller", "passive"]) == 0
    assert "y_ca" in capsys.readouterr().out


def test_journey_errors_are_one_line(tmp_path, capsys):
    f = tmp_path / "bad.toml"
    f.write_text("[[segment]]\ntrack = 'section1'\nspeed = 0\n")
    for args in (["journey", str(f)], ["journey", str(tmp_path / "none.toml")],
                 ["journey", str(f), "--speed", "40"]):
        assert main(args) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "Traceback" not in err[0], err


def test_journey_plot(tmp_path, capsys):
    f = tmp_path / "line.toml"
    f.write_text(ROUTE)
    png = tmp_path / "j.png"
    assert main(["journey", str(f), "--plot", str(png), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["plot"] == str(png) and png.read_bytes()[:4] == b"\x89PNG"
    assert main(["journey", str(f), "--plot", str(png)]) == 2 and "--force" in capsys.readouterr().err


@pytest.mark.slow
def test_the_bundled_route(capsys):
    """The stand-in Paddington-Bristol journey (20.5 km of the bundled synthetic sections, 35-56 m/s, two stops):
    K_o at every speed, eta 0.35, mu 0.1; the store's window reported as it is."""
    assert main(["journey", "paddington_bristol", "--mu", "0.1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["segments"]) == 7 and abs(d["journey"]["length_m"] - 20_501.0) < 1.0
    assert [s["speed_m_s"] for s in d["segments"]] == [40.0, 56.0, 50.0, 45.0, 35.0, 56.0, 40.0]
    e = d["journey"]["energy"]
    assert e["left_window"] == (e["storage_min_J"] < e["min_J"]) and e["max_J"] == 500.0
    assert d["journey"]["duration_s"] == pytest.approx(d["journey"]["running_s"] + 150.0)


SHORT_ROUTE = """[[segment]]
track = "section1"
speed = 50.0
end_m = 150.0

[[segment]]
track = "section1"
speed = 35.0
start_m = 150.25
end_m = 300.0

[store]
initial_J = 20.0
min_J = 0.0
max_J = 40.0
"""


def test_optimize_route_writes_a_schedule_that_journey_reads_back(tmp_path, capsys):
    """optimize --route: four designs each checked in simulation, schedule.toml written; journey --schedule runs
    it and gives the scheduled design's journey ride; the guarded law over the same route stays in its window."""
    f = tmp_path / "short.toml"
    f.write_text(SHORT_ROUTE)
    out = tmp_path / "design"
    assert main(["optimize", "--route", str(f), "--schedule", "35,50", "--mu", "0.1", "--lateral-acceleration", "0",
                 "--out", str(out), "--json", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["designs"]) == {"K_o", "family", "single", "scheduled"}
    for k in ("family", "single", "scheduled"):
        assert d["designs"][k]["feasible"] and d["designs"][k]["simulated"]["agrees"], k
        assert d["designs"][k]["W_J"] <= 1e-6
    assert d["stability"]["stable"] and d["inputs"]["knots_m_s"] == [35.0, 50.0]
    assert json.loads((out / "journey_design.json").read_text())["designs"]["scheduled"] == d["designs"]["scheduled"]
    assert main(["journey", str(f), "--schedule", str(out / "schedule.toml"), "--mu", "0.1", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert abs(j["journey"]["ride"]["yca"] - d["designs"]["scheduled"]["ride"]["yca"]) < 1e-6 * j["journey"]["ride"]["yca"]
    assert j["inputs"]["schedule"]["knots_m_s"] == [35.0, 50.0]
    assert main(["journey", str(f), "--controller", "guarded", "--mu", "0.1", "--json", "--quiet"]) == 0
    g = json.loads(capsys.readouterr().out)
    assert g["controller"] == "guarded" and not g["journey"]["energy"]["left_window"]


@pytest.mark.parametrize("args,needle", [
    (["optimize", "--route", "paddington_bristol", "--schedule", "50,35"], "--schedule: increasing speeds"),
    (["optimize", "--route", "paddington_bristol", "--schedule", "abc"], "--schedule: comma-separated speeds"),
    (["optimize", "--route", "paddington_bristol", "--actuator", "eq17"], "--route: the ideal actuator only"),
    (["optimize", "--schedule", "35,50"], "--schedule: with --route only"),
    (["optimize", "--route", "nosuch.toml"], "nosuch.toml"),
    (["journey", "paddington_bristol", "--schedule", "nosuch.toml"], "nosuch.toml: cannot read the schedule file"),
    (["journey", "paddington_bristol", "--controller", "passive", "--schedule", "x.toml"], "--schedule: the scheduled"),
])
def test_route_and_schedule_errors_are_one_line(capsys, args, needle):
    assert main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0] and "Traceback" not in err[0], err


def test_switching_journey_without_a_floor_is_refused(tmp_path, capsys):
    f = tmp_path / "nofloor.toml"
    f.write_text(SHORT_ROUTE.replace("min_J = 0.0\n", ""))
    assert main(["journey", str(f), "--controller", "switching"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "min_J is needed" in err[0], err
