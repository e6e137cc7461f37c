"""Command-line interface: ``railsusp simulate | modes | track | sensitivity | spectral | sweep |
optimize | reproduce``; one module per subcommand."""

from __future__ import annotations

import argparse
import os
import sys

from . import _modes, _optimize, _reproduce, _sensitivity, _simulate, _spectral, _sweep, _track
from ._cache import enable_compilation_cache

SUBCOMMANDS = (_simulate, _modes, _track, _sensitivity, _spectral, _sweep, _optimize, _reproduce)


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="railsusp", description="Design and simulation of self-powered active lateral secondary suspensions (railsusp_jax).")
    sub = ap.add_subparsers(dest="command", required=True)
    for mod in SUBCOMMANDS:
        mod.add_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    enable_compilation_cache()
    try:
        return args.func(args)
    except BrokenPipeError:  # the reader closed the pipe (e.g. `| head`): stop quietly
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 0
    except (ValueError, KeyError, FileNotFoundError) as exc:
        msg = exc.args[0] if isinstance(exc, KeyError) and exc.args else exc
        print(f"railsusp: error: {msg}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
