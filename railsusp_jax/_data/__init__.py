"""Data shipped with the package: the repository's top-level ``tracks/`` (bundled stand-in
tracks) and ``experiments/`` (what ``railsusp reproduce`` runs) are mapped here by
pyproject.toml, so the wheel carries them as ``railsusp_jax._data.tracks`` and
``railsusp_jax._data.experiments``."""
