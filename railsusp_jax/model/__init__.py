"""Model layer: vehicle (Table V) and actuator (Table VI) parameters, the 17-DOF lateral
model assembled from suspension elements (eqs 1-9), and the track-driven plants."""

from ._actuator_params import ACTUATOR_INFO, ActuatorParams, actuator_from_dict, validate_actuator
from ._config import dump_config, load_config, params_from_dict
from ._params import PARAM_INFO, VehicleParams, validate, wheelset_offsets
from ._plant import VEHICLE_OUTPUTS, ActivePlant, LTISystem, active_plant, passive
from ._power import electrical_power_parts, eq14_power_parts, soft_pos
from ._vehicle import DOF_BODY, DOF_NAMES, IDX, NQ, NX, VehicleModel, build_model, lateral_load, state_space

__all__ = [
    "VehicleParams", "ActuatorParams", "load_config", "VehicleModel", "build_model", "state_space", "LTISystem", "active_plant",
    "passive",
]
