"""CLI layer: ``railsusp`` (:func:`main` runs a command in this process and returns its exit status;
the console script is :func:`railsusp_jax.cli._entry.main`, which first takes over Ctrl-C).

Importing this package loads nothing heavy (no JAX): ``main`` and ``build_parser`` load
``railsusp_jax.cli._main`` on first use, so that the console script can take over the signals
before JAX is imported."""

import importlib as _importlib

__all__ = ["build_parser", "main"]


def __getattr__(name):
    if name in __all__:
        return getattr(_importlib.import_module("._main", __name__), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
