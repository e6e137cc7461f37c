"""railsusp optimize: JSON contract, checkpoint after every iteration, interrupted run + --resume."""

import json

import pytest

from railsusp_jax.design import SLSQP, CoDesignProblem, IdealActuator, Store
from railsusp_jax.model import VehicleParams
from railsusp_jax.studies import run_codesign
from railsusp_jax.cli import main
from railsusp_jax.track import write_track


@pytest.fixture(scope="module")
def short_csv(tmp_path_factory, short_track):
    path = tmp_path_factory.mktemp("tracks") / "short.csv"
    write_track(path, short_track)
    return path


def test_cli_json_contract(short_csv, tmp_path, capsys):
    out = tmp_path / "run"
    rc = main(["optimize", "--tracks", str(short_csv), "--vary", "rho", "--eta", "0.35", "--mu", "0",
               "--validate", "none", "--out", str(out), "--json", "--quiet"])
    assert rc == 0
    res = json.loads(capsys.readouterr().out)
    assert set(res["design"]) >= {"rho1", "rho2", "rho3", "rho4"}
    assert isinstance(res["objective"], float)
    assert "W[short]" in res["constraints"] and res["constraints"]["W[short]"]["active"]
    assert res["per_track"]["short"]["W_J"] <= 1e-6
    b = res["baselines"]  # #26: K_o as it is and K_o's family held to the same constraints
    assert set(b) == {"paper_K_o", "paper_family"}
    for k in ("paper_K_o", "paper_family"):
        assert set(b[k]) >= {"rho4", "objective_mm_s2", "W_J", "feasible"} and set(b[k]["W_J"]) == {"short"}
    assert b["paper_family"]["feasible"] and b["paper_family"]["W_J"]["short"] <= 1e-5
    assert res["improvement_vs_paper_family_percent"] == pytest.approx(
        100 * (1 - res["objective"] / b["paper_family"]["objective_mm_s2"]), rel=1e-12)
    assert res["improvement_vs_paper_K_o_percent"] == pytest.approx(res["improvement_over_paper_pct"], rel=1e-12)
    for f in ("optimize.json", "checkpoint.json", "history.csv", "convergence.png"):
        assert (out / f).exists()
    ck = json.loads((out / "checkpoint.json").read_text())
    assert ck["finished"] and len(ck["history"]) == len(res["history"])


def problem(track, vary="rho", eta=0.35, mu=0.0):
    """The old ``run_codesign([track], vary=, eta=, mu=)`` problem (ideal actuator, K_o's start)."""
    return CoDesignProblem((track,), VehicleParams(), vary, actuator=IdealActuator(eta=eta), store=Store(mu=mu))


def test_interrupted_run_resumes_to_the_same_optimum(short_track, tmp_path):
    full = run_codesign(problem(short_track, "rho13,rho4"), validate=[])

    def interrupt(e):
        if e["iteration"] == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_codesign(problem(short_track, "rho13,rho4"), validate=[], out=tmp_path, callbacks=[interrupt])
    ck = json.loads((tmp_path / "checkpoint.json").read_text())
    assert len(ck["history"]) == 4 and not ck["finished"]  # iterations 0..3 are kept
    res = run_codesign(problem(short_track, "rho13,rho4"), validate=[], out=tmp_path, resume=True)
    assert res["history"][:4] == [{k: v for k, v in h.items() if k != "x"} for h in ck["history"]]
    assert res["objective"] == pytest.approx(full["objective"], rel=1e-7)
    for k in ("rho1", "rho4"):
        assert res["design"][k] == pytest.approx(full["design"][k], rel=1e-4)


def test_resume_refuses_other_problem(short_track, tmp_path):
    from railsusp_jax.design import OptimizationError
    try:  # two iterations may end infeasible (an error), the checkpoint is written either way
        run_codesign(problem(short_track, "rho13,rho4"), SLSQP(maxiter=2, strict=False), validate=[], out=tmp_path)
    except OptimizationError:
        pass
    with pytest.raises(ValueError, match="different problem"):
        run_codesign(problem(short_track, "rho13,rho4", eta=0.30), validate=[], out=tmp_path, resume=True)
    with pytest.raises(ValueError, match="resume: needs out"):
        run_codesign(problem(short_track), resume=True)


def test_cli_errors_name_the_problem(capsys):
    assert main(["optimize", "--tracks", "section1", "--vary", "rho,kt"]) == 2
    assert "unknown design variable 'kt'" in capsys.readouterr().err
    assert main(["optimize", "--tracks", "section1", "--vary", "k_t"]) == 2
    assert "no actuator parameters" in capsys.readouterr().err
