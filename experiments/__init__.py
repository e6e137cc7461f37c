"""The experiments ``railsusp reproduce`` runs; shipped as ``railsusp_jax._data.experiments``."""
