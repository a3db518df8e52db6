"""``ccc replay BAG [--out DIR] [--report FILE.json] [--rate R] [--calibrate-h-av] [--method posterior|paper]
[--no-own-gap-is-traffic]``."""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from ..perception import METHODS
from .progress import Progress

# Under the current directory, as ccc run's folders (from a checkout's root: its bags/runs/).
RUNS = Path("bags") / "runs"


def add_parser(sub) -> None:
    """Add ``replay``."""
    p = sub.add_parser("replay", help="run perception and planning open loop on a recorded/imported bag")
    p.add_argument("bag", type=Path)
    p.add_argument("--out", type=Path, default=None, help="output bag (default bags/runs/<time>_replay_<bag>)")
    p.add_argument("--report", type=Path, default=None, help="write the perception report here (JSON)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed")
    p.add_argument("--calibrate-h-av", action="store_true", help="calibrate H_av online from the radar gap")
    p.add_argument("--method", choices=METHODS, default=METHODS[0],
                   help="perception method: the significance test + integer posterior (default) or the "
                        "dissertation's (5.1)-(5.26)")
    p.add_argument("--own-gap-is-traffic", action=argparse.BooleanOptionalAction, default=True,
                   help="the recorded observer's radar gap is a sample of the traffic's spacing (a human or ACC "
                        "car: default); --no-own-gap-is-traffic for a recorded CCC truck, whose gap follows its "
                        "own range policy (posterior method)")
    p.add_argument("--truck", type=int, default=None, metavar="INDEX",
                   help="in a many-truck bag, the truck whose BSMs, radar and state are replayed (vehicle index)")
    p.add_argument("--domain-id", type=int, default=None)
    p.add_argument("--quiet", action="store_true", help="no progress (bag time replayed) on stderr")
    p.set_defaults(func=cmd_replay)


def cmd_replay(args: argparse.Namespace) -> int:
    """Replay and report."""
    from ..bag.writer import BagError  # imported here so that `ccc --help` stays light
    from ..launch.replay import run_replay, write_report
    if not args.rate > 0:
        print(f"ccc replay: --rate {args.rate} must be > 0", file=sys.stderr)
        return 2
    out = args.out or RUNS / f"{time.strftime('%Y%m%d-%H%M%S')}_replay_{args.bag.name}"
    if (out / "metadata.yaml").exists():
        print(f"ccc replay: {out} already holds a bag", file=sys.stderr)
        return 2
    bar: list[Progress] = []     # made at the first call, when the bag's span is known

    def progress(done_s: float, total_s: float) -> None:
        if not bar:
            bar.append(Progress("ccc replay", total_s, "bag s", quiet=args.quiet))
        bar[0].update(done_s)
    try:
        report = run_replay(args.bag, out, args.domain_id if args.domain_id is not None else 1 + os.getpid() % 100,
                            rate=args.rate, calibrate=args.calibrate_h_av, method=args.method,
                            own_gap_is_traffic=args.own_gap_is_traffic, progress=progress, truck=args.truck)
    except (BagError, FileNotFoundError) as exc:
        print(f"ccc replay: {exc}", file=sys.stderr)
        return 2
    finally:
        for b in bar:
            b.close()
    write_report(report, args.report or out / "report.json")
    import json
    print(json.dumps(report, indent=1))
    return 0
