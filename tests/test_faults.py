"""Faults in a multi-process run: SIGKILLed nodes, the recorder's crash safety, respawn and fallbacks."""
from __future__ import annotations

import json
import math
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.launch import faults
from ccc_ros.launch.graph import find_executable

from .conftest import ccc, unique_domain_id
from .test_graph import SCENARIO


def start_run(tmp_path, duration=30.0, *extra):
    data = yaml.safe_load(yaml.safe_dump(SCENARIO))
    data["duration"] = duration
    data["channel"]["loss"] = 0.0
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(data))
    bag = tmp_path / "run"
    exe = find_executable("ccc_ros", "ccc")
    proc = subprocess.Popen([sys.executable, str(exe), "run", str(scenario), "--bag", str(bag), "--json",
                             "--domain-id", str(unique_domain_id()), *extra],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    return proc, bag


def node_pid(bag, node):
    """The pid of a node of this run (matched by its params file)."""
    return faults.node_pid(bag, node)


def proc_stat(pid) -> list[str]:
    """The fields of /proc/PID/stat after the command name (state first, then the parent id); OSError if gone."""
    with open(f"/proc/{pid}/stat") as fh:
        return fh.read().rsplit(")", 1)[1].split()


def descendants(pid: int) -> list[int]:
    """Every process below ``pid`` (from /proc's parent ids)."""
    import os
    parent = {}
    for entry in os.listdir("/proc"):
        if entry.isdigit():
            try:
                parent[int(entry)] = int(proc_stat(entry)[1])
            except OSError:
                continue
    out, todo = [], [pid]
    while todo:
        top = todo.pop()
        kids = [p for p, pp in parent.items() if pp == top]
        out += kids
        todo += kids
    return out


def running(pids: list[int]) -> dict[int, str]:
    """{pid: "state command"} of those of ``pids`` still running (a zombie has exited: reaping it is its new
    parent's business, and the container's init may not do it)."""
    out = {}
    for pid in pids:
        try:
            state = proc_stat(pid)[0]
            with open(f"/proc/{pid}/cmdline") as fh:
                cmd = fh.read().replace("\0", " ")[:120]
        except OSError:
            continue
        if state != "Z":
            out[pid] = f"{state} {cmd}"
    return out


def wait_for_sim_time(bag, t_sim, timeout=90.0):
    """Wait until the sim has passed t_sim (the newest /clock the recorder flushed to the bag)."""
    faults.wait_for_sim_time(bag, t_sim, timeout)


def test_sigkilled_recorder_leaves_a_bag_that_reindexes_with_at_most_a_second_lost(tmp_path):
    proc, bag = start_run(tmp_path, 25.0)
    wait_for_sim_time(bag, 8.0)
    pid = node_pid(bag, "recorder_node")
    import os
    os.kill(pid, signal.SIGKILL)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "recorder_node exited with code -9" in err
    assert not (bag / "metadata.yaml").exists()
    sim = json.loads((bag / "stats" / "sim_node.json").read_text())
    result = ccc("bag", "reindex", str(bag))
    assert result.returncode == 0, result.stderr
    # the newest recovered /clock, read as wait_for_sim_time reads it: the Clock message's own time (its log
    # time is the recorder's clock when it took it, which can still be the step before)
    last = max(stamp_s(msg.clock) for _, _, msg in read_messages(bag, ["/clock"]))
    # the sim ran on a little after the kill (until the launcher stopped it): what is lost is at most ~1 s
    # of sim time plus what the sim did between the kill and its stop
    stopped = sim["sim_time_s_at_exit"]
    assert 8.0 <= last <= stopped
    assert stopped - last < 1.0 + 0.5 * max(1.0, sim.get("realtime_factor") or 4.0)


def test_dead_planning_node_is_named_and_the_bag_is_complete(tmp_path):
    proc, bag = start_run(tmp_path, 25.0)
    wait_for_sim_time(bag, 5.0)
    import os
    os.kill(node_pid(bag, "planning_node"), signal.SIGKILL)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1
    assert "planning_node exited with code -9" in err
    summary = json.loads(out)
    assert summary["failed_nodes"] == ["planning_node"]
    assert (bag / "metadata.yaml").exists()            # the recorder closed the bag
    assert summary["collision"] is False


def test_a_sigkilled_perception_node_leaves_no_fit_worker_behind(tmp_path):
    """The identifier's fit worker (and multiprocessing's resource tracker) go with their node even when it
    cannot shut them down: before, a SIGKILLed perception_node left both running for good."""
    proc, bag = start_run(tmp_path, 25.0)
    wait_for_sim_time(bag, 5.0)
    pid = node_pid(bag, "perception_node")
    helpers = descendants(pid)
    assert helpers
    import os
    os.kill(pid, signal.SIGKILL)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "perception_node exited with code -9" in err
    # perception is not on the control path: the truck drove the scenario to its end without it
    summary = json.loads(out)
    assert summary["completed"] and [d["node"] for d in summary["dead_nodes"]] == ["perception_node"]
    deadline = time.monotonic() + 10.0
    while time.monotonic() < deadline and running(helpers):
        time.sleep(0.2)
    assert not running(helpers)


@pytest.mark.parametrize("node", ["planning_node", "execution_node", "recorder_node"])
def test_respawn_after_kill_keeps_the_truck_safe_and_commanded(tmp_path, node):
    # the planner case needs sim time for the fallback and the restarted planner's catch-up: while the
    # planner is gone execution answers at once, so the world runs on quickly (one run in about ten had the
    # planner back only after the 60 s it used to run: 90 s)
    duration = 90.0 if node == "planning_node" else 25.0
    proc, bag = start_run(tmp_path, duration, "--respawn")
    wait_for_sim_time(bag, 10.0)
    import os
    os.kill(node_pid(bag, node), signal.SIGKILL)
    out, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err[-3000:]
    summary = json.loads(out)
    assert [r["node"] for r in summary["respawned"]] == [node]
    if node == "recorder_node":
        assert ccc("bag", "reindex", str(bag)).returncode == 0
        assert (bag / "respawn_1" / "metadata.yaml").exists()
        return
    assert summary["completed"] and summary["collision"] is False
    stamps = np.array(sorted(stamp_s(m.header.stamp) for _, _, m in read_messages(bag, ["/execution/command"])))
    # one command per 20 ms step throughout: the command topic never went silent in sim time
    assert np.max(np.diff(stamps)) < 0.3 and stamps[-1] == pytest.approx(duration)
    # the topic counts add up across the restart: each instance has its own stats file, flushed every second
    # (after the callback it is in: on a loaded machine up to about two seconds apart), so the killed one misses
    # at most its last two seconds of messages (50 a second at 50 Hz in real time, rtf times that in lockstep)
    topic = {"planning_node": "/planning/desired", "execution_node": "/execution/command"}[node]
    recorded = sum(1 for _ in read_messages(bag, [topic]))
    published = summary["topics"][topic]["published"]
    rtf = json.loads((bag / "stats" / "sim_node.json").read_text())["realtime_factor"]
    assert 0 <= recorded - published <= 50 * max(1.0, rtf) * 2.0, (recorded, published, rtf)
    if node == "planning_node":
        # while the planner was gone (> 0.3 s of sim time without a plan) the truck braked at the bounded
        # fallback rate (2 m/s^2); it tracked the plan again once the planner was back
        cmds = [(stamp_s(m.header.stamp), m.fallback) for _, _, m in read_messages(bag, ["/execution/command"])]
        t = np.array([c[0] for c in cmds])
        fb = np.array([c[1] for c in cmds]) & (t > 1.0)
        assert fb.any() and not fb[-1]
        state = {stamp_s(m.header.stamp): m.acceleration for _, _, m in read_messages(bag, ["/vehicle/state"])}
        # the state at the first fallback step still shows the previous command: skip it; the ramp-in with
        # the controller's too-heavy mass estimate overshoots the nominal 2 m/s^2 by up to ~0.6 m/s^2
        acc = np.array([state[x] for x in t[fb][1:] if x in state])
        assert acc.min() > -3.0 and -2.4 < np.median(acc[acc < -0.5]) < -1.6



def test_a_respawned_perception_node_costs_one_wait_and_no_stale_link(tmp_path):
    """Perception mode (the cut-in scenario): perception_node is SIGKILLed after it filled the slot (47.0 s).
    Planning waits 0.3 s once, then runs on without it; 1 s of sim time after the newest report the slot is
    emptied (radar only), not kept for the tens of seconds the new node needs to start and detect again; the
    run is not called exact."""
    import os
    from .conftest import REPO
    bag = tmp_path / "run"
    exe = find_executable("ccc_ros", "ccc")
    proc = subprocess.Popen([sys.executable, str(exe), "run", str(REPO / "scenarios" / "perception_5_6_cut_in.yaml"),
                             "--duration", "90", "--respawn", "--bag", str(bag), "--json",
                             "--domain-id", str(unique_domain_id())],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    wait_for_sim_time(bag, 50.0, timeout=200)
    os.kill(node_pid(bag, "perception_node"), signal.SIGKILL)
    out, err = proc.communicate(timeout=400)
    assert proc.returncode == 0, err[-3000:]
    summary = json.loads(out)
    assert summary["completed"] and summary["collision"] is False
    assert [r["node"] for r in summary["respawned"]] == ["perception_node"]
    assert summary["lockstep"]["exact"] is False and summary["lockstep"]["perception_wait_timeouts"] == 1
    plan = json.loads((bag / "stats" / "planning_node.json").read_text())
    steps = [(a["link_length"], a["sender"]) for a in plan["perception_assignments"]]
    assert steps[:2] == [(3, 1), (3, None)] and plan["perception_timeouts"] >= 1, plan["perception_assignments"]
    emptied = plan["perception_assignments"][1]["time"]
    reports = sorted(stamp_s(m.header.stamp) for _, _, m in read_messages(bag, ["/perception/links"]))
    newest = max(r for r in reports if r < emptied)        # the dead node's last report
    assert 50.0 < newest and emptied == pytest.approx(newest + 1.0 + 0.02, abs=0.021)
    used = [stamp_s(m.header.stamp) for _, _, m in read_messages(bag, ["/planning/desired"])
            if any(lk.source_id == 1 and not lk.radar for lk in m.links)]
    refilled = [a["time"] for a in plan["perception_assignments"][2:] if a["sender"] == 1]
    assert not [t for t in used if emptied <= t < (refilled[0] + 0.1 if refilled else math.inf)]
    stamps = np.array(sorted(stamp_s(m.header.stamp) for _, _, m in read_messages(bag, ["/execution/command"])))
    assert np.max(np.diff(stamps)) < 0.3 and stamps[-1] == pytest.approx(90.0)


def test_ctrl_c_stops_every_node_cleanly_and_the_bag_keeps_everything_the_sim_sent(tmp_path):
    """Ctrl-C of ``ccc run``: exit code 130, the summary says interrupted, every node wrote its stats, the bag is
    closed and holds every /sim/truth and /vehicle/state message the sim published, and no node's log shows
    a traceback (rclpy's own signal handlers used to shut the context down under a running callback)."""
    proc, bag = start_run(tmp_path, 60.0)
    wait_for_sim_time(bag, 8.0)
    helpers = descendants(node_pid(bag, "perception_node"))      # its fit worker and resource tracker
    assert helpers, "perception_node runs its identifier fits in a worker process"
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=120)
    assert proc.returncode == 130, err[-3000:]
    # the worker's watch thread looks at its parent once a second: poll past that, do not sleep and hope
    deadline = time.monotonic() + 10.0
    while running(helpers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not running(helpers), "a fit worker outlived its node"
    summary = json.loads(out)
    assert summary["interrupted"] is True and summary["completed"] is False and summary["failed_nodes"] == []
    assert (bag / "metadata.yaml").exists()
    stats = {p.stem: json.loads(p.read_text()) for p in (bag / "stats").glob("*.json")}
    assert set(stats) >= {"sim_node", "planning_node", "execution_node", "perception_node", "recorder_node"}
    for topic in ("/sim/truth", "/vehicle/state"):
        recorded = sum(1 for _ in read_messages(bag, [topic]))
        assert recorded == stats["sim_node"]["published"][topic] > 8.0 / 0.02, topic
    for log in (bag / "logs").glob("*.log"):
        text = log.read_text()
        assert "Traceback" not in text and "FATAL" not in text, (log.name, text[-2000:])
