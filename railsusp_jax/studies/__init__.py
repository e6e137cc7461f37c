"""Studies layer: the scenarios of Section VI (A/B/C) as typed cases, batched sweeps (and
their multi-device / multi-process runs), exact sensitivities, co-design runs with
baselines and robustness, and the reproduction of the paper's tables and figures."""

from ._batch import (bundled_padded, em_result, em_study, lqr_result, lqr_study, passive_result, passive_study,
                     summarise)
from ._cases import ACTUATORS, CONTROLLERS, CaseResult, case_json, run_case
from ._codesign import default_validation, read_result, run as run_codesign, summary_text, write_outputs
from ._report import SYNTHETIC_NOTE, md_table, save_figure, save_json, synthetic_note, write_csv
from ._sensitivity import OUTPUT_KEYS, PARAM_KEYS, default_theta, ride_and_energy, sensitivity
from ._sweep import batched_runner, parse_spec, run_batch, run_sweep

__all__ = [
    "bundled_padded", "em_result", "em_study", "lqr_result", "lqr_study", "passive_result", "passive_study",
    "summarise", "ACTUATORS", "CONTROLLERS", "CaseResult", "case_json", "run_case",
    "default_validation", "read_result", "run_codesign", "summary_text", "write_outputs",
    "SYNTHETIC_NOTE", "md_table", "save_figure", "save_json", "synthetic_note", "write_csv",
    "OUTPUT_KEYS", "PARAM_KEYS", "default_theta", "ride_and_energy", "sensitivity",
    "batched_runner", "parse_spec", "run_batch", "run_sweep",
]
