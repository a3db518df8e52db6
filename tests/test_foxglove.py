"""``ccc run --foxglove PORT``: a Foxglove WebSocket client (foxglove.sdk.v1) sees every topic of the graph with
its ros2msg schema and CDR messages, and each vehicle as a foxglove.LocationFix on the sim's road."""
from __future__ import annotations

import base64
import json
import math
import os
import re
import socket
import struct
import subprocess
import sys
import time

import pytest
import yaml

from .conftest import unique_domain_id

pytestmark = pytest.mark.graph

HEAD_SPEED = 20.0     # [m/s] constant: every vehicle starts and stays near it
DURATION = 10.0
SCENARIO = {
    "range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0},
    "vehicles": [
        {"length": 4.8, "broadcasts": True, "profile": {"kind": "constant", "speed": HEAD_SPEED}},
        {"length": 4.5, "broadcasts": True, "links": [{"from": 0, "alpha": 0.5, "beta": 0.7, "delay": 0.8}]},
        {"length": 4.0, "links": [{"from": 1, "alpha": 0.3, "beta": 0.6, "delay": 0.6}]},
        {"kind": "truck", "length": 12.0, "links": [{"from": 2, "alpha": 0.3, "beta": 0.5, "delay": 0.5},
                                                    {"from": 1, "alpha": 0.0, "beta": 1.0, "delay": 0.2}]},
    ],
    "channel": {"latency": 0.0, "jitter": 0.0, "loss": 0.0, "range": 1000.0},
    "disturbances": False, "duration": 60.0, "seed": 3,
}
GRAPH_TOPICS = {"/clock", "/v2x/bsm", "/radar/lead", "/vehicle/state", "/planning/desired", "/execution/command",
                "/perception/links", "/sim/truth", "/diagnostics"}
MAP_TOPICS = {f"/map/vehicle_{i}" for i in range(len(SCENARIO["vehicles"]))}
OP_MESSAGE_DATA = 0x01   # Foxglove WebSocket protocol: binary server message "Message Data"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _connect(port: int, proc: subprocess.Popen, deadline: float):
    """Connect once the server listens (polling until ``deadline`` or the run's end)."""
    from websockets.sync.client import connect
    while time.monotonic() < deadline and proc.poll() is None:
        try:
            return connect(f"ws://127.0.0.1:{port}", subprotocols=["foxglove.sdk.v1", "foxglove.websocket.v1"],
                           open_timeout=2.0, max_size=None)
        except OSError:
            time.sleep(0.1)
    raise AssertionError(f"no Foxglove server on port {port} (run exit code {proc.poll()})")


def _protobuf_class(schema_name: str, schema_b64: str):
    """The protobuf message class of a channel's schema (a base64 FileDescriptorSet, as the protocol sends it)."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    fds = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(schema_b64))
    pool = descriptor_pool.DescriptorPool()
    for fd in fds.file:
        pool.Add(fd)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema_name))


def _decoder(channel: dict):
    """bytes → message for one advertised channel: CDR through rclpy with the type the schema names, protobuf
    through the schema itself."""
    if channel["encoding"] == "cdr":
        assert channel["schemaEncoding"] == "ros2msg", channel
        assert channel["schema"].splitlines()[0].strip(), channel   # the .msg text itself, not a name
        from rclpy.serialization import deserialize_message
        from ccc_ros.nodes.recorder_node import message_class
        cls = message_class(channel["schemaName"])
        return lambda data: deserialize_message(data, cls)
    assert channel["encoding"] == "protobuf" and channel["schemaEncoding"] == "protobuf", channel
    cls = _protobuf_class(channel["schemaName"], channel["schema"])
    return cls.FromString


def _watch(port: int, proc: subprocess.Popen, deadline: float) -> tuple[dict, dict]:
    """Subscribe to every channel the server advertises and decode messages until the graph's and the map's
    topics are advertised and each channel has a message (or the run ends, or the deadline); returns
    ({topic: channel}, {topic: [decoded, ...]})."""
    from websockets.exceptions import ConnectionClosed
    channels, decoders, subs, got = {}, {}, {}, {}

    def subscribe(channel_ids: list[int]) -> None:
        new = []
        for cid in channel_ids:
            subs[len(subs) + 1] = cid
            new.append({"id": len(subs), "channelId": cid})
        ws.send(json.dumps({"op": "subscribe", "subscriptions": new}))
    with _connect(port, proc, deadline) as ws:
        while time.monotonic() < deadline:
            wanted = GRAPH_TOPICS | MAP_TOPICS
            if wanted <= set(channels) and all(got.get(t) for t in channels):
                break
            try:
                frame = ws.recv(timeout=0.5)
            except TimeoutError:
                if proc.poll() is not None:
                    break
                continue
            except ConnectionClosed:      # the run ended and its server went
                break
            if isinstance(frame, str):
                msg = json.loads(frame)
                retry = re.fullmatch(r"Unknown channel ID: (\d+)", msg.get("message", ""))
                if msg.get("op") == "advertise":
                    for ch in msg["channels"]:
                        channels[ch["topic"]] = ch
                        decoders[ch["id"]] = (ch["topic"], _decoder(ch))
                    subscribe([ch["id"] for ch in msg["channels"]])
                elif msg.get("op") == "status" and retry:
                    # foxglove-sdk 0.30.3 answers a subscription sent right after a channel's advertisement
                    # (before its own table has the channel) with this status: subscribe again
                    subscribe([int(retry.group(1))])
                continue
            if frame[0] != OP_MESSAGE_DATA:
                continue
            sub_id, _log_time = struct.unpack_from("<IQ", frame, 1)
            topic, decode = decoders[subs[sub_id]]
            got.setdefault(topic, []).append(decode(frame[13:]))
    return channels, got


def _serve_and_watch(tmp_path, *args: str, env: dict | None = None) -> tuple[dict, dict]:
    """Run ``ccc ARGS --foxglove PORT`` on a free port, watch it (:func:`_watch`) and check it exited 0, named
    the port on stderr and gave a decoded message on every channel, the graph's and the map's among them."""
    from ccc_ros.launch.graph import find_executable
    port = _free_port()
    with open(tmp_path / f"stderr_{args[0]}.txt", "w+") as err, open(tmp_path / f"stdout_{args[0]}.txt", "w") as out:
        proc = subprocess.Popen([sys.executable, str(find_executable("ccc_ros", "ccc")), *args,
                                 "--foxglove", str(port)], stdout=out, stderr=err, env={**os.environ, **(env or {})})
        try:
            channels, got = _watch(port, proc, time.monotonic() + 120.0)
            code = proc.wait(timeout=120.0)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        err.seek(0)
        stderr = err.read()
    assert code == 0, stderr[-3000:]
    assert f"ws://127.0.0.1:{port}" in stderr
    assert GRAPH_TOPICS | MAP_TOPICS <= set(channels), sorted(channels)
    missing = sorted(t for t in channels if not got.get(t))
    assert not missing, f"no message decoded on {missing}; counts {({t: len(v) for t, v in got.items()})}"
    return channels, got


def test_live_view_serves_every_topic_and_the_platoon_on_the_map(tmp_path):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(SCENARIO))
    channels, got = _serve_and_watch(tmp_path, "run", str(scenario), "--bag", str(tmp_path / "run"), "--realtime",
                                     "--duration", str(DURATION), "--domain-id", str(unique_domain_id()), "--json")

    # each ROS channel carries the schema the bag would (type name, ros2msg text) and decodes to real values
    assert channels["/vehicle/state"]["schemaName"] == "ccc_msgs/msg/VehicleState"
    assert "float64 speed" in channels["/vehicle/state"]["schema"]
    assert "MSG: std_msgs/Header" in channels["/vehicle/state"]["schema"]
    speeds = [m.speed for m in got["/vehicle/state"]]
    assert all(abs(v - HEAD_SPEED) < 1.0 for v in speeds), (min(speeds), max(speeds))
    truth = got["/sim/truth"][-1]
    assert len(truth.position) == len(SCENARIO["vehicles"]) and truth.truck_index == 3
    assert all(abs(v - HEAD_SPEED) < 1.0 for v in truth.speed), list(truth.speed)
    ranges = [m.range for m in got["/radar/lead"] if m.valid]
    assert ranges and all(15.0 < r < 35.0 for r in ranges), ranges[:5]   # the truck's gap, 25 m at equilibrium

    # the map: every vehicle on the sim's east-bound road at its origin latitude, head ahead of the truck by
    # the platoon's length (three equilibrium gaps of 25 m at 20 m/s plus three car lengths, 88 m)
    assert channels["/map/vehicle_0"]["schemaName"] == "foxglove.LocationFix"
    fixes = {t: got[t] for t in MAP_TOPICS}
    for topic, msgs in fixes.items():
        for m in msgs:
            assert m.latitude == pytest.approx(42.2808, abs=1e-9), (topic, m.latitude)
            assert -83.75 < m.longitude < -83.70, (topic, m.longitude)
            assert m.frame_id == topic.rsplit("/", 1)[1]
    head = {m.timestamp.seconds * 10**9 + m.timestamp.nanos: m for m in fixes["/map/vehicle_0"]}
    pairs = [(head[k], m) for m in fixes["/map/vehicle_3"]
             if (k := m.timestamp.seconds * 10**9 + m.timestamp.nanos) in head]
    assert pairs, "no head and truck fix of the same /sim/truth sample"
    metres_per_deg = 6_378_137.0 * math.cos(math.radians(42.2808)) * math.pi / 180.0
    for h, t in pairs:
        platoon = (h.longitude - t.longitude) * metres_per_deg
        assert 70.0 < platoon < 110.0, platoon


def test_bag_play_serves_the_bag_live(tmp_path):
    """A recorded run played with ``ccc bag play --foxglove``: the same channels, the recorded values."""
    from .conftest import ccc
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(SCENARIO))
    bag = tmp_path / "run"
    proc = ccc("run", str(scenario), "--bag", str(bag), "--duration", "5", "--domain-id", str(unique_domain_id()),
               "--json")
    assert proc.returncode == 0, proc.stderr[-3000:]
    # the player and the view are two processes: they must discover each other (the suite's default is OFF)
    channels, got = _serve_and_watch(tmp_path, "bag", "play", str(bag), "--domain-id", str(unique_domain_id()),
                                     env={"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
    assert channels["/sim/truth"]["schemaName"] == "ccc_msgs/msg/SimTruth"
    assert all(abs(m.speed - HEAD_SPEED) < 1.0 for m in got["/vehicle/state"])
    assert all(m.latitude == pytest.approx(42.2808, abs=1e-9) for t in MAP_TOPICS for m in got[t])


def test_a_view_that_cannot_start_does_not_stop_the_run(tmp_path):
    """The port is taken: foxglove_node dies at start, the truck drives the scenario to its end, the run exits 1
    naming the node (off the control path, as perception)."""
    from .conftest import ccc
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(SCENARIO))
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        proc = ccc("run", str(scenario), "--bag", str(tmp_path / "run"), "--duration", "3", "--domain-id",
                   str(unique_domain_id()), "--foxglove", str(taken.getsockname()[1]), "--json")
    assert proc.returncode == 1, proc.stderr[-3000:]
    summary = json.loads(proc.stdout)
    assert summary["completed"] and summary["duration_s"] == pytest.approx(3.0)
    assert [(d["node"], d["fatal"]) for d in summary["dead_nodes"]] == [("foxglove_node", False)]
    assert summary["topics"]["/vehicle/state"]["published"] == 151      # 3 s at 50 Hz, the initial state too
