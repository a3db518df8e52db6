"""``ccc bag``: bag tools (info, reindex; record, play and importers register here too)."""
from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path

from ..bag.reader import open_bag
from ..bag.reindex import reindex
from ..bag.writer import BagError


def add_parser(sub) -> None:
    """Add ``bag`` with its sub-commands."""
    p = sub.add_parser("bag", help="record, play, inspect, repair and import bags")
    bsub = p.add_subparsers(dest="bag_command", required=True)
    info = bsub.add_parser("info", help="duration, start/end, per-topic type and count (like ros2 bag info)")
    info.add_argument("bag", type=Path)
    info.set_defaults(func=cmd_info)
    rx = bsub.add_parser("reindex", help="recover a bag whose recorder was killed: rewrite index and metadata")
    rx.add_argument("bag", type=Path)
    rx.set_defaults(func=cmd_reindex)
    for extra in EXTRA_BAG_COMMANDS:
        extra(bsub)


# other modules add sub-commands of ``ccc bag`` by appending a function(bag_subparsers) here
EXTRA_BAG_COMMANDS: list = []


def _fmt_time(ns: int) -> str:
    dt = datetime.datetime.fromtimestamp(ns / 1e9, tz=datetime.timezone.utc)
    return f"{dt:%Y-%m-%d %H:%M:%S.%f} UTC ({ns / 1e9:.3f})"


def cmd_info(args: argparse.Namespace) -> int:
    """Print what a bag holds."""
    try:
        reader = open_bag(args.bag)
    except BagError as exc:
        print(f"ccc bag info: {exc}", file=sys.stderr)
        return 2
    try:
        paths = sorted(Path(args.bag).glob("*.mcap"))
        files = [p.name for p in paths]
        print(f"Files:             {', '.join(files)}")
        print(f"Bag size:          {sum(p.stat().st_size for p in paths) / 1e6:.3f} MB")
        print(f"Storage id:        mcap")
        print(f"Duration:          {reader.duration / 1e9:.3f} s")
        print(f"Start:             {_fmt_time(reader.start_time)}")
        print(f"End:               {_fmt_time(reader.end_time)}")
        print(f"Messages:          {reader.message_count}")
        print("Topic information:")
        for c in sorted(reader.connections, key=lambda c: c.topic):
            print(f"  Topic: {c.topic} | Type: {c.msgtype} | Count: {c.msgcount} | Serialization Format: cdr")
    finally:
        reader.close()
    return 0


def cmd_reindex(args: argparse.Namespace) -> int:
    """Recover a damaged bag."""
    try:
        out = reindex(args.bag)
    except BagError as exc:
        print(f"ccc bag reindex: {exc}", file=sys.stderr)
        return 2
    print(f"{args.bag}: {out['messages']} messages recovered on {len(out['topics'])} topics"
          + (f"; the tail was damaged ({out['damage']})" if out["damage"] else "; no damage found"))
    return 0
from . import bag_tools  # noqa: E402,F401 - registers record, play, plot and the importers
