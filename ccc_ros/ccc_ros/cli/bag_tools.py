"""``ccc bag record | play | plot | import-spmd | import-openacc | import-road-experiment`` (registered in cli/bag.py).

    ccc bag record [TOPICS...] --out DIR [--duration S] [--use-sim-time]   record until Ctrl-C (or S seconds)
    ccc bag play BAG [--rate R] [--start S] [--topics T...] [--loop] [--clock] [--foxglove [PORT]]
    ccc bag plot BAG --out FILE.png
    ccc bag import-spmd CSV... --out DIR [--rx-device N] [--file-id N] [--skip-bad] [--ego-tx N]
    ccc bag import-openacc CSV --ego K [--broadcasters J,...] --out DIR [--skip-bad]
    ccc bag import-road-experiment FILE.mat --ego K [--broadcasters J,...] --out DIR [--skip-bad]

Every error (bad input, unreadable bag, unknown type) prints one line naming the file (line/column where known)
to stderr and exits with code 2; an import that fails leaves no bag behind. An importer refuses a physically
impossible sample (ccc_ros.io.validation) the same way; with --skip-bad it drops it and the summary's ``skipped``
counts it by reason. A jump of the along-road tracker's road_position alone (our value, not the file's) is always
dropped, counted as ``derived_position_jump`` and noted in one line on stderr. See docs/bags.md.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
from pathlib import Path

from .live_view import add_foxglove_args, check_foxglove_args, foxglove_banner, start_foxglove_node, stop_process

FOXGLOVE_WAIT_S = 10.0   # [s] bag play --foxglove waits this long at most for the view's subscriptions

# The bag, node and importer modules (numpy, mcap, rclpy) are imported inside each command, so that
# `ccc --help` does not load them.


def _ids(text: str) -> list[int]:
    try:
        out = [int(x) for x in text.replace(" ", "").split(",") if x]
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: expected vehicle numbers like 1,2,3") from None
    if not out:
        raise argparse.ArgumentTypeError("expected at least one vehicle number")
    return out


def _fail(cmd: str, exc: Exception) -> int:
    text = str(exc)
    if "cannot open bag" in text and "magic" in text.lower():
        text += " - a truncated or damaged MCAP; 'ccc bag reindex BAG' recovers its complete chunks"
    print(f"ccc bag {cmd}: error: {text}", file=sys.stderr)
    return 2


def _domain(args) -> None:
    from ..bag.writer import BagError
    if getattr(args, "domain_id", None) is not None:
        if not 0 <= args.domain_id <= 101:
            raise BagError(f"--domain-id {args.domain_id}: must be in 0..101")
        os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)


def _add_play_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("bag", type=Path, help="bag folder (metadata.yaml + .mcap)")
    p.add_argument("--rate", type=float, default=1.0, help="playback speed factor (default 1)")
    p.add_argument("--start", type=float, default=0.0, metavar="S", help="skip the first S seconds of the bag")
    p.add_argument("--topics", nargs="+", default=None, metavar="TOPIC", help="play only these topics")
    p.add_argument("--loop", action="store_true", help="play again from the start at the end, until Ctrl-C")
    p.add_argument("--clock", action="store_true",
                   help="publish /clock with the bag time (for nodes with use_sim_time); the bag's own /clock is "
                        "then not replayed")
    p.add_argument("--clock-hz", type=float, default=100.0, help="/clock rate between messages (default 100)")
    p.add_argument("--wait-subscribers", type=float, default=None, metavar="TIMEOUT_S",
                   help="before playing, wait up to TIMEOUT_S until every topic has a subscriber")
    p.add_argument("--expect", nargs="+", default=[], metavar="TOPIC=N",
                   help="with --wait-subscribers: wait for N subscribers on TOPIC (default 1 per topic)")
    p.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: the environment's)")
    add_foxglove_args(p)
    p.set_defaults(func=cmd_play)


def build_play_parser() -> argparse.ArgumentParser:
    """The ``play`` arguments as a stand-alone parser (for the player_node executable)."""
    p = argparse.ArgumentParser(prog="player_node", description="play a rosbag2 bag (ccc bag play)")
    _add_play_args(p)
    return p


def add_bag_tools(bsub) -> None:
    """Add record, play, plot and the importers to ``ccc bag``."""
    r = bsub.add_parser("record", help="record topics to a bag until Ctrl-C (the recorder node, in-process)")
    r.add_argument("topics", nargs="*", help="topics to record (default: every topic with a publisher)")
    r.add_argument("--out", type=Path, required=True, metavar="DIR", help="bag folder to write (must not hold a bag)")
    r.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S wall seconds")
    r.add_argument("--use-sim-time", action="store_true", help="stamp messages with /clock time (log time)")
    r.add_argument("--exclude", nargs="+", default=None, metavar="TOPIC",
                   help="topics never to record (default /rosout /parameter_events)")
    r.add_argument("--domain-id", type=int, default=None, help="ROS_DOMAIN_ID (default: the environment's)")
    r.set_defaults(func=cmd_record)

    p = bsub.add_parser("play", help="republish a bag with its recorded timing (like ros2 bag play)")
    _add_play_args(p)

    pl = bsub.add_parser("plot", help="speeds, gaps, accelerations and perception outputs over time (PNG)")
    pl.add_argument("bag", type=Path)
    pl.add_argument("--out", type=Path, required=True, metavar="FILE.png")
    pl.add_argument("--truck", type=int, default=None, metavar="INDEX",
                    help="the truck to show in a many-truck bag (vehicle index; default the first)")
    pl.set_defaults(func=cmd_plot)

    s = bsub.add_parser("import-spmd", help="UMTRI Safety Pilot BSM CSV files -> /v2x/bsm")
    s.add_argument("csv", nargs="+", type=Path, help="SPMD BSM CSV file(s), with or without a header row")
    s.add_argument("--out", type=Path, required=True, metavar="DIR")
    s.add_argument("--rx-device", type=_ids, default=None, metavar="N[,N...]", help="keep only these receivers")
    s.add_argument("--file-id", type=_ids, default=None, metavar="N[,N...]", help="keep only these trips")
    s.add_argument("--skip-bad", action="store_true",
                   help="skip (and count by reason) malformed or impossible rows instead of failing")
    s.add_argument("--ego-tx", type=int, default=None, metavar="N",
                   help="TxDevice whose own BSMs are the ego's GNSS trail for road_position (default: the "
                        "RxDevice, when its own BSMs are in the file)")
    _quiet_argument(s)
    s.set_defaults(func=cmd_import_spmd)

    o = bsub.add_parser("import-openacc", help="OpenACC platoon CSV, observer K -> state, radar, BSMs")
    o.add_argument("csv", type=Path)
    _case_arguments(o, "every present vehicle ahead of K")
    _quiet_argument(o)
    o.set_defaults(func=cmd_import_openacc)

    m = bsub.add_parser("import-road-experiment", help="ccc road-experiment .mat, observer K -> state, radar, BSMs")
    m.add_argument("mat", type=Path)
    _case_arguments(m, "every vehicle ahead of K")
    _quiet_argument(m)
    m.set_defaults(func=cmd_import_road_experiment)


def _quiet_argument(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true",
                   help=f"no progress on stderr (shown for imports of {PROGRESS_MIN_MESSAGES} messages or more)")


def _case_arguments(p: argparse.ArgumentParser, default_broadcasters: str) -> None:
    """--ego K, --broadcasters J,... and --out DIR of the platoon-file importers."""
    p.add_argument("--ego", type=int, required=True, metavar="K", help="observer vehicle (1 = leader)")
    p.add_argument("--broadcasters", type=_ids, default=None, metavar="J,...",
                   help=f"vehicles whose BSMs are heard (default: {default_broadcasters})")
    p.add_argument("--out", type=Path, required=True, metavar="DIR")
    p.add_argument("--skip-bad", action="store_true",
                   help="skip (and count by reason) malformed rows and impossible samples instead of failing")


# ---- record ----------------------------------------------------------------------------------------------------
def cmd_record(args: argparse.Namespace) -> int:
    """Run the recorder node in this process until Ctrl-C / SIGTERM / --duration; the bag is then closed."""
    from ..bag.writer import BagError
    out = Path(args.out)
    try:
        _domain(args)
        if (out / "metadata.yaml").exists() or (out.is_dir() and any(out.glob("*.mcap"))):
            raise BagError(f"{out}: already holds a bag; choose another --out")
        if args.duration is not None and not args.duration > 0:
            raise BagError(f"--duration {args.duration}: must be > 0")
        bad = [t for t in args.topics if not t.startswith("/")]
        if bad:
            raise BagError(f"topic names must be absolute (start with '/'): {', '.join(bad)}")
    except BagError as exc:
        return _fail("record", exc)
    from ..nodes.common import run_node
    ros_args = ["ccc_bag_record", "--ros-args", "-p", f"output:={out}"]
    if args.topics:
        ros_args += ["-p", f"topics:=[{','.join(args.topics)}]"]
    if args.exclude:
        ros_args += ["-p", f"exclude:=[{','.join(args.exclude)}]"]
    if args.use_sim_time:
        ros_args += ["-p", "use_sim_time:=true"]
    holder = {}

    def factory():
        from rclpy.clock import Clock, ClockType

        from ..nodes.recorder_node import RecorderNode
        node = RecorderNode()
        holder["node"] = node
        if args.duration is not None:
            node.create_timer(args.duration, lambda: setattr(node, "done", True),
                              clock=Clock(clock_type=ClockType.STEADY_TIME))
        return node
    print(f"ccc bag record: recording {'every topic' if not args.topics else ' '.join(args.topics)} → {out} "
          f"(ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}; Ctrl-C to stop)", file=sys.stderr)
    try:
        code = run_node(factory, ros_args)
    except BagError as exc:
        return _fail("record", exc)
    node = holder.get("node")
    if node is not None:
        counts = {t: i["count"] for t, i in node.bag.topics.items()}
        print(json.dumps({"bag": str(out), "messages": counts}))
    return code


# ---- play ------------------------------------------------------------------------------------------------------
def cmd_play(args: argparse.Namespace) -> int:
    """Play a bag (see ccc_ros.bag.player)."""
    from ..bag.player import run_player
    from ..bag.writer import BagError
    from ..nodes.common import parse_topic_counts
    viewer = None
    wait = args.wait_subscribers
    try:
        _domain(args)
        check_foxglove_args(args)
        if args.foxglove is not None:
            log = Path(tempfile.gettempdir()) / f"ccc_bag_play_foxglove_{os.getpid()}.log"
            viewer = start_foxglove_node(args.foxglove_host, args.foxglove, log, use_sim_time=args.clock)
            print(f"ccc bag play: {foxglove_banner(args.foxglove_host, args.foxglove, log)}", file=sys.stderr,
                  flush=True)
            # the view subscribes to every topic: play once it has (or after the wait), so it misses nothing
            wait = FOXGLOVE_WAIT_S if wait is None else wait
        stats = run_player(args.bag, rate=args.rate, start_s=args.start, topics=args.topics, loop=args.loop,
                           clock=args.clock, clock_hz=args.clock_hz,
                           wait_subscribers=wait is not None,
                           wait_timeout_s=wait or 0.0,
                           expect=parse_topic_counts("--expect", args.expect))
    except (BagError, ValueError, FileNotFoundError) as exc:
        return _fail("play", exc)
    finally:
        if viewer is not None:
            stop_process(viewer)
    print(json.dumps(stats.as_dict()))
    return 0


# ---- plot ------------------------------------------------------------------------------------------------------
def cmd_plot(args: argparse.Namespace) -> int:
    from ..bag.plot import plot_bag
    from ..bag.writer import BagError
    try:
        info = plot_bag(args.bag, args.out, args.truck)
    except BagError as exc:
        return _fail("plot", exc)
    print(json.dumps(info))
    return 0


# ---- importers -------------------------------------------------------------------------------------------------
PROGRESS_MIN_MESSAGES = 20000   # smaller imports take a second or two: no progress for them


def _run_import(name: str, fn, *a, quiet: bool = False, **kw) -> int:
    from ..bag.importers import BagImportError
    from ..bag.writer import BagError
    from ..io.records import DataError
    from .progress import Progress
    bar: list[Progress] = []       # made at the first call, when the number of messages is known

    def progress(written: int, total: int) -> None:
        if not bar:
            bar.append(Progress(f"ccc bag {name}", total, "messages", decimals=0,
                                quiet=quiet or total < PROGRESS_MIN_MESSAGES))
        bar[0].update(written)
    try:
        res = fn(*a, progress=progress, **kw)
    except (BagImportError, BagError, DataError) as exc:
        return _fail(name, exc)
    finally:
        for b in bar:
            b.close()
    d = res.as_dict()
    print(json.dumps(d))
    for note in res.notes:
        print(f"ccc bag {name}: {note}", file=sys.stderr)
    from ..io.validation import DERIVED_JUMP
    bad = {k: n for k, n in res.skipped.items() if k != DERIVED_JUMP}
    if bad:   # what --skip-bad dropped (a derived jump has its note above)
        reasons = ", ".join(f"{k} {n}" for k, n in sorted(bad.items()))
        first = next((e for e in res.errors if not e.startswith(DERIVED_JUMP)), "")
        print(f"ccc bag {name}: skipped {sum(bad.values())} sample(s) ({reasons}); first: {first}",
              file=sys.stderr)
    return 0


def cmd_import_spmd(args: argparse.Namespace) -> int:
    from ..bag.importers import import_spmd
    return _run_import("import-spmd", import_spmd, args.csv, args.out, rx_device=args.rx_device,
                       file_id=args.file_id, skip_bad=args.skip_bad, ego_tx=args.ego_tx, quiet=args.quiet)


def cmd_import_openacc(args: argparse.Namespace) -> int:
    from ..bag.importers import import_openacc
    return _run_import("import-openacc", import_openacc, args.csv, args.out, ego=args.ego,
                       broadcasters=args.broadcasters, skip_bad=args.skip_bad, quiet=args.quiet)


def cmd_import_road_experiment(args: argparse.Namespace) -> int:
    from ..bag.importers import import_road_experiment
    return _run_import("import-road-experiment", import_road_experiment, args.mat, args.out, ego=args.ego,
                       broadcasters=args.broadcasters, skip_bad=args.skip_bad, quiet=args.quiet)


def _register() -> None:
    from .bag import EXTRA_BAG_COMMANDS
    if add_bag_tools not in EXTRA_BAG_COMMANDS:
        EXTRA_BAG_COMMANDS.append(add_bag_tools)


_register()
