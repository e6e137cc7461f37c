"""--ensemble's baselines (#26): K_o and K_o's family held to the ensemble's own energy constraint."""

import pytest

from railsusp_jax.design import IdealActuator, Store
from railsusp_jax.studies import TrackClass, run_ensemble


@pytest.mark.slow
def test_ensemble_family_meets_the_constraint_on_every_training_realisation(params):
    res = run_ensemble(TrackClass("german-low", 3, 250.0), params, actuator=IdealActuator(eta=0.35),
                       store=Store(mu=0.0), validation=2)
    b = res["baselines"]
    fam = b["paper_family"]
    assert fam["feasible"] and len(fam["W_J"]) == 3
    assert max(fam["W_J"].values()) <= 1e-5  # W <= 0 on every realisation, within FEASIBILITY_TOL (10 J scale)
    assert max(fam["W_J"].values()) > -1e-3  # binding on one of them
    assert res["objective"] <= fam["objective_mm_s2"]
    assert res["improvement_vs_paper_family_percent"] == pytest.approx(
        100 * (1 - res["objective"] / fam["objective_mm_s2"]), rel=1e-12)
    assert set(b["paper_K_o"]) >= {"objective_mm_s2", "W_J", "feasible"}
