"""``ccc run``: the scenario through the whole node graph, recorded to a bag, with a summary."""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

from .live_view import add_foxglove_args, check_foxglove_args, foxglove_banner
from .progress import Progress
from ..paths import scenario as shipped_scenario

# Run folders go under the current directory (from a checkout's root: its bags/runs/, as README says);
# the default scenario is the shipped one, from the checkout or the install's share/ccc_ros/ (ccc_ros.paths).
RUNS_DIR = Path("bags") / "runs"


def add_parser(sub) -> None:
    """Add ``run``."""
    p = sub.add_parser("run", help="run a scenario through sim, planning, execution and the recorder",
                       description="Run SCENARIO (default: scenarios/default.yaml, the chapter-4 network) through "
                                   "the node graph as separate processes, record every topic to a rosbag2 MCAP "
                                   "bag and write summary.json next to it.")
    p.add_argument("scenario", nargs="?", type=Path, default=None,
                   help="scenario YAML (default: the shipped scenarios/default.yaml)")
    p.add_argument("--bag", type=Path, default=None,
                   help="bag folder to write (default: bags/runs/<time>_<scenario>)")
    p.add_argument("--realtime", action="store_true", help="run at wall-clock speed instead of lockstep")
    p.add_argument("--duration", type=float, default=None, help="sim seconds to run (default: the scenario's)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default: the scenario's)")
    p.add_argument("--controller", choices=("asmc", "benchmark"), default="asmc",
                   help="execution-level controller (default asmc)")
    p.add_argument("--respawn", action="store_true",
                   help="restart a node that dies (except the sim) instead of stopping the run")
    p.add_argument("--links", choices=("configured", "perception"), default=None,
                   help="V2V links of the truck: as configured in the scenario, or chosen and sized by perception "
                        "(default: the scenario's planning.mode, else configured)")
    p.add_argument("--gains", choices=("configured", "designed"), default=None,
                   help="the planner's gains: as configured in the scenario, or designed by the truck for the links "
                        "it has, with a certificate once a second on planning/certificate and /diagnostics "
                        "(default: the scenario's planning.gains, else configured)")
    p.add_argument("--no-guard", action="store_true", help="disable the execution level's safety guard")
    p.add_argument("--asmc-gains", choices=("tuned", "paper"), default=None,
                   help="ASMC gains: tuned (Gamma_1 = 3e4) or the paper's section 4.2 values (Gamma_1 = 100); "
                        "default: the scenario's execution.gains, else tuned")
    p.add_argument("--engine-braking", action=argparse.BooleanOptionalAction, default=None,
                   help="--no-engine-braking: an engine that cannot brake (engine torque >= 0); default: the "
                        "scenario's execution.engine_braking, else on")
    p.add_argument("--allow-unstable", action="store_true",
                   help="run even if the design check finds the truck's links plant unstable (Theorem 3)")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID (default: an exported ROS_DOMAIN_ID, else a free one); the run refuses a "
                        "domain where another run's nodes are")
    p.add_argument("--discovery", default="localhost", metavar="localhost|subnet|server[=HOST:PORT,...]",
                   help="how the participants find one another: on this host only (default), by multicast on "
                        "the subnet, or through a Fast DDS Discovery Server (alone: started here on a free port "
                        "of 127.0.0.1; with addresses: these servers)")
    p.add_argument("--start-discovery-server", action="store_true",
                   help="with --discovery server=HOST:PORT: also start that (first) server here")
    p.add_argument("--role", default="all", metavar="all|sim|recorder|truck:K[,...]",
                   help="the part of the graph to start here (default all); the other parts run elsewhere on "
                        "the same domain and discovery")
    p.add_argument("--hold-at", default="", metavar="T[,T...]",
                   help="sim times [s] at which the sim stops its own process (SIGSTOP) before publishing that "
                        "step, for a fault injector to act and continue it (ccc_ros.launch.faults); it writes "
                        "each hold to RUN_DIR/sim_hold")
    p.add_argument("--json", action="store_true", help="print the summary as JSON instead of a table")
    p.add_argument("--quiet", action="store_true", help="no progress on stderr (sim time, real-time factor, min gap)")
    p.add_argument("--processes", choices=("node", "truck", "one"), default="node",
                   help="one OS process per node (default, as on a truck), one per truck (its nodes in one "
                        "executor), or the whole graph in one process")
    add_foxglove_args(p)
    p.set_defaults(func=run)


def parse_hold_at(text: str) -> tuple[float, ...]:
    """``--hold-at 3,5.5`` → (3.0, 5.5), sorted; NetworkError naming the value that is not a time >= 0."""
    from ..network import NetworkError
    out = []
    for item in (x.strip() for x in text.split(",")) if text.strip() else ():
        try:
            t = float(item)
        except ValueError:
            t = math.nan
        if not (math.isfinite(t) and t >= 0):
            raise NetworkError(f"--hold-at: {item!r} is not a sim time >= 0 s")
        out.append(t)
    return tuple(sorted(out))


def run(args: argparse.Namespace) -> int:
    """Validate, start the graph, wait, stop, summarise. Exit 0 when the scenario completed."""
    # imported here, not at the top: `ccc --help` must not pay for numpy/scipy (README, Commands)
    from ..bag.summary import format_table, lockstep_exactness, merge_topic_stats, realtime_deadlines, summarize_bag
    from ..bag.writer import BagError
    from ..launch import dds
    from ..launch.graph import (Graph, RunOptions, design_check, execution_options, gain_parameters,
                                planner_parameters, planning_mode, truck_namespaces)
    from ..network import NetworkError, load_network
    if args.scenario is None:
        args.scenario = shipped_scenario("default")
    try:
        network = load_network(args.scenario)
        for truck in network.trucks:
            planner_parameters(network, slots=planning_mode(network, args.links) == "perception", truck=truck.index)
        execution_options(network, args.asmc_gains, args.engine_braking)
        gain_parameters(network, args.gains)
        if args.duration is not None and not args.duration > 0:
            raise NetworkError(f"--duration: {args.duration} must be > 0")
        if args.seed is not None and args.seed < 0:
            raise NetworkError(f"--seed: {args.seed} must be >= 0")
        if args.domain_id is not None and not 0 <= args.domain_id <= 101:
            raise NetworkError(f"--domain-id: {args.domain_id} must be in 0..101")
        check_foxglove_args(args, NetworkError)
        hold_at = parse_hold_at(args.hold_at)
        discovery = dds.parse_discovery(args.discovery, args.start_discovery_server)
        roles = dds.parse_roles(args.role, list(truck_namespaces(network)))
        if roles != dds.parse_roles("all", list(truck_namespaces(network))) and network.security.sign:
            raise NetworkError(f"--role {args.role}: {args.scenario} signs its BSMs, and each part would make its "
                               "own PKI; run the signed scenario as one part")
        design = design_check(network, args.scenario, args.links, args.allow_unstable)
    except (NetworkError, dds.DiscoveryError) as exc:
        print(f"ccc run: {exc}", file=sys.stderr)
        return 2
    run_dir = args.bag or RUNS_DIR / f"{time.strftime('%Y%m%d-%H%M%S')}_{Path(args.scenario).stem}"
    if (run_dir / "metadata.yaml").exists() or any(run_dir.glob("*.mcap")):
        print(f"ccc run: {run_dir} already holds a bag; choose another --bag", file=sys.stderr)
        return 2
    run_dir.mkdir(parents=True, exist_ok=True)
    opts = RunOptions(scenario=Path(args.scenario), run_dir=run_dir, realtime=args.realtime,
                      duration=args.duration, seed=args.seed, controller=args.controller,
                      asmc_gains=args.asmc_gains, engine_braking=args.engine_braking,
                      domain_id=args.domain_id, guard=not args.no_guard, respawn=args.respawn, links=args.links,
                      gains=args.gains,
                      allow_unstable=args.allow_unstable, foxglove_port=args.foxglove,
                      foxglove_host=args.foxglove_host, processes=args.processes, discovery=discovery,
                      roles=roles, hold_at=hold_at)
    try:
        graph = Graph(network, opts, design)
        graph.start()
    except (FileNotFoundError, dds.DiscoveryError, dds.DomainBusyError) as exc:
        print(f"ccc run: {exc}", file=sys.stderr)
        return 2
    print(f"ccc run: {args.scenario} → {run_dir} (ROS_DOMAIN_ID={graph.domain_id}, "
          f"{graph.discovery.describe()} discovery, {'real time' if args.realtime else 'lockstep'}"
          f"{', part ' + ','.join(sorted(roles)) if graph.split() else ''})", file=sys.stderr, flush=True)
    if args.foxglove is not None:
        banner = foxglove_banner(args.foxglove_host, args.foxglove, run_dir / "logs" / "foxglove_node.log")
        print(f"ccc run: {banner}", file=sys.stderr, flush=True)
    bar = Progress("ccc run", args.duration or network.duration, "sim s", quiet=args.quiet or "sim" not in roles)
    result = graph.run(on_poll=lambda: show_progress(bar, graph.progress()))
    show_progress(bar, graph.progress())
    bar.close()
    for message in result.messages:
        print(f"ccc run: {message}", file=sys.stderr)
    summary: dict = {"scenario": str(args.scenario), "bag": str(run_dir), "completed": result.completed,
                     "interrupted": result.interrupted, "failed_nodes": result.failed,
                     "respawned": result.respawned, "dead_nodes": result.dead}
    summary["design_check"] = design.as_dict() if design is not None else None
    if not network.trucks:
        summary["sim_only"] = "the scenario has no CCC truck: the sim ran alone, recorded (no truck metrics)"
    elif len(network.trucks) > 1:
        for i, check in design.per_truck.items():
            if f"truck:{i}" in roles:       # a part of a split graph reports the trucks it runs
                summary.setdefault("trucks", {}).setdefault(str(i), {})["design_check"] = check.as_dict()
    if "recorder" in roles:
        try:
            summary |= summarize_bag(run_dir)
        except BagError as exc:
            print(f"ccc run: {exc}", file=sys.stderr)
            summary["bag_error"] = str(exc)
    topics, sim = merge_topic_stats(run_dir / "stats")
    summary["realtime_factor"] = sim.get("realtime_factor")
    summary["wall_time_s"] = sim.get("wall_time_s")
    summary["channel"] = sim.get("channel")
    summary["dds"] = dds_summary(graph, sim, topics)
    perceived = planning_mode(network, args.links) == "perception"
    mine = [(i, ns) for i, ns in truck_namespaces(network).items() if f"truck:{i}" in roles]
    for k, (i, ns) in enumerate(mine):
        block = lockstep_exactness(run_dir / "stats", perceived, ns) if not args.realtime else \
            realtime_deadlines(run_dir / "stats", ns)
        key = "realtime" if args.realtime else "lockstep"
        if k == 0:
            summary[key] = block
        summary.setdefault("trucks", {}).setdefault(str(i), {})[key] = block
    summary["topics"] = topics
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(summary, indent=2) if args.json else format_table(summary))
    if result.failed:
        return 1
    if result.interrupted:
        return 130
    return 1 if summary.get("collision") else 0   # a collision is a safety failure (README: exit codes)


def dds_summary(graph, sim: dict, topics: dict) -> dict:
    """What this launcher ran and heard: its domain, discovery, roles and processes; per topic what its own
    nodes received (their stats files; ``topics`` has
    the full counts); and how long the graph took from the first process
    start to the sim's first step (``startup_s``: process start-up, discovery until every subscriber the sim
    waits for is matched, and the sim's 0.5 s settle), when this part runs the sim; ``started_at``: that
    first start, in seconds since the epoch (as the nodes' log lines are stamped)."""
    timing = graph.timing
    startup = None
    if "sim_exited" in timing and sim.get("wall_time_s") is not None:
        startup = timing["sim_exited"] - timing["started"] - sim["wall_time_s"]
    return {"domain_id": graph.domain_id, "discovery": graph.discovery.describe(),
            "roles": sorted(graph.roles()), "split": graph.split(),
            "ran": [k for _, nodes in graph.part_groups() for k, *_ in nodes],
            "processes": len(graph.part_groups()),
            "heard": {t: v["received"] for t, v in topics.items() if v["received"]},
            "started_at": timing.get("started_at"), "startup_s": startup}


def show_progress(bar: Progress, progress: dict | None) -> None:
    """Put the sim's latest ``progress`` (its stats file, :meth:`Graph.progress`) on the bar."""
    if not progress:
        return
    t, wall, gap = progress["sim_time_s"], progress["wall_time_s"], progress["min_gap_m"]
    note = f"x{t / wall:.2f} real time" if wall > 0 else ""
    if gap is not None:
        note += f", min gap {gap:.2f} m"
    bar.update(t, note.lstrip(", "))
