"""Benchmark of the graph beyond one machine (docs/scale.md): the three-truck scenario (scenarios/three_trucks.yaml)
on one host against three emulated hosts (tools/netns.py: sim + recorder, truck 2, trucks 4 and 6), with
multicast discovery on the subnet and with the Fast DDS Discovery Server on host 1 (no multicast route).

Per configuration: the time from the first process start to the sim's first step (``startup_s``: process
start-up, discovery until every subscriber the sim waits for is matched, the sim's 0.5 s settle), the part of
it the sim waited once its node existed (``sim wait``), the lockstep real-time factor, the wall time of the
whole ``ccc run``, and how far each run's /sim/truth is from the first single-host run's; then the discovery
time of a bare publisher/subscriber pair (one host, two hosts by subnet multicast, two hosts by a server). The
ratios are to the single host, all measured in this one invocation. Needs root (network namespaces).

Usage: . tools/env.sh && sudo -E python benchmarks/bench_hosts.py [--duration S] [--repeat N]
"""
from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))          # tools/netns.py, the emulated hosts, as the tests import it
from tools import netns  # noqa: E402
SCENARIO = REPO / "scenarios" / "three_trucks.yaml"
PARTS = {1: "sim,recorder", 2: "truck:2", 3: "truck:4,truck:6"}




# one publisher and one subscriber of a small message, each its own process (and host): the time from the later
# of the two participants' creation to the publisher matching the subscriber, i.e. discovery alone
PAIR = """
import json, sys, time, rclpy
from std_msgs.msg import String
rclpy.init()
node = rclpy.create_node("bench_" + sys.argv[1])
created = time.time()
if sys.argv[1] == "pub":
    pub = node.create_publisher(String, "/bench/ping", 10)
    while pub.get_subscription_count() < 1 and time.time() - created < 60:
        rclpy.spin_once(node, timeout_sec=0.005)
    matched = time.time()
    for _ in range(20):
        pub.publish(String(data="ping"))
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({"created": created, "matched": matched}))
else:
    got = []
    node.create_subscription(String, "/bench/ping", got.append, 10)
    while not got and time.time() - created < 60:
        rclpy.spin_once(node, timeout_sec=0.05)
    print(json.dumps({"created": created}))
"""


def pair_discovery_s(netns, mode: str, domain: int, repeat: int) -> list[float]:
    """Discovery of a publisher/subscriber pair, ``repeat`` times: ``mode`` single (one host, localhost
    discovery), subnet or server (host 1 and host 2 of two emulated hosts; the server on host 1)."""
    from ccc_ros.launch import dds
    times = []
    for _ in range(repeat):
        if mode == "single":
            env = dict(os.environ, ROS_DOMAIN_ID=str(domain), **dds.Discovery("localhost").env())
            sub = subprocess.Popen([sys.executable, "-c", PAIR, "sub"], env=env, stdout=subprocess.PIPE, text=True)
            pub = subprocess.Popen([sys.executable, "-c", PAIR, "pub"], env=env, stdout=subprocess.PIPE, text=True)
            a, b = json.loads(pub.communicate()[0]), json.loads(sub.communicate()[0])
        else:
            with netns.Hosts(2, name=f"ccc{os.getpid() % 100000}p", multicast=mode == "subnet") as hosts:
                disc = dds.Discovery("subnet") if mode == "subnet" else \
                    dds.Discovery("server", ((hosts.address(1), 11811),))
                env = dict(os.environ, ROS_DOMAIN_ID=str(domain), FASTDDS_BUILTIN_TRANSPORTS="UDPv4", **disc.env())
                server = hosts.popen(1, dds.discovery_server_command(hosts.address(1), 11811),
                                     env=dds.discovery_server_env(), stdout=subprocess.DEVNULL) \
                    if mode == "server" else None
                sub = hosts.popen(2, [sys.executable, "-c", PAIR, "sub"], env=env, stdout=subprocess.PIPE, text=True)
                pub = hosts.popen(1, [sys.executable, "-c", PAIR, "pub"], env=env, stdout=subprocess.PIPE, text=True)
                a, b = json.loads(pub.communicate()[0]), json.loads(sub.communicate()[0])
                if server is not None:
                    server.terminate()
                    server.wait()
        times.append(a["matched"] - max(a["created"], b["created"]))
    return times


def _truth(bag) -> dict[int, np.ndarray]:
    from ccc_ros.bag.reader import read_messages, stamp_s
    return {round(stamp_s(m.header.stamp) / 0.02): np.asarray(m.position)
            for topic, _, m in read_messages(bag) if topic == "/sim/truth"}


def _ccc() -> list[str]:
    from ccc_ros.launch.graph import find_executable
    return [sys.executable, str(find_executable("ccc_ros", "ccc"))]


def sim_wait_s(summary: dict, bag: Path) -> float:
    """How long the sim, once its node existed (its first log line's stamp), waited until every subscriber it
    counts was matched: discovery alone, without the other processes' start-up before it."""
    line = (bag / "logs" / "sim_node.log").read_text().splitlines()[0]
    created = float(line.split("[")[2].split("]")[0])
    first_step = summary["dds"]["started_at"] + summary["dds"]["startup_s"]
    return first_step - created - 0.5          # the sim's settle after the graph is complete


def single(out: Path, duration: float, domain: int) -> dict:
    t0 = time.monotonic()
    p = subprocess.run([*_ccc(), "run", str(SCENARIO), "--bag", str(out), "--duration", str(duration),
                        "--domain-id", str(domain), "--json", "--quiet"], capture_output=True, text=True)
    wall = time.monotonic() - t0
    if p.returncode != 0:
        raise RuntimeError(f"single host: exit {p.returncode}: {p.stderr[-2000:]}")
    s = json.loads(p.stdout)
    return {"startup_s": s["dds"]["startup_s"], "sim_wait_s": sim_wait_s(s, out), "rtf": s["realtime_factor"],
            "wall_s": wall, "bag": out}


def split(netns, out: Path, duration: float, domain: int, mode: str) -> dict:
    t0 = time.monotonic()
    parts = netns.run_split_graph(_ccc(), SCENARIO, PARTS, mode, out, domain, ("--duration", str(duration)),
                                  name=f"ccc{os.getpid() % 100000}{mode[0]}")
    wall = time.monotonic() - t0
    for k, part in parts.items():
        if part["rc"] != 0:
            raise RuntimeError(f"{mode}, host {k}: exit {part['rc']}: {part['stderr'][-2000:]}")
    s = parts[1]["summary"]
    return {"startup_s": s["dds"]["startup_s"], "sim_wait_s": sim_wait_s(s, out / "host1"),
            "rtf": s["realtime_factor"], "wall_s": wall, "bag": out / "host1"}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per run (default 10)")
    ap.add_argument("--repeat", type=int, default=1, help="runs per configuration (default 1); medians shown")
    ap.add_argument("--pairs", type=int, default=5, help="publisher/subscriber discoveries per mode (default 5)")
    args = ap.parse_args()
    why = netns.namespaces_unavailable()
    if why:
        print(f"bench_hosts: {why}", file=sys.stderr)
        return 2
    domain = 1 + (os.getpid() * 7) % 101
    rows: dict[str, list[dict]] = {"single host": [], "3 hosts, subnet": [], "3 hosts, server": []}
    with tempfile.TemporaryDirectory(prefix="bench_hosts_") as tmp:
        tmp = Path(tmp)
        for r in range(args.repeat):       # interleaved, so a change in the machine's load hits every row
            rows["single host"].append(single(tmp / f"single{r}", args.duration, domain))
            rows["3 hosts, subnet"].append(split(netns, tmp / f"subnet{r}", args.duration, domain, "subnet"))
            rows["3 hosts, server"].append(split(netns, tmp / f"server{r}", args.duration, domain, "server"))
        pairs = {name: pair_discovery_s(netns, mode, domain, args.pairs)
                 for name, mode in zip(rows, ("single", "subnet", "server"))}
        ref = _truth(rows["single host"][0]["bag"])
        print(f"three_trucks.yaml, {args.duration:g} s lockstep, {args.repeat} run(s) each "
              f"(medians), load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
        keys = ("startup_s", "sim_wait_s", "rtf")
        print(f"{'configuration':<18} {'startup s':>9} {'x single':>8} {'sim wait s':>10} {'x single':>8} "
              f"{'RTF':>6} {'x single':>8} {'wall s':>7}  max |dx| m per run vs single run 1")
        base = {k: float(np.median([r[k] for r in rows["single host"]])) for k in keys}
        for name, runs in rows.items():
            med = {k: float(np.median([r[k] for r in runs])) for k in (*keys, "wall_s")}
            dx = [max(float(np.max(np.abs(t[k] - ref[k]))) for k in ref) for t in (_truth(r["bag"]) for r in runs)]
            print(f"{name:<18} " + " ".join(f"{med[k]:>{w}.{d}f} {med[k] / base[k]:>8.2f}" for k, w, d in
                                            (("startup_s", 9, 2), ("sim_wait_s", 10, 2), ("rtf", 6, 3)))
                  + f" {med['wall_s']:>7.1f}  " + " ".join(f"{x:.2g}" for x in dx))
        print(f"\none publisher/subscriber pair, {args.pairs} times: discovery from the later participant's "
              "creation to the match")
        print(f"{'configuration':<18} {'median s':>9} {'max s':>7} {'x single':>8}")
        p0 = float(np.median(pairs["single host"]))
        for name, t in pairs.items():
            print(f"{name:<18} {np.median(t):>9.3f} {max(t):>7.3f} {np.median(t) / p0:>8.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
