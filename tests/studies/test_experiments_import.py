"""Every experiment of `railsusp reproduce` imports (the fast tier's guard for names the slow
reproduction uses: a renamed study name fails here, not after an hour in the slow tier)."""

import importlib
import pkgutil

import pytest

import railsusp_jax._data.experiments as experiments

NAMES = sorted(m.name for m in pkgutil.iter_modules(experiments.__path__))


def test_the_experiments_are_found():
    assert {"table1", "table2", "fig3", "optimised", "tracks"} <= set(NAMES)


@pytest.mark.parametrize("name", NAMES)
def test_experiment_imports_and_has_run(name):
    mod = importlib.import_module(f"{experiments.__name__}.{name}")
    assert callable(getattr(mod, "run", None)) and isinstance(getattr(mod, "TITLE", None), str)
