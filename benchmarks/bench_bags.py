"""Bag benchmark (issue 3): recorder throughput next to rosbags' writer on the same messages; import speed.

Usage: . tools/env.sh && python benchmarks/bench_bags.py [--messages N] [--spmd-rows N] [--json FILE]

1. **Recorder over DDS** (this process): a publisher process sends pre-serialised messages (reliable, KEEP_ALL,
   raw bytes) paced at an offered rate, and once as a burst as fast as it can - the mix of a ``ccc run``
   (SimTruth, VehicleState, DesiredState, ActuatorCommand, BSM, RadarTrack, Clock; 114 B mean) and, separately,
   large SimTruth messages of 1000 vehicles (32 KB); the recorder node (``RecorderNode``, unchanged) records them
   in this process, spun like ``run_node`` does (SingleThreadedExecutor.spin_once) and, for comparison, with
   rclpy's EventsExecutor. Throughput = messages (MB) written / wall time between the first and the last message
   received; lost messages are reported (a burst overflows the recorder's KEEP_LAST 1000 queue). "Sustained" =
   the highest offered rate recorded completely and on time.
2. **Writers alone, same process, same messages**: ``BagWriter`` (what the recorder uses: zstd chunks of 256 KB,
   flush every 0.5 s) and ``rosbags.rosbag2.Writer(version=9, MCAP)`` (no compression), each best of R runs.
3. **Import speed**: ``import_spmd`` of a generated SPMD CSV, ``import_openacc`` and ``import_road_experiment`` of
   shared files (rows/s and messages/s including the bag writing), next to the reading alone.
"""
from __future__ import annotations

import argparse
import json
import os
import pickle
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "ccc_ros"))
sys.path.insert(0, str(REPO / "benchmarks"))
SHARED = REPO.parent / "shared" / "data"

PUBLISHER = textwrap.dedent("""
    import pickle, sys, time, rclpy
    from rclpy.qos import QoSProfile, HistoryPolicy, ReliabilityPolicy
    from ccc_ros.nodes.recorder_node import message_class
    msgs = pickle.load(open(sys.argv[1], "rb"))
    rclpy.init()
    node = rclpy.create_node("bench_publisher")
    qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
    pubs = {}
    for topic, typ, _ in msgs:
        if topic not in pubs:
            pubs[topic] = node.create_publisher(message_class(typ), topic, qos)
    deadline = time.monotonic() + 30
    while any(p.get_subscription_count() < 1 for p in pubs.values()) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.3)
    rate = float(sys.argv[2])
    t0 = time.perf_counter()
    for k, (topic, _, data) in enumerate(msgs):
        ahead = t0 + k / rate - time.perf_counter()
        if ahead > 0.001:
            time.sleep(ahead)
        pubs[topic].publish(data)
    t1 = time.perf_counter()
    for p in pubs.values():
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=30))
    print(f"{len(msgs)} {t1 - t0:.6f}", flush=True)
    time.sleep(0.5)
""")


def run_mix(n: int) -> list[tuple[str, str, bytes]]:
    """N messages in the proportions of a ``ccc run`` (50 Hz state/plan/command/truth/clock, 20 Hz radar, BSMs)."""
    from ccc_ros.bag.types import typestore
    from ccc_ros.security.signing import EXTENSION_DEFAULTS
    st = typestore()
    T = st.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    empty = np.zeros(0, np.uint8)
    out = []
    k = 0
    while len(out) < n:
        ns = k * 20_000_000
        h = Header(stamp=Time(sec=ns // 10**9, nanosec=ns % 10**9), frame_id="")
        v4 = np.array([20.0, 19.5, 19.0, 18.7]) + 0.01 * k
        items = [
            ("/clock", "rosgraph_msgs/msg/Clock", T["rosgraph_msgs/msg/Clock"](clock=h.stamp)),
            ("/sim/truth", "ccc_msgs/msg/SimTruth", T["ccc_msgs/msg/SimTruth"](
                header=h, position=v4 * k, speed=v4, acceleration=v4 * 0, length=np.array([4.8, 4.5, 4.0, 12.0]),
                truck_index=3, headwind=0.0, grade=0.0, collision=False)),
            ("/vehicle/state", "ccc_msgs/msg/VehicleState", T["ccc_msgs/msg/VehicleState"](
                header=h, position=1.0 * k, speed=18.0, acceleration=0.1, gear=10, engine_speed=150.0,
                engine_torque=800.0, brake_force=0.0, grade=0.0)),
            ("/planning/desired", "ccc_msgs/msg/DesiredState", T["ccc_msgs/msg/DesiredState"](
                header=h, position=1.0 * k, speed=18.0, acceleration=0.1, accel_law_actual=0.1, desired_gap=20.0,
                links=[T["ccc_msgs/msg/LinkUse"](source_id=j, radar=j == 0, link_length=j + 1, alpha=0.3, beta=0.5,
                                                  delay=0.5, data_age=0.1, delay_excess=0.0, active=True)
                       for j in range(3)])),
            ("/execution/command", "ccc_msgs/msg/ActuatorCommand", T["ccc_msgs/msg/ActuatorCommand"](
                header=h, engine_torque=800.0, gear=10, brake_force=0.0, axle_torque_demand=9000.0,
                controller="asmc", fallback=False)),
        ]
        if k % 5 in (0, 2):
            items.append(("/radar/lead", "ccc_msgs/msg/RadarTrack", T["ccc_msgs/msg/RadarTrack"](
                header=h, range=20.0, range_rate=0.1, valid=True)))
        if k % 5 == 0:
            for sid in (1, 2):
                items.append(("/v2x/bsm", "ccc_msgs/msg/BasicSafetyMessage", T["ccc_msgs/msg/BasicSafetyMessage"](
                    header=h, generation_time=h.stamp, temporary_id=sid, msg_count=k % 128, sec_mark=0,
                    latitude=42.28, longitude=-83.74, elevation=250.0, speed=18.0, heading=90.0, accel_long=0.0,
                    yaw_rate=0.0, length=4.8, width=1.9, brake_status=0, road_position=100.0, path_history=[],
                    **EXTENSION_DEFAULTS, certificate=empty, signature=empty)))
        for topic, typ, msg in items:
            out.append((topic, typ, bytes(st.serialize_cdr(msg, typ))))
        k += 1
    return out[:n]


def big_truth(n: int, vehicles: int = 1000) -> list[tuple[str, str, bytes]]:
    from ccc_ros.bag.types import typestore
    st = typestore()
    T = st.types
    out = []
    for k in range(n):
        ns = k * 20_000_000
        h = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                                     frame_id="")
        a = np.linspace(0, 1, vehicles) + k
        m = T["ccc_msgs/msg/SimTruth"](header=h, position=a, speed=a, acceleration=a, length=a, truck_index=3,
                                       headwind=0.0, grade=0.0, collision=False)
        out.append(("/sim/truth", "ccc_msgs/msg/SimTruth", bytes(st.serialize_cdr(m, "ccc_msgs/msg/SimTruth"))))
    return out


def bench_recorder(msgs, tmp: Path, domain: int, executor: str = "single", rate: float = 1e9) -> dict:
    """Publisher process -> RecorderNode in this process; throughput from the recorder's first/last receive.

    ``executor``: "single" = rclpy's SingleThreadedExecutor spun with spin_once, as ``run_node`` does (what the
    recorder process uses today); "events" = rclpy.experimental.EventsExecutor (for comparison). ``rate``: the
    publisher paces its messages at this rate [msg/s]."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor

    from ccc_ros.nodes.recorder_node import RecorderNode
    blob = tmp / "msgs.pkl"
    blob.write_bytes(pickle.dumps(msgs))
    out = tmp / f"rec_{len(msgs)}_{len(msgs[0][2])}_{executor}_{int(rate)}"
    topics = sorted({m[0] for m in msgs})
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    os.environ.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    rclpy.init(args=["bench", "--ros-args", "-p", f"output:={out}", "-p", f"topics:=[{','.join(topics)}]"])
    node = RecorderNode()
    if executor == "events":
        from rclpy.experimental import EventsExecutor
        ex = EventsExecutor()
    else:
        ex = SingleThreadedExecutor()
    ex.add_node(node)
    pub = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(blob), str(rate)], env=env, stdout=subprocess.PIPE, text=True)
    first = last = None
    got = 0
    deadline = time.monotonic() + 120
    idle_since = None
    try:
        while time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
            n = sum(node.stats.received.values())
            if n != got:
                now = time.perf_counter()
                first = first or now
                last = now
                got = n
                idle_since = None
            elif got and pub.poll() is not None:
                idle_since = idle_since or time.monotonic()
                if got >= len(msgs) or time.monotonic() - idle_since > 2.0:
                    break
    finally:
        pub_out = pub.communicate(timeout=60)[0].split()
        node.destroy_node()
        rclpy.try_shutdown()
    size = (sum(p.stat().st_size for p in out.glob("*.mcap")))
    payload = sum(len(m[2]) for m in msgs[:got])
    dt = max((last or 0) - (first or 0), 1e-9)
    pub_rate = int(pub_out[0]) / float(pub_out[1]) if len(pub_out) == 2 else float("nan")
    return {"rate_offered": rate, "messages_sent": len(msgs), "messages_recorded": got, "lost": len(msgs) - got, "wall_s": dt,
            "msgs_per_s": got / dt, "payload_MB_per_s": payload / dt / 1e6, "file_MB": size / 1e6,
            "publisher_msgs_per_s": pub_rate}


def bench_writers(msgs, tmp: Path, repeat: int) -> dict:
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore

    from ccc_ros.bag.types import _ccc_msg_dir
    from ccc_ros.bag.writer import BagWriter, qos_dict
    payload = sum(len(m[2]) for m in msgs)
    res = {}
    store = get_typestore(Stores.ROS2_JAZZY)
    for p in sorted(_ccc_msg_dir().glob("*.msg")):
        store.register(get_types_from_msg(p.read_text(), f"ccc_msgs/msg/{p.stem}"))
    for name in ("BagWriter (zstd)", "rosbags Writer (MCAP, none)"):
        best = float("inf")
        for r in range(repeat):
            out = tmp / f"w_{abs(hash(name))}_{len(msgs)}_{r}"
            t0 = time.perf_counter()
            if name.startswith("BagWriter"):
                w = BagWriter(out)
                for topic, typ, _ in msgs:
                    if topic not in w.topics:
                        w.add_topic(topic, typ, [qos_dict()])
                for k, (topic, _, data) in enumerate(msgs):
                    w.write(topic, k * 1000, data)
                w.close()
            else:
                conns = {}
                with Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as w:
                    for topic, typ, _ in msgs:
                        if topic not in conns:
                            conns[topic] = w.add_connection(topic, typ, typestore=store)
                    for k, (topic, _, data) in enumerate(msgs):
                        w.write(conns[topic], k * 1000, data)
            dt = time.perf_counter() - t0
            best = min(best, dt)
            size = sum(p.stat().st_size for p in out.glob("*.mcap"))
        res[name] = {"msgs_per_s": len(msgs) / best, "payload_MB_per_s": payload / best / 1e6, "file_MB": size / 1e6}
    return res


def bench_imports(tmp: Path, spmd_rows: int) -> list[dict]:
    from bench_import import write_spmd

    from ccc_ros.bag.importers import import_openacc, import_road_experiment, import_spmd
    from ccc_ros.io.openacc import openacc_case
    from ccc_ros.io.road_experiment import road_experiment_case
    from ccc_ros.io.spmd import read_spmd
    rows = []

    def timed(fn):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        return out, time.perf_counter() - t0, time.process_time() - c0

    csv = tmp / "spmd.csv"
    write_spmd(str(csv), spmd_rows)
    _, dt, cpu = timed(lambda: read_spmd(str(csv)))
    rows.append({"what": f"SPMD read only ({spmd_rows} rows)", "rows": spmd_rows, "wall_s": dt, "cpu_s": cpu})
    res, dt, cpu = timed(lambda: import_spmd([csv], tmp / "spmd_bag"))
    rows.append({"what": "SPMD import-spmd -> bag", "rows": res.rows, "messages": sum(res.counts.values()),
                 "wall_s": dt, "cpu_s": cpu})
    acc = SHARED / "openacc" / "short_setting_dynamic_part4.csv"
    if acc.exists():
        _, dt, cpu = timed(lambda: openacc_case(acc, ego=11))
        rows.append({"what": "OpenACC case only (part4, ego 11, along-road)", "rows": 2249, "wall_s": dt,
                     "cpu_s": cpu})
        res, dt, cpu = timed(lambda: import_openacc(acc, tmp / "acc_bag", ego=11))
        rows.append({"what": "OpenACC import-openacc -> bag", "rows": res.rows, "messages": sum(res.counts.values()),
                     "wall_s": dt, "cpu_s": cpu})
    mat = SHARED / "ccc-road-experiments" / "8vehicles_1.mat"
    if mat.exists():
        _, dt, cpu = timed(lambda: road_experiment_case(mat, ego=8))
        rows.append({"what": "road-exp case only (8vehicles_1, ego 8)", "rows": None, "wall_s": dt, "cpu_s": cpu})
        res, dt, cpu = timed(lambda: import_road_experiment(mat, tmp / "mat_bag", ego=8))
        rows.append({"what": "road-exp import-road-experiment -> bag", "rows": res.rows,
                     "messages": sum(res.counts.values()), "wall_s": dt, "cpu_s": cpu})
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--messages", type=int, default=20000, help="messages of the run mix (default 20000)")
    ap.add_argument("--big", type=int, default=2000, help="32 KB SimTruth messages (default 2000)")
    ap.add_argument("--spmd-rows", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--domain-id", type=int, default=None)
    ap.add_argument("--json", type=Path, default=None, help="also write the numbers as JSON")
    ap.add_argument("--imports-only", action="store_true", help="only the import speed (section 3)")
    a = ap.parse_args(argv)
    domain = a.domain_id if a.domain_id is not None else 1 + (os.getpid() * 13) % 101
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores", flush=True)
    out = {"load": os.getloadavg()[0]}
    with tempfile.TemporaryDirectory() as d:
        tmp = Path(d)
        sets = () if a.imports_only else (("run mix", run_mix(a.messages)), ("SimTruth 1000 vehicles", big_truth(a.big)))
        for label, msgs in sets:
            mean = sum(len(m[2]) for m in msgs) / len(msgs)
            print(f"\n== {label}: {len(msgs)} messages, mean {mean:.0f} B", flush=True)
            rates = (3000, 10000, 20000, 40000, 0) if label == "run mix" else (1000, 3000, 6000, 0)
            recs = []
            print(f"{'':40s} {'offered/s':>9s} {'msgs/s':>8s} {'MB/s':>7s} {'lost':>5s}  sent")
            for rate in rates:
                for ex in ("single", "events"):
                    n = len(msgs) if not rate else min(len(msgs), max(1000, int(rate * 3)))
                    rec = bench_recorder(msgs[:n], tmp, domain, ex, rate or 1e9)
                    rec["executor"] = ex
                    recs.append(rec)
                    domain = 1 + domain % 101
                    name = "recorder node over DDS" + (" (run_node)" if ex == "single" else " (EventsExecutor)")
                    print(f"{name:40s} {rate or 'burst':>9} {rec['msgs_per_s']:8.0f} {rec['payload_MB_per_s']:7.2f} "
                          f"{rec['lost']:5d}  {n}", flush=True)
            for ex in ("single", "events"):
                ok = [r["rate_offered"] for r in recs if r["executor"] == ex and r["lost"] == 0
                      and r["rate_offered"] < 1e9 and r["msgs_per_s"] >= 0.98 * r["rate_offered"]]
                print(f"  sustained without loss ({ex}): >= {max(ok) if ok else 0:.0f} msgs/s "
                      f"(highest offered rate recorded completely and on time)")
            wr = bench_writers(msgs, tmp, a.repeat)
            print(f"{'writer alone, same messages':40s} {'':>9s} {'msgs/s':>8s} {'MB/s':>7s} {'file MB':>8s}")
            for name, r in wr.items():
                print(f"{name:40s} {'':>9s} {r['msgs_per_s']:8.0f} {r['payload_MB_per_s']:7.2f} {r['file_MB']:8.2f}")
            out[label] = {"mean_bytes": mean, "recorder": recs, "writers": wr}
            domain = 1 + domain % 101
        print("\n== import speed")
        imp = bench_imports(tmp, a.spmd_rows)
        print(f"{'':48s} {'rows':>8s} {'msgs':>8s} {'wall s':>7s} {'rows/s':>9s} {'msgs/s':>9s} {'rows/cpu-s':>10s}")
        for r in imp:
            rows = r.get("rows")
            msgs = r.get("messages")
            print(f"{r['what']:48s} {rows if rows else '':>8} {msgs if msgs else '':>8} {r['wall_s']:7.2f} "
                  f"{(rows / r['wall_s']) if rows else float('nan'):9.0f} "
                  f"{(msgs / r['wall_s']) if msgs else float('nan'):9.0f} "
                  f"{(rows / r['cpu_s']) if rows else float('nan'):10.0f}")
        out["imports"] = imp
    if a.json:
        a.json.write_text(json.dumps(out, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
