import jax
import pytest

import railsusp_jax as rs
from railsusp_jax.model import PARAM_INFO, load_config


def test_float64_enabled():
    assert jax.config.jax_enable_x64
    assert jax.numpy.zeros(1).dtype == jax.numpy.float64


def test_defaults_are_table_v(params):
    assert params.car_body_mass == 32000.0
    assert params.secondary_lateral_damping == 5.2e4
    assert params.bogie_cg_to_primary_lateral == -0.2085  # literal sign (docs/conventions.md)
    assert params.speed == 50.0
    assert set(PARAM_INFO) == set(params.to_dict())


def test_pytree_leaves_are_differentiable(params):
    leaves = jax.tree_util.tree_leaves(params)
    assert len(leaves) == len(PARAM_INFO)


def test_toml_override(tmp_path):
    f = tmp_path / "v.toml"
    f.write_text("[vehicle]\nspeed = 40.0\ncar_body_mass = 30000\n")
    p = load_config(f)["vehicle"]
    assert p.speed == 40.0 and p.car_body_mass == 30000.0 and p.bogie_mass == 3296.0


@pytest.mark.parametrize("body,needle", [
    ("[vehicle]\ncar_body_masss = 1.0\n", "unknown vehicle parameter"),
    ("[vehicle]\ncar_body_mass = -5.0\n", "'car_body_mass'"),
    ("[vehicle]\nspeed = 0.0\n", "'speed'"),
    ("[vehicle]\nspeed = 'fast'\n", "must be a number"),
    ("[vehicel]\nspeed = 3.0\n", "unknown table"),
    ("[vehicle\n", "invalid TOML"),
])
def test_toml_rejects_bad_input(tmp_path, body, needle):
    f = tmp_path / "bad.toml"
    f.write_text(body)
    with pytest.raises(ValueError) as e:
        load_config(f)
    assert needle in str(e.value) and str(f) in str(e.value)


def test_replace_validates(params):
    with pytest.raises(ValueError, match="bogie_mass"):
        params.replace(bogie_mass=0.0)
    with pytest.raises(KeyError):
        params.replace(nonsense=1.0)
