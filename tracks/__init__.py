"""Bundled synthetic stand-in tracks (CSV); shipped as ``railsusp_jax._data.tracks``.

Data only: the generator is ``railsusp_jax.studies._standins`` (``python -m railsusp_jax.studies._standins``).
This file makes the folder a regular package, which setuptools' package-dir mapping and an editable
install's import finder expect (and importlib.resources reads the CSVs from)."""
