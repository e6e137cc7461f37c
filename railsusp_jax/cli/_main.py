"""Command-line interface: ``railsusp simulate | modes | track | sensitivity | spectral | sweep |
optimize | reproduce``; one module per subcommand.

Only the module of the command being run is imported (``railsusp simulate`` does not load
the optimiser, diffrax or matplotlib); ``railsusp --help`` and :func:`build_parser` with no
command load them all."""

from __future__ import annotations

import argparse
import importlib
import os
import sys

from ._cache import enable_compilation_cache

COMMANDS = ("simulate", "modes", "track", "sensitivity", "spectral", "sweep", "optimize", "reproduce")


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """The ``railsusp`` parser; with a known ``command`` only that subcommand (and its module) is loaded."""
    ap = argparse.ArgumentParser(prog="railsusp", description="Design and simulation of self-powered active lateral secondary suspensions (railsusp_jax).")
    sub = ap.add_subparsers(dest="command", required=True)
    for name in (command,) if command in COMMANDS else COMMANDS:
        importlib.import_module(f"._{name}", __package__).add_parser(sub)
    return ap


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    args = build_parser(next((a for a in argv if not a.startswith("-")), None)).parse_args(argv)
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
