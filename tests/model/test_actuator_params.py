"""Table VI actuator parameters: c_eq, validation, the [actuator] config table."""

import pytest

from railsusp_jax.model import ActuatorParams, actuator_from_dict, load_config


def test_c_eq_table_vi():
    assert abs(ActuatorParams().c_eq - (0.297 / 7.96e-4) ** 2 / 1.8) <= 1e-12 * 7.7e4


def test_actuator_validation(tmp_path):
    with pytest.raises(ValueError, match="screw_pitch"):
        ActuatorParams().replace(screw_pitch=-1.0)
    with pytest.raises(ValueError, match="unknown actuator"):
        actuator_from_dict({"screw_pich": 1e-3})
    f = tmp_path / "c.toml"
    f.write_text("[vehicle]\nspeed = 45.0\n[actuator]\nscrew_pitch = 7.71e-4\npi_proportional_gain = 4.0\n")
    cfg = load_config(f)
    assert cfg["actuator"].screw_pitch == 7.71e-4 and cfg["vehicle"].speed == 45.0
    f.write_text("[actuator]\ntorque_constant = -0.3\n")
    with pytest.raises(ValueError, match=r"\[actuator\].*torque_constant"):
        load_config(f)
