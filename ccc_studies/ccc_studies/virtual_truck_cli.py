"""The ``ccc study virtual-truck`` parser, apart from :mod:`ccc_studies.virtual_truck` so that ``ccc --help`` does
not import numpy and the study's modules; the command itself imports them when it runs."""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .sweep import sweep_arguments

REPO = Path(__file__).resolve().parents[2]
VARIANTS = ("predecessor_only", "ccc_configured", "ccc_perceived", "ccc_designed")
DESCRIPTION = '``ccc study virtual-truck CSV…``: a virtual CCC truck behind a real OpenACC platoon, closed-loop in the graph.'


def add_parser(sub) -> None:
    """Add ``study virtual-truck`` (next to the other studies under ``study``)."""
    from . import study_subparsers
    ssub = study_subparsers(sub)
    p = ssub.add_parser("virtual-truck", help="a virtual CCC truck behind replayed OpenACC platoons (graph)",
                        description=DESCRIPTION)
    p.add_argument("csv", nargs="+", type=Path, help="OpenACC CSV file(s)")
    p.add_argument("--broadcasters", type=int, nargs="+", default=None,
                   help="recorded vehicle numbers the configured variant links to (default: the 2nd and 3rd "
                        "present vehicle ahead of the truck)")
    p.add_argument("--duration", type=float, default=None, help="sim seconds per run (default: the whole file)")
    p.add_argument("--start", type=float, default=0.0, help="seconds into the file where the replay starts")
    p.add_argument("--inprocess", action="store_true", help="every variant in the in-process loop (tuning)")
    sweep_arguments(p, "with --inprocess: ")
    p.add_argument("--variants", nargs="+", choices=VARIANTS, default=list(VARIANTS))
    p.add_argument("--keep-bags", type=Path, default=None, help="keep the runs' bags under this folder")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID of the runs (default: from the pid)")
    # Under the current directory: from a checkout's root this is the committed study's folder.
    p.add_argument("--out", type=Path, default=Path("docs") / "figures" / "virtual_truck")
    p.set_defaults(func=_virtual_truck)


def _virtual_truck(args: argparse.Namespace) -> int:
    if args.scheduler is not None and not args.inprocess:
        # the graph variant runs ROS graphs (DDS, a domain, a bag per run): on this machine only
        print("ccc study virtual-truck: --scheduler needs --inprocess (graph runs stay on this machine)",
              file=sys.stderr)
        return 2
    from .virtual_truck import virtual_truck
    return virtual_truck(args)
