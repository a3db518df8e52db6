"""Benchmark of the graph (issue 2): lockstep real-time factor of the default scenario and the BSM path latency
(sim publish → planning receive, DDS source → reception timestamps) next to a raw rclpy pub/sub baseline of the
same message type between two processes, measured in the same invocation; then the same run once per node
executor (CCC_EXECUTOR=events, the default, and single, the Python one): wall time and CPU time of the whole
graph, and their ratio.

Usage: . tools/env.sh && python benchmarks/bench_graph.py [--duration S]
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


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--duration", type=float, default=60.0, help="sim seconds of the default scenario")
    args = ap.parse_args()
    domain = 1 + os.getpid() % 100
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
