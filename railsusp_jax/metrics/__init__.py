"""Metrics layer: ride indices and deflections (Tables I, III), energy of eq (14), eq (17) and
the electrical energy v_a i_a, actuator duty, storage history of eq (18), comfort (EN 12299,
Sperling), frequency-domain ride and expected energy, stability measures and modes."""

from . import _comfort as comfort
from . import _frequency as frequency
from ._actuator import DEFAULT_SUBSTEPS, RAD_S_TO_RPM, ActuatorDuty, actuator_duty, c_eq_at_zero_energy
from ._curving import curving_stroke, quasi_static_stroke
from ._comfort import comfort_indices, continuous_comfort, sperling, wd, wd_weighted
from ._energy import (EnergyFlows, Works, actuator_signals, cumulative_trapezoid, electrical_energy,
                      electrical_energy_history, electrical_from_works, electrical_signals, electrical_works, energy,
                      energy_grid, energy_history, eq14_from_works, eq17_energy, equivalent_eta, eta_at_zero_W,
                      mechanical_works, trapezoid, works_of_power)
from ._frequency import (expected_energy_rate, frequency_response, omega_grid, output_psd, spectral_ride,
                         track_psd_time, track_psd_time_from_track, track_spatial_psd)
from ._long import LONG_CHUNK, LONG_SAMPLES, LongRunSummary, long_run_summary
from ._modes import closed_loop_modes_report, critical_speed, eigen, max_real_part, modal_table, modes_report
from ._ride import (RIDE_KEYS, RIDE_UNITS, Deflections, RideIndices, absmax, deflections, ks_max, ride, ride_indices,
                    ride_report, rms)
from ._stability import stability_measures
from ._storage import storage_report, switch_times

__all__ = [
    "RideIndices", "ride", "Deflections", "deflections", "EnergyFlows", "energy",
    "electrical_energy", "eq17_energy", "ActuatorDuty", "actuator_duty", "comfort_indices", "spectral_ride", "expected_energy_rate", "critical_speed",
]
