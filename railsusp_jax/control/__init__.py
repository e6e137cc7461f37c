"""Control layer: Riccati/LQR (eqs 10-13), output weights, closed loops with an ideal or
electromechanical actuator (eq 15), controllers as strategies, and the energy-threshold gain
switching of eq (18)."""

from ._closed_loop import close_loop, ideal_closed_loop, ideal_loop_outputs
from ._controllers import CONTROLLERS, LQR, AbstractController, Guarded, Passive, Switching, build_system
from ._electromechanical import EM_OUTPUTS, NA, NX_EM, SaturatedEMSystem, electromechanical_system, saturated_system
from ._lqr import K_FRUGAL_RHO, K_O_RHO, LQRSolution, OutputWeights, lqr_design, lqr_design_checked, lqr_weights
from ._riccati import RiccatiError, care, check_riccati, lqr, riccati_diagnostics
from ._schedule import SpeedSchedule, read_schedule, write_schedule
from ._switching import SwitchingSettings, SwitchingSystem, switching_system

__all__ = [
    "OutputWeights", "LQRSolution", "lqr_design", "lqr", "care", "RiccatiError", "close_loop",
    "AbstractController", "Passive", "LQR", "Switching", "Guarded",
    "K_O_RHO", "K_FRUGAL_RHO", "SwitchingSettings", "switching_system", "SpeedSchedule",
]
