"""Benchmark of the graph (issues 2, 26): lockstep real-time factor of the default scenario and the BSM path
latency (sim publish → planning receive, DDS source → reception timestamps) next to a raw rclpy pub/sub baseline of
the same message type between two processes, measured in the same invocation; then the same run once per node
executor (CCC_EXECUTOR=events, the default, and single, the Python one): wall time and CPU time of the whole
graph, and their ratio.

The lockstep hops: a two-process rclpy ping-pong of a VehicleState (reliable, the graph's executor)
spun as the nodes are (:func:`ccc_ros.nodes.common.spin_slice`) gives the round-trip time; one lockstep step is three messages in series (state → plan → command), 1.5 round
trips, so the floor is step / (1.5 × RTT) sim s per wall s. Then the default scenario with every node in its own
process (``--processes node``) and in one (``--processes one``), with the nodes' wall-clock marks on
(CCC_HOP_TRACE=1, :class:`ccc_ros.nodes.common.HopTrace`): the median of each hop of a step, from the sim's state
publish to the sim's next state publish, and the factor against the floor.

Usage: . tools/env.sh && python benchmarks/bench_graph.py [--duration S] [--only-hops]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]

PUBLISHER = textwrap.dedent("""
    import sys, time, rclpy
    from ccc_msgs.msg import BasicSafetyMessage
    from ccc_ros.nodes.qos import QOS_BSM
    rclpy.init()
    node = rclpy.create_node("baseline_pub")
    pub = node.create_publisher(BasicSafetyMessage, "/bench/bsm", QOS_BSM)
    while pub.get_subscription_count() < 1:
        rclpy.spin_once(node, timeout_sec=0.05)
    time.sleep(0.5)
    for k in range(int(sys.argv[1])):
        pub.publish(BasicSafetyMessage(temporary_id=1, msg_count=k % 128, speed=20.0))
        time.sleep(0.01)
    time.sleep(0.5)
""")


def baseline(n: int, domain: int) -> dict:
    """Raw rclpy: a publisher process at 100 Hz, this process subscribes and reads the DDS timestamps."""
    import rclpy
    from ccc_msgs.msg import BasicSafetyMessage
    from ccc_ros.nodes.qos import QOS_BSM
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("baseline_sub", context=ctx)
    lat = []
    node.create_subscription(BasicSafetyMessage, "/bench/bsm",
                             lambda m, info: lat.append(info["received_timestamp"] - info["source_timestamp"]),
                             QOS_BSM)
    proc = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(n)], env=env)
    ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    deadline = time.monotonic() + 60
    while proc.poll() is None and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    ms = np.asarray(lat) * 1e-6
    return {"n": int(ms.size), "p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)),
            "max": float(ms.max())}


PONG = textwrap.dedent("""
    import sys, rclpy
    from ccc_msgs.msg import VehicleState
    from ccc_ros.nodes.common import make_executor, spin_slice
    from ccc_ros.nodes.qos import QOS_SENSOR
    rclpy.init()
    node = rclpy.create_node("pingpong_echo")
    pub = node.create_publisher(VehicleState, "/bench/pong", QOS_SENSOR)
    left = [int(sys.argv[1])]
    def echo(msg):
        pub.publish(msg)
        left[0] -= 1
    node.create_subscription(VehicleState, "/bench/ping", echo, QOS_SENSOR)
    ex = make_executor()
    ex.add_node(node)
    while left[0] > 0 and rclpy.ok():
        spin_slice(ex)
    pub.wait_for_all_acked(rclpy.duration.Duration(seconds=1.0))
""")


def pingpong(n: int, domain: int) -> dict:
    """Round trips of a VehicleState between this process and an echo process (reliable QoS, the executor and
    the spin loop of the graph's nodes): p50 / p99 of the round-trip time [ms], after 200 warm-up trips."""
    import rclpy
    from ccc_msgs.msg import VehicleState
    from ccc_ros.nodes.common import make_executor, spin_slice, to_time
    from ccc_ros.nodes.qos import QOS_SENSOR
    warm = 200
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=domain)
    node = rclpy.create_node("pingpong_ping", context=ctx)
    pub = node.create_publisher(VehicleState, "/bench/ping", QOS_SENSOR)
    rtt, sent = [], [0.0]

    def ping(k: int) -> None:
        sent[0] = time.monotonic()
        pub.publish(VehicleState(header=Header(stamp=to_time(0.02 * k)), position=float(k)))

    def on_pong(msg) -> None:
        k = int(msg.position)
        if k >= warm:
            rtt.append(time.monotonic() - sent[0])
        if k + 1 < n + warm:
            ping(k + 1)
    from std_msgs.msg import Header
    node.create_subscription(VehicleState, "/bench/pong", on_pong, QOS_SENSOR)
    proc = subprocess.Popen([sys.executable, "-c", PONG, str(n + warm)], env=env)
    ex = make_executor(context=ctx)
    ex.add_node(node)
    deadline = time.monotonic() + 60
    while (pub.get_subscription_count() < 1 or node.count_publishers("/bench/pong") < 1) and \
            time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.05)
    time.sleep(0.5)        # let both readers match both writers before the first ping
    ping(0)
    while len(rtt) < n and proc.poll() is None and time.monotonic() < deadline:
        spin_slice(ex)
    proc.wait(timeout=10)
    node.destroy_node()
    rclpy.shutdown(context=ctx)
    ms = np.asarray(rtt) * 1e3
    return {"n": int(ms.size), "p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99))}


# (node's hops file, event) of each mark of one lockstep step, in the order the step passes them
STEP_MARKS = (("sim_node", "state_published"), ("planning_node", "state_received"),
              ("planning_node", "plan_published"), ("execution_node", "plan_received"),
              ("execution_node", "command_published"), ("sim_node", "command_received"),
              ("sim_node", "advanced+1"), ("sim_node", "state_published+1"))


def hop_table(stats: Path, step_ns: int = 20_000_000) -> dict:
    """The median wall time [ms] between consecutive marks of a step (STEP_MARKS; "+1": of the next step's
    stamp), over every stamp with all marks; also the mean of the whole step."""
    marks, cpu_s = {}, {}
    for node in ("sim_node", "perception_node", "planning_node", "execution_node", "recorder_node"):
        data = json.loads((stats / f"{node}.hops.json").read_text())
        cpu = data.pop("cpu_s")
        cpu_s[node] = cpu[-1] - cpu[0]
        for event, pairs in data.items():
            first = {}
            for stamp, wall in pairs:
                first.setdefault(stamp, wall)
            marks[(node, event)] = first
    columns = []
    for node, event in STEP_MARKS:
        base, _, shift = event.partition("+")
        col = marks[(node, base)]
        columns.append({s - step_ns * int(shift or 0): w for s, w in col.items()} if shift else col)
    stamps = sorted(set.intersection(*(set(c) for c in columns)))
    walls = np.array([[c[s] for c in columns] for s in stamps], dtype=float) * 1e-6
    hops = np.diff(walls, axis=1)
    names = [f"{a[0].split('_')[0]} {a[1]} -> {b[0].split('_')[0]} {b[1]}" for a, b in zip(STEP_MARKS, STEP_MARKS[1:])]
    return {"n": len(stamps), "hops": {k: float(v) for k, v in zip(names, np.median(hops, axis=0))},
            "step_mean_ms": float((walls[:, -1] - walls[:, 0]).mean()),
            # CPU of each process between its first and its newest mark, per step
            "cpu_ms_per_step": {k: 1e3 * v / len(stamps) for k, v in cpu_s.items()},
            "step_p50_ms": float(np.median(walls[:, -1] - walls[:, 0]))}


def traced_run(duration: float, processes: str, domain: int, bag: Path | None = None) -> dict:
    """The default scenario in lockstep with the hop marks on: the run's summary and its hop table."""
    with tempfile.TemporaryDirectory() as tmp:
        out = bag or Path(tmp) / "b"
        proc = subprocess.run([str(REPO / "ccc"), "run", "--duration", str(duration), "--bag", str(out),
                               "--domain-id", str(domain), "--processes", processes, "--json"],
                              capture_output=True, text=True, env=dict(os.environ, CCC_HOP_TRACE="1"))
        if proc.returncode != 0:
            raise SystemExit(f"--processes {processes}: ccc run failed:\n{proc.stderr[-2000:]}")
        return {"summary": json.loads(proc.stdout), "table": hop_table(out / "stats")}


def print_hops(duration: float, domain: int) -> None:
    """Ping-pong floor, then the hop tables of ``--processes node`` and ``one`` and their ratio to the floor."""
    load = os.getloadavg()
    pp = pingpong(2000, domain)
    step = 0.02
    floor = step / (1.5 * pp["p50"] * 1e-3)
    runs = {p: traced_run(duration, p, 1 + (domain + 11 + k) % 100) for k, p in enumerate(("node", "one"))}
    print(f"load average before: {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}; after: "
          + " ".join(f"{x:.2f}" for x in os.getloadavg()))
    print(f"rclpy ping-pong, 2 processes, VehicleState reliable: RTT p50 {pp['p50']:.3f} ms, p99 {pp['p99']:.3f} ms "
          f"(n {pp['n']}); floor = {step * 1e3:.0f} ms / (1.5 x RTT) = {floor:.1f} sim s per wall s "
          f"(one round trip per step: {step / (pp['p50'] * 1e-3):.1f})")
    names = list(next(iter(runs.values()))["table"]["hops"])
    print(f"{'hop, median [ms]':<58}" + "".join(f"{'--processes ' + p:>18}" for p in runs))
    for name in names:
        print(f"{name:<58}" + "".join(f"{r['table']['hops'][name]:>18.3f}" for r in runs.values()))
    for node in next(iter(runs.values()))["table"]["cpu_ms_per_step"]:
        print(f"{'CPU of ' + node + ' per step [ms]':<58}"
              + "".join(f"{r['table']['cpu_ms_per_step'][node]:>18.3f}" for r in runs.values()))
    for key, label in (("step_p50_ms", "whole step, median [ms]"), ("step_mean_ms", "whole step, mean [ms]")):
        print(f"{label:<58}" + "".join(f"{r['table'][key]:>18.3f}" for r in runs.values()))
    print(f"{'real-time factor [sim s / wall s]':<58}"
          + "".join(f"{r['summary']['realtime_factor']:>18.2f}" for r in runs.values()))
    print(f"{'ratio to the ping-pong floor':<58}"
          + "".join(f"{r['summary']['realtime_factor'] / floor:>18.2f}" for r in runs.values()))
    print(f"{'lockstep exact':<58}" + "".join(f"{str(r['summary']['lockstep']['exact']):>18}" for r in runs.values()))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=60.0, help="sim seconds of the default scenario")
    ap.add_argument("--only-hops", action="store_true", help="only the ping-pong floor and the hop tables")
    args = ap.parse_args()
    domain = 1 + os.getpid() % 100
    print_hops(args.duration, domain)
    if args.only_hops:
        return 0
    base = baseline(1000, domain)
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "run"
        proc = subprocess.run([str(REPO / "ccc"), "run", "--duration", str(args.duration), "--bag", str(bag),
                               "--domain-id", str(1 + (domain + 37) % 100), "--json"],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            print(proc.stderr, file=sys.stderr)
            return 1
        summary = json.loads(proc.stdout)
        planning = json.loads((bag / "stats" / "planning_node.json").read_text())
    runs = {name: executor_run(args.duration, name, 1 + (domain + 53 + k) % 100)
            for k, name in enumerate(("events", "single"))}
    graph = planning["bsm_transport_latency_ms"]
    print(f"lockstep real-time factor, default scenario, {args.duration:.0f} s: "
          f"{summary['realtime_factor']:.2f} sim s per wall s ({summary['wall_time_s']:.1f} s wall)")
    print(f"{'BSM latency [ms]':<28}{'n':>7}{'p50':>9}{'p99':>9}{'max':>9}")
    for name, row in (("raw rclpy pub/sub", base), ("graph: sim -> planning", graph)):
        print(f"{name:<28}{row['n']:>7}{row['p50']:>9.3f}{row['p99']:>9.3f}{row['max']:>9.3f}")
    print(f"ratio graph/raw (p50): {graph['p50'] / base['p50']:.2f}")
    print(f"{'executor':<10}{'wall [s]':>10}{'CPU [s]':>10}  summary")
    for name, r in runs.items():
        print(f"{name:<10}{r['wall_s']:>10.1f}{r['cpu_s']:>10.1f}  min gap {r['min_gap_m']:.6f} m, "
              f"RMS tracking {r['tracking_rms_gap_m']:.6f} m")
    ev, py = runs["events"], runs["single"]
    same = ev["min_gap_m"] == py["min_gap_m"] and ev["tracking_rms_gap_m"] == py["tracking_rms_gap_m"]
    print(f"ratio events/single: wall {ev['wall_s'] / py['wall_s']:.2f}, CPU {ev['cpu_s'] / py['cpu_s']:.2f}; "
          f"same summary: {same}")
    return 0


def executor_run(duration: float, executor: str, domain: int) -> dict:
    """The default scenario in lockstep with every node on ``executor``: wall and CPU time of the graph."""
    import resource
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    with tempfile.TemporaryDirectory() as tmp:
        proc = subprocess.run([str(REPO / "ccc"), "run", "--duration", str(duration), "--bag", str(Path(tmp) / "b"),
                               "--domain-id", str(domain), "--json"], capture_output=True, text=True,
                              env=dict(os.environ, CCC_EXECUTOR=executor))
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"CCC_EXECUTOR={executor}: ccc run failed:\n{proc.stderr[-2000:]}")
    summary = json.loads(proc.stdout)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall_s": wall, "cpu_s": cpu, "min_gap_m": summary["min_gap_m"],
            "tracking_rms_gap_m": summary["tracking_rms_gap_m"]}


if __name__ == "__main__":
    sys.exit(main())
