"""``ccc replay``: the truck's perception and planning, open loop, on a recorded or imported bag.

The bag is played with /clock (``player_node``); perception_node and planning_node (sim time) process its
BSMs, radar and own state exactly as on the truck; a recorder writes their outputs to a new bag. Planning
runs in perception mode: radar on the vehicle ahead plus V2V link slots for link lengths 2..5 that
perception fills. The report follows the perception contract (per sender: first causal time, final link
length, convergence time, prediction RMS).
"""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import time
from pathlib import Path

import yaml

from ..bag.reader import open_bag, read_messages, stamp_s
from ..bag.writer import BagError
from .graph import find_executable

RADAR_GAINS = (0.3, 0.5, 0.5)                       # alpha, beta, delay of the radar link
V2V_GAINS = {2: (0.0, 0.5, 0.3), 3: (0.1, 0.2, 0.3), 4: (0.1, 0.2, 0.3), 5: (0.1, 0.2, 0.3)}


def replay_parameters(out: Path, calibrate: bool, method: str = "posterior") -> dict[str, dict]:
    """The nodes' parameters of a replay."""
    n = sorted(V2V_GAINS)
    planning = {"link_source": [-1] + [0] * len(n),
                "link_alpha": [RADAR_GAINS[0]] + [V2V_GAINS[k][0] for k in n],
                "link_beta": [RADAR_GAINS[1]] + [V2V_GAINS[k][1] for k in n],
                "link_delay_s": [RADAR_GAINS[2]] + [V2V_GAINS[k][2] for k in n],
                "link_length": [1] + n, "link_length_sum_m": [0.0] * (len(n) + 1),
                "use_perception": True, "use_sim_time": True, "stats_file": str(out / "stats" / "planning.json"),
                "min_subscribers": 1}                                        # the recorder
    # the player starts once the nodes hear it, but the recorder may not hear them yet: perception holds its
    # reports until planning and the recorder match it (it ticks the held states afterwards)
    return {"planning_node": planning,
            "perception_node": {"use_sim_time": True, "calibrate_h_av": calibrate, "method": method,
                                "min_subscribers": 2,
                                "stats_file": str(out / "stats" / "perception.json")},
            "recorder_node": {"use_sim_time": True, "output": str(out),
                              "topics": ["/perception/links", "/planning/desired", "/diagnostics"]}}


def run_replay(bag: Path, out: Path, domain_id: int, rate: float = 1.0, calibrate: bool = False,
               timeout_s: float | None = None, method: str = "posterior") -> dict:
    """Play ``bag`` through perception and planning, record to ``out``; returns the report."""
    reader = open_bag(bag)
    duration = reader.duration / 1e9
    reader.close()
    (out / "params").mkdir(parents=True, exist_ok=True)
    (out / "logs").mkdir(exist_ok=True)
    (out / "stats").mkdir(exist_ok=True)
    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONUNBUFFERED="1")
    procs = []
    try:
        for node, values in replay_parameters(out, calibrate, method).items():
            path = out / "params" / f"{node}.yaml"
            path.write_text(yaml.safe_dump({node: {"ros__parameters": values}}))
            with open(out / "logs" / f"{node}.log", "w") as fh:
                procs.append((node, subprocess.Popen([str(find_executable("ccc_ros", node)), "--ros-args",
                                                       "--params-file", str(path)], stdout=fh,
                                                      stderr=subprocess.STDOUT, env=env, start_new_session=True)))
        time.sleep(3.0)                      # discovery; the player also waits for its subscribers
        with open(out / "logs" / "player.log", "w") as fh:
            player = subprocess.run([str(find_executable("ccc_ros", "player_node")), str(bag), "--clock",
                                     "--rate", str(rate), "--wait-subscribers", "20"], stdout=fh,
                                    stderr=subprocess.STDOUT, env=env,
                                    timeout=timeout_s or (duration / rate + 120.0))
        if player.returncode != 0:
            raise BagError(f"{bag}: the player failed (code {player.returncode}, log {out / 'logs' / 'player.log'})")
        dead = [n for n, p in procs if p.poll() is not None]
        if dead:
            raise BagError(f"replay: {', '.join(dead)} died (logs in {out / 'logs'})")
        time.sleep(1.0)
    finally:
        for _, p in procs:
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
        for _, p in procs:
            try:
                p.wait(15)
            except subprocess.TimeoutExpired:
                p.kill()
    return {"method": method, **perception_report(out)}


def perception_report(bag: Path) -> dict:
    """Per sender (BSM temporary id): causal_first_s, link_length (final, counted from the vehicle ahead as in
    the dissertation's n), link_converged_s, prediction_rms_mps; times relative to the first report."""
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
                                                           "link_converged_s": None, "prediction_rms_mps": None})
            if s.causal and rec["causal_first_s"] is None:
                rec["causal_first_s"] = round(t - t0, 3)
            if s.converged and rec["link_converged_s"] is None:
                rec["link_converged_s"] = round(t - t0, 3)
            rec["link_length"] = (s.link_length - 1) if s.link_length > 0 else None
            if s.prediction_rms >= 0 and math.isfinite(s.prediction_rms):
                rec["prediction_rms_mps"] = round(s.prediction_rms, 4)
    return {"senders": senders, "used_by_planning": sorted({int(x) for x in assigned})}


def write_report(report: dict, path: Path) -> None:
    """The report as JSON."""
    path.write_text(json.dumps(report, indent=1) + "\n")
