"""``ccc bag``: bag tools (info, reindex; record, play and importers register here too)."""
from __future__ import annotations

import argparse
import datetime
import sys
from pathlib import Path


def add_parser(sub) -> None:
    """Add ``bag`` with its sub-commands."""
    p = sub.add_parser("bag", help="record, play, inspect, repair and import bags")
    bsub = p.add_subparsers(dest="bag_command", required=True)
    info = bsub.add_parser("info", help="duration, start/end, per-topic type and count (like ros2 bag info)")
    info.add_argument("bag", type=Path)
    info.add_argument("--json", action="store_true",
                      help="print one JSON object (files, size, duration, start/end, per-topic type and count)")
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


def bag_info(bag: Path) -> dict:
    """What a bag holds, as ``ccc bag info --json`` prints it (times in ns since the epoch, size in bytes)."""
    from ..bag.reader import open_bag  # imported here so that `ccc --help` stays light
    reader = open_bag(bag)
    try:
        paths = sorted(Path(bag).glob("*.mcap"))
        return {"bag": str(bag), "files": [p.name for p in paths], "size_bytes": sum(p.stat().st_size for p in paths),
                "storage_identifier": "mcap", "duration_s": reader.duration / 1e9,
                "start_time_ns": reader.start_time, "end_time_ns": reader.end_time,
                "message_count": reader.message_count,
                "topics": [{"topic": c.topic, "type": c.msgtype, "count": c.msgcount, "serialization_format": "cdr"}
                           for c in sorted(reader.connections, key=lambda c: c.topic)]}
    finally:
        reader.close()


def cmd_info(args: argparse.Namespace) -> int:
    """Print what a bag holds: the table of ``ros2 bag info``, or with ``--json`` the dict of :func:`bag_info`."""
    import json

    from ..bag.writer import BagError
    try:
        info = bag_info(args.bag)
    except BagError as exc:
        print(f"ccc bag info: {exc}", file=sys.stderr)
        return 2
    if args.json:
        print(json.dumps(info, indent=2))
        return 0
    print(f"Files:             {', '.join(info['files'])}")
    print(f"Bag size:          {info['size_bytes'] / 1e6:.3f} MB")
    print(f"Storage id:        {info['storage_identifier']}")
    print(f"Duration:          {info['duration_s']:.3f} s")
    print(f"Start:             {_fmt_time(info['start_time_ns'])}")
    print(f"End:               {_fmt_time(info['end_time_ns'])}")
    print(f"Messages:          {info['message_count']}")
    print("Topic information:")
    for t in info["topics"]:
        print(f"  Topic: {t['topic']} | Type: {t['type']} | Count: {t['count']} | "
              f"Serialization Format: {t['serialization_format']}")
    return 0


def cmd_reindex(args: argparse.Namespace) -> int:
    """Recover a damaged bag."""
    from ..bag.reindex import reindex
    from ..bag.writer import BagError
    try:
        out = reindex(args.bag)
    except BagError as exc:
        print(f"ccc bag reindex: {exc}", file=sys.stderr)
        return 2
    print(f"{args.bag}: {out['messages']} messages recovered on {len(out['topics'])} topics"
          + (f"; the tail was damaged ({out['damage']})" if out["damage"] else "; no damage found"))
    return 0
from . import bag_tools  # noqa: E402,F401 - registers record, play, plot and the importers
