"""Issue #25, the library refuses what the CLI refuses: parameters that make the model singular, the
[controller] table of a config, and the traced checks (NaN where a traced value is out of range)."""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import railsusp_jax as rs
from railsusp_jax.model import load_config


@pytest.mark.parametrize("field", ["secondary_lateral_stiffness"])
def test_a_stiffness_that_leaves_a_body_free_is_refused_at_construction(field):
    """K_sy = 0 gave NaN gains, NaN gradients and a NaN ride (only LQRSolution.check() raised)."""
    with pytest.raises(ValueError, match=rf"'{field}' .*must be finite and > 0, got 0"):
        rs.VehicleParams(**{field: 0.0})
    with pytest.raises(ValueError, match=field):
        rs.VehicleParams().replace(**{field: 0.0})


@pytest.mark.parametrize("field,value", [("car_body_mass", -32000.0), ("wheelset_mass", 0.0), ("speed", 0.0),
                                         ("conicity", math.nan), ("primary_lateral_damping", -1.0)])
def test_non_physical_values_are_refused_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        rs.VehicleParams(**{field: value})


def test_a_traced_value_out_of_range_gives_nan_and_gradients_of_valid_values_are_unchanged():
    """Inside jit/grad a value cannot raise without a host callback: it becomes NaN (the returned status)."""
    def f(k):
        return jnp.sum(rs.passive(rs.VehicleParams(secondary_lateral_stiffness=k)).A)

    fj = jax.jit(f)
    assert np.isnan(fj(-1.0)) and np.isnan(fj(0.0)) and np.isfinite(fj(3.5e5))
    g = jax.jit(jax.grad(f))(3.5e5)  # A is linear in K_sy: a central difference is exact to round-off
    assert float(g) == pytest.approx(float(fj(3.5e5 + 1e3) - fj(3.5e5 - 1e3)) / 2e3, rel=1e-7)
    with pytest.raises(ValueError, match="secondary_lateral_stiffness"):  # eager: refused
        f(-1.0)
    w = jax.jit(lambda r: rs.OutputWeights(rho4=r).rho4)
    assert w(4e-11) == 4e-11 and np.isnan(w(0.0))


def _config(tmp_path, text):
    f = tmp_path / "c.toml"
    f.write_text(text)
    return f


def test_the_controller_table_is_read(tmp_path):
    cfg = load_config(_config(tmp_path, "[controller]\nrho = [0.02, 0.4, 0.01, 1e-10]\n"))
    assert cfg["controller"] == {"rho1": 0.02, "rho2": 0.4, "rho3": 0.01, "rho4": 1e-10}
    assert load_config(_config(tmp_path, "[controller]\nrho4 = 1e-10\n"))["controller"] == {"rho4": 1e-10}


@pytest.mark.parametrize("text,needle", [
    ("[controller]\nrho = [0.01, 0.4, 0.01]\n", "list of 4 numbers"),
    ("[controller]\nrho = [0.01, 0.4, 0.01, 0.0]\n", "'rho4'"),
    ("[controller]\nrho = [0.01, 0.4, 0.01, nan]\n", "'rho4'"),
    ("[controller]\nrho1 = -1.0\n", "'rho1'"),
    ("[controller]\nrho5 = 1.0\n", "rho5"),
    ("[controller]\nrho = [0.01, 0.4, 0.01, 4e-11]\nrho4 = 1e-10\n", "not both"),
    ("[controller]\nrho4 = 'big'\n", "'rho4'"),
    ("controller = 3\n", "[controller] must be a table"),
])
def test_a_bad_controller_table_is_refused_naming_the_table(tmp_path, text, needle):
    with pytest.raises(ValueError) as e:
        load_config(_config(tmp_path, text))
    assert needle in str(e.value) and "c.toml" in str(e.value)


@pytest.mark.parametrize("text,needle", [("[vehicle]\nsped = 40.0\n", "sped"), ("[vehicle]\nspeed = nan\n", "speed"),
                                         ("[actuator]\nscrew_pich = 7e-4\n", "screw_pich"), ("[vehical]\n", "vehical")])
def test_unknown_keys_and_non_finite_values_in_any_table_are_refused(tmp_path, text, needle):
    with pytest.raises(ValueError, match=needle):
        load_config(_config(tmp_path, text))


@pytest.mark.parametrize("kw,needle", [({"eta": 1.5}, "eta"), ({"mu": -0.1}, "mu"), ({"ramp_time_s": 0.0}, "ramp_time_s"),
                                       ({"E_th": math.nan}, "E_th")])
def test_switching_settings_refuse_out_of_range_values(kw, needle):
    with pytest.raises(ValueError, match=needle):
        rs.SwitchingSettings(**kw)
    assert rs.SwitchingSettings(eta=1.0, mu=1.0).mu == 1.0  # the closed interval of eq (14)
