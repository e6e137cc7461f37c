"""Control layer: Riccati/LQR (eqs 10-13), output weights, closed loops with an ideal or
electromechanical actuator (eq 15), and the energy-threshold gain switching of eq (18)."""

from ._closed_loop import build_system, close_loop, closed_loop_system, ideal_closed_loop, ideal_loop_outputs
from ._electromechanical import EM_OUTPUTS, NA, NX_EM, SaturatedEMSystem, electromechanical_system, saturated_system
from ._lqr import (K_FRUGAL_RHO, K_O_RHO, K_P_RHO, LQRSolution, OutputWeights, design_gain, design_gain_checked,
                   lqr_design, lqr_design_checked, lqr_weights)
from ._riccati import RiccatiError, care, care_jvp, check_riccati, lqr, lqr_gain, riccati_diagnostics
from ._switching import SwitchingSettings, SwitchingSystem, switching_system

__all__ = [
    "build_system", "close_loop", "closed_loop_system", "ideal_closed_loop", "ideal_loop_outputs",
    "EM_OUTPUTS", "NA", "NX_EM", "SaturatedEMSystem", "electromechanical_system", "saturated_system",
    "K_FRUGAL_RHO", "K_O_RHO", "K_P_RHO", "LQRSolution", "OutputWeights", "design_gain", "design_gain_checked",
    "lqr_design", "lqr_design_checked", "lqr_weights",
    "RiccatiError", "care", "care_jvp", "check_riccati", "lqr", "lqr_gain", "riccati_diagnostics",
    "SwitchingSettings", "SwitchingSystem", "switching_system",
]
