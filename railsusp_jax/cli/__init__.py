"""CLI layer: ``railsusp`` (entry point :func:`main`)."""

from ._main import build_parser, main

__all__ = ["build_parser", "main"]
