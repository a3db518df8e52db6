"""``ccc replay``: the truck's perception and planning, open loop, on a recorded or imported bag.

The bag is played with /clock (``player_node``); perception_node and planning_node (sim time) process its
BSMs, radar and own state exactly as on the truck; a recorder writes their outputs to a new bag. Planning
runs in perception mode: radar on the vehicle ahead plus V2V link slots for link lengths 2..5 that
perception fills. The report follows the perception contract (per sender: first causal time, final link
length, convergence time, prediction RMS) and adds each sender's link events on the bag's clock (every drop of
the indicator, when it came back and when the link converged again: :mod:`ccc_ros.bag.link_events`).
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

import yaml

from ..bag.reader import open_bag, read_messages, stamp_s
from ..bag.writer import BagError
from . import dds
from .graph import PROGRESS_POLL_S, find_executable

RADAR_GAINS = (0.3, 0.5, 0.5)                       # alpha, beta, delay of the radar link
# perception and planning both take these from the first message on: the player waits until both hear it
BOTH_NODES_HEAR = ("/vehicle/state", "/radar/lead", "/v2x/bsm")
V2V_GAINS = {2: (0.0, 0.5, 0.3), 3: (0.1, 0.2, 0.3), 4: (0.1, 0.2, 0.3), 5: (0.1, 0.2, 0.3)}


def replay_parameters(out: Path, calibrate: bool, method: str = "posterior",
                      own_gap_is_traffic: bool = True) -> dict[str, dict]:
    """The nodes' parameters of a replay (``own_gap_is_traffic``: the recorded observer's radar spacing is a
    sample of the traffic's spacing scale — a recorded human or ACC car; False for a recorded CCC truck, whose
    gap follows its own range policy; see :class:`LinkPosteriorConfig`)."""
    n = sorted(V2V_GAINS)
    planning = {"link_source": [-1] + [0] * len(n),
                "link_alpha": [RADAR_GAINS[0]] + [V2V_GAINS[k][0] for k in n],
                "link_beta": [RADAR_GAINS[1]] + [V2V_GAINS[k][1] for k in n],
                "link_delay_s": [RADAR_GAINS[2]] + [V2V_GAINS[k][2] for k in n],
                "link_length": [1] + n, "link_length_sum_m": [0.0] * (len(n) + 1),
                "use_perception": True, "use_sim_time": True, "stats_file": str(out / "stats" / "planning.json"),
                "min_subscribers": 1}                                        # the recorder
    # the player starts once the nodes hear it, but the recorder may not hear them yet: perception holds its
    # reports until planning, the recorder and run_replay's ReportWatcher all match it (it ticks the held
    # states afterwards)
    return {"planning_node": planning,
            "perception_node": {"use_sim_time": True, "calibrate_h_av": calibrate, "method": method,
                                "own_gap_is_traffic": bool(own_gap_is_traffic), "min_subscribers": 3,
                                "stats_file": str(out / "stats" / "perception.json")},
            "recorder_node": {"use_sim_time": True, "output": str(out),
                              "topics": ["/perception/links", "/planning/desired", "/diagnostics"]}}


def run_replay(bag: Path, out: Path, domain_id: int, rate: float = 1.0, calibrate: bool = False,
               timeout_s: float | None = None, method: str = "posterior", own_gap_is_traffic: bool = True,
               progress: Callable[[float, float], None] | None = None, truck: int | None = None) -> dict:
    """Play ``bag`` through perception and planning, record to ``out``; returns the report (with the method
    and ``own_gap_is_traffic`` it ran with). ``progress(done_s, total_s)`` is called about every
    PROGRESS_POLL_S with the bag time perception has reported up to (its newest /perception/links stamp, which
    the replay watches anyway) out of the bag's /vehicle/state span. ``truck``: the truck of a many-truck bag
    whose inputs are replayed (its ``/truck_<index>/`` BSMs, radar and state, played under the single truck's
    names, so that the nodes and the report are those of a single-truck replay)."""
    from ..bag.summary import bag_truck_namespaces
    prefix, remaps, inputs = "", [], None
    if truck is not None:
        spaces = bag_truck_namespaces(bag)
        if truck not in spaces:
            raise BagError(f"{bag}: --truck {truck}: the bag has no truck {truck} "
                           f"(its trucks: {', '.join(map(str, spaces)) or 'one, at the root'})")
        prefix = f"/{spaces[truck]}"
        inputs = [prefix + t for t in BOTH_NODES_HEAR]
        remaps = [a for t in BOTH_NODES_HEAR for a in ("-r", f"{prefix}{t}:={t}")]
    reader = open_bag(bag)
    duration = reader.duration / 1e9
    reader.close()
    (out / "params").mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    (out / "stats").mkdir(exist_ok=True)
    # the run's Fast DDS profile as in ccc run: a node stalled behind the player is heard again within a step
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1", **dds.fastdds_profile_env(out))
    procs = []
    watcher = None
    try:
        for node, values in replay_parameters(out, calibrate, method, own_gap_is_traffic).items():
            path = out / "params" / f"{node}.yaml"
            path.write_text(yaml.safe_dump({node: {"ros__parameters": values}}))
            with open(out / "logs" / f"{node}.log", "w") as fh:
                procs.append((node, subprocess.Popen([str(find_executable("ccc_ros", node)), "--ros-args",
                                                       "--params-file", str(path)], stdout=fh,
                                                      stderr=subprocess.STDOUT, env=env, start_new_session=True)))
        first, last = state_stamp_span(bag, prefix + "/vehicle/state")  # read while the nodes discover each other
        watcher = ReportWatcher(domain_id)

        def report_progress(done: bool = False) -> None:
            if progress is not None and last is not None and last > first:
                progress(last - first if done else max(0.0, watcher.newest - first), last - first)
        time.sleep(3.0)                      # discovery; the player also waits for its subscribers
        with open(out / "logs" / "player.log", "w") as fh:
            player = subprocess.Popen([str(find_executable("ccc_ros", "player_node")), str(bag), "--clock",
                                       "--rate", str(rate), "--wait-subscribers", "20",
                                       "--expect", *(f"{prefix}{t}=2" for t in BOTH_NODES_HEAR),
                                       *(["--topics", *inputs, "/sim/truth", "--ros-args", *remaps] if inputs else [])],
                                      stdout=fh,
                                      stderr=subprocess.STDOUT, env=env)
            limit = timeout_s or (duration / rate + 120.0)
            deadline = time.monotonic() + limit
            while player.poll() is None:
                if time.monotonic() > deadline:
                    player.kill()
                    player.wait()
                    raise subprocess.TimeoutExpired(player.args, limit)
                report_progress()
                time.sleep(PROGRESS_POLL_S)
        if player.returncode != 0:
            raise BagError(f"{bag}: the player failed (code {player.returncode}, log {out / 'logs' / 'player.log'})")
        dead = [n for n, p in procs if p.poll() is not None]
        if dead:
            raise BagError(f"replay: {', '.join(dead)} died (logs in {out / 'logs'})")
        # perception may still be working through held or queued states (an identifier fit takes seconds):
        # stop the nodes only once it has reported the bag's last state
        if last is not None and watcher.wait(last, timeout_s=max(60.0, duration / rate), on_poll=report_progress):
            report_progress(done=True)      # perception has reported the bag's last state (within one tick)
        elif last is not None:
            print(f"ccc replay: perception did not report the bag's last state ({last:.1f}) in time; "
                  f"its newest report is {watcher.newest:.1f}", file=sys.stderr)
        time.sleep(1.0)
    finally:
        if watcher is not None:
            watcher.close()
        for _, p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for _, p in procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
    return {"method": method, "own_gap_is_traffic": bool(own_gap_is_traffic), **perception_report(out)}


def state_stamp_span(bag: Path, topic: str = "/vehicle/state") -> tuple[float | None, float | None]:
    """Header stamps [s] of the bag's first and last ``topic`` (the truck's state; None, None if it has none)."""
    first = last = None
    for _, _, msg in read_messages(bag, [topic]):
        first = msg if first is None else first
        last = msg
    return (None, None) if last is None else (stamp_s(first.header.stamp), stamp_s(last.header.stamp))


class ReportWatcher:
    """Listens on /perception/links (domain ``domain_id``, localhost) from before the player starts, in a thread,
    so that the replay can stop the nodes once perception has reported the bag's last state."""

    def __init__(self, domain_id: int) -> None:
        import threading

        import rclpy
        from ccc_msgs.msg import PerceptionReport
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node

        from ..nodes.qos import QOS_SENSOR
        from ..topics import TOPIC_LINKS
        self._rclpy = rclpy
        self.ctx = rclpy.Context()
        before = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
        os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"        # as the nodes it listens to
        try:
            rclpy.init(context=self.ctx, domain_id=domain_id)
        finally:
            if before is None:
                del os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"]
            else:
                os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = before
        self.node = Node("replay_watcher", context=self.ctx)
        self.newest = -math.inf
        self.node.create_subscription(PerceptionReport, TOPIC_LINKS, self._on_report, QOS_SENSOR)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self._stop = False
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _on_report(self, msg) -> None:
        self.newest = max(self.newest, stamp_s(msg.header.stamp))

    def _spin(self) -> None:
        while not self._stop and self.ctx.ok():
            self.ex.spin_once(timeout_sec=0.1)

    def wait(self, stamp: float, timeout_s: float, on_poll: Callable[[], None] | None = None) -> bool:
        """Until a report stamped >= ``stamp`` - one tick has arrived; False after ``timeout_s`` (wall).
        ``on_poll`` is called about every PROGRESS_POLL_S meanwhile."""
        deadline = time.monotonic() + timeout_s
        polled = time.monotonic()
        while self.newest < stamp - 0.1 - 1e-6:
            if time.monotonic() > deadline:
                return False
            if on_poll is not None and time.monotonic() - polled >= PROGRESS_POLL_S:
                polled = time.monotonic()
                on_poll()
            time.sleep(0.05)
        return True

    def close(self) -> None:
        self._stop = True
        self._thread.join(5.0)
        self.ex.shutdown()
        self.node.destroy_node()
        self._rclpy.shutdown(context=self.ctx)


def perception_report(bag: Path) -> dict:
    """Per sender (BSM temporary id): causal_first_s, link_length (the last one reported, counted from the vehicle
    ahead as in the dissertation's n; kept when the link drops, as the offline ``run_series`` does), final_causal
    (causal in the last report), link_converged_s, prediction_rms_mps; times relative to the first report."""
    senders: dict[str, dict] = {}
    t0 = None
    assigned = []
    for topic, _, msg in read_messages(bag, ["/perception/links", "/planning/desired"]):
        t = stamp_s(msg.header.stamp)
        if topic == "/planning/desired":
            for lk in msg.links:
                if not lk.radar and lk.active and lk.source_id:
                    assigned.append(lk.source_id)
            continue
        t0 = t if t0 is None else t0
        for s in msg.senders:
            rec = senders.setdefault(str(s.temporary_id), {"causal_first_s": None, "link_length": None,
                                                           "final_causal": False, "link_converged_s": None,
                                                           "prediction_rms_mps": None})
            if s.causal and rec["causal_first_s"] is None:
                rec["causal_first_s"] = round(t - t0, 3)
            if s.converged and rec["link_converged_s"] is None:
                rec["link_converged_s"] = round(t - t0, 3)
            rec["final_causal"] = bool(s.causal)
            if s.link_length > 0:
                rec["link_length"] = s.link_length - 1
            if s.prediction_rms >= 0 and math.isfinite(s.prediction_rms):
                rec["prediction_rms_mps"] = round(s.prediction_rms, 4)
    from ..bag.link_events import senders_link_events
    for sid, events in senders_link_events(bag).items():
        senders.setdefault(sid, {})["link_events"] = events
    return {"senders": senders, "used_by_planning": sorted({int(x) for x in assigned})}


def write_report(report: dict, path: Path) -> None:
    """The report as JSON."""
    path.write_text(json.dumps(report, indent=1) + "\n")
