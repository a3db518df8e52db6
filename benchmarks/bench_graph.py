"""Benchmark of the graph (issue 2): lockstep real-time factor of the default scenario and the BSM path latency
(sim publish → planning receive, DDS source → reception timestamps) next to a raw rclpy pub/sub baseline of the
same message type between two processes, measured in the same invocation.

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
    from ccc_ros.nodes.common import QOS_BSM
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
    from ccc_ros.nodes.common import QOS_BSM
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
    graph = planning["bsm_transport_latency_ms"]
    print(f"lockstep real-time factor, default scenario, {args.duration:.0f} s: "
          f"{summary['realtime_factor']:.2f} sim s per wall s ({summary['wall_time_s']:.1f} s wall)")
    print(f"{'BSM latency [ms]':<28}{'n':>7}{'p50':>9}{'p99':>9}{'max':>9}")
    for name, row in (("raw rclpy pub/sub", base), ("graph: sim -> planning", graph)):
        print(f"{name:<28}{row['n']:>7}{row['p50']:>9.3f}{row['p99']:>9.3f}{row['max']:>9.3f}")
    print(f"ratio graph/raw (p50): {graph['p50'] / base['p50']:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
