"""Bundled synthetic stand-in tracks (CSV); shipped as ``railsusp_jax._data.tracks``."""
