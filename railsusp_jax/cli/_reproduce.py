"""``railsusp reproduce``: regenerate the paper's tables and figures into a report."""

from __future__ import annotations

from ..model import VehicleParams
from ..studies import _reproduce
from ..track import BUNDLED, resolve_track
from ._common import inputs_echo


def add_parser(sub):
    r = sub.add_parser("reproduce", help="regenerate the paper's tables and figures")
    r.add_argument("--out", default="reproduce_out")
    r.add_argument("--quick", action="store_true", help="reduced grids and shorter optimisations")
    r.add_argument("--only", nargs="*", help="run only these experiments")
    r.add_argument("--force", action="store_true",
                   help="replace an earlier reproduction in --out (only once the new one finishes)")
    r.set_defaults(func=run)


def run(args) -> int:
    echo = inputs_echo(args, p=VehicleParams(), tracks=[resolve_track(n) for n in BUNDLED],
                       note="the paper's vehicle (Table V), K_o and the bundled stand-ins; each experiment's own "
                            "settings are in its section of report.md")
    return _reproduce.main(out=args.out, quick=args.quick, only=args.only, force=args.force, inputs=echo)
