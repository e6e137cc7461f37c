"""Studies layer: the scenarios of Section VI (A/B/C) as typed cases, batched sweeps (and
their multi-device / multi-process runs), exact sensitivities, co-design runs with
baselines and robustness, design maps, ensemble and spectral designs, and the reproduction
of the paper's tables and figures. The co-design names load the design layer (scipy.optimize,
optax) on first use."""

import importlib as _importlib

from ._batch import bundled_padded, em_result, em_study, lqr_result, lqr_study, passive_result, passive_studies, passive_study, summarise
from ._calibration import (PAPER_TARGETS, TABLE2_ETAS, TABLE2_MU, TABLE2_W, Calibration, StandInTarget,
                           calibrate_stand_in, paper_eta_at_zero_W, paper_implied_works, stand_in_responses,
                           stress_track)
from ._cases import CaseResult, case_json, run_case
from ._report import SYNTHETIC_NOTE, md_table, save_figure, save_json, synthetic_note, write_csv
from ._sensitivity import OUTPUT_KEYS, PARAM_KEYS, default_theta, ride_and_energy, sensitivity
from ..track import load_route
from ._sweep import batched_runner, parse_spec, run_batch, run_sweep

_CODESIGN = {"run_codesign": ("_codesign", "run"), "run_design_map": ("_design_map", "run_design_map"),
             "TrackClass": ("_ensemble", "TrackClass"), "run_ensemble": ("_ensemble", "run_ensemble"),
             "robustness_table": ("_ensemble", "robustness_table"),
             "run_spectral_design": ("_ensemble", "run_spectral_design"),
             "simulate_journey": ("_journey", "simulate_journey"),
             "run_journey_design": ("_journey", "run_journey_design"),
             "run_robust_journeys": ("_robust_journey", "run_robust_journeys")}


def __getattr__(name):
    if name in _CODESIGN:
        mod, attr = _CODESIGN[name]
        return getattr(_importlib.import_module(f".{mod}", __name__), attr)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "run_case", "CaseResult", "passive_study", "lqr_study", "em_study",
    "run_sweep", "sensitivity", "calibrate_stand_in", "stress_track",
    "run_codesign", "run_design_map", "TrackClass", "run_ensemble", "run_spectral_design",
    "simulate_journey", "run_journey_design", "run_robust_journeys",
]
