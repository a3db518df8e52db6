"""Three CCC trucks in one graph (scenarios/three_trucks.yaml): namespaced node trios, composition, a fault in one
truck. Lockstep makes every run of the same scenario and seed the same numbers, whatever the placement of the
nodes in processes; the in-process loop steps the same truck stacks."""
from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import numpy as np
import pytest

from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.launch.faults import Fault, run_with_fault
from ccc_ros.launch.graph import find_executable
from ccc_ros.network import load_network

from .conftest import REPO, unique_domain_id

pytestmark = pytest.mark.graph

SCENARIO = REPO / "scenarios" / "three_trucks.yaml"
TRUCKS = (2, 4, 6)
DURATION = 6.0
STEP = 0.02
# Lockstep promises the same numbers when every step used its own inputs (each truck's exactness counters). A
# run on a loaded machine that answered a state without its plan (planning starved past execution's 0.5 s wait)
# used the plan one step older carried to the state instead: off by |du/dt| dt^3 / 6 = 5e-6 m of x_d per such
# step, which the ASMC tracks back. Such a run is held to 1 mm.
INEXACT_BOUND_M = 1e-3
TRUCK_TOPICS = ("v2x/bsm", "radar/lead", "vehicle/state", "planning/desired", "execution/command",
                "perception/links")


def _exact(*summaries) -> bool:
    """Every truck of every run used its own inputs at every step."""
    return all(t["lockstep"]["exact"] for s in summaries for t in s["trucks"].values())


def _values(bag) -> dict:
    """(topic, step) -> the numbers of every stamped message the runs must agree on."""
    out = {}
    for topic, _, m in read_messages(bag):
        if topic == "/sim/truth":
            out[topic, round(stamp_s(m.header.stamp) / STEP)] = np.concatenate([m.position, m.speed])
        elif topic.endswith("/execution/command"):
            out[topic, round(stamp_s(m.header.stamp) / STEP)] = np.array([m.engine_torque, m.brake_force, m.gear])
        elif topic.endswith("/planning/desired"):
            out[topic, round(stamp_s(m.header.stamp) / STEP)] = np.array([m.position, m.speed, m.acceleration])
    return out


def _graph_seen(domain: int, proc: subprocess.Popen, run_dir, timeout: float = 120.0) -> tuple[set, set]:
    """The topics and nodes rclpy's graph API shows on ``domain`` once every truck's trio and its topics are up
    (or at ``timeout``, or when the run ends: the test then names what was missing). It looks only
    after the launcher has claimed the domain (its run folder's logs/ appears then): a node already on the
    domain would be another run's to the launcher, which refuses to share it."""
    import rclpy
    from rclpy.node import Node
    want = {f"/truck_{i}/{t}" for i in TRUCKS for t in TRUCK_TOPICS}
    # a node's name arrives with its participant's discovery data, its topics with its endpoints': under load
    # one can be seen well before the other, so wait for both
    want_nodes = {f"/truck_{i}/{n}" for i in TRUCKS for n in ("perception_node", "planning_node", "execution_node")}
    deadline = time.monotonic() + timeout
    while not (run_dir / "logs").exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.1)
    previous = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE")
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"      # the graph's processes, on this host
    ctx = rclpy.Context()
    try:
        rclpy.init(context=ctx, domain_id=domain)
        node = Node("graph_probe", context=ctx)
        topics, nodes = set(), set()
        while time.monotonic() < deadline and proc.poll() is None:
            topics = {name for name, _ in node.get_topic_names_and_types()}
            nodes = {f"{ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces()}
            if want <= topics and want_nodes <= nodes:
                break
            time.sleep(0.2)
        node.destroy_node()
        return topics, nodes
    finally:
        rclpy.try_shutdown(context=ctx)
        if previous is None:
            os.environ.pop("ROS_AUTOMATIC_DISCOVERY_RANGE", None)
        else:
            os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = previous


@pytest.fixture(scope="module")
def node_run(tmp_path_factory):
    """One process per node: the bag, the summary and what the graph API showed while it ran."""
    bag = tmp_path_factory.mktemp("trucks") / "node"
    domain = unique_domain_id()
    proc = subprocess.Popen([sys.executable, str(find_executable("ccc_ros", "ccc")), "run", str(SCENARIO),
                             "--bag", str(bag), "--duration", str(DURATION), "--domain-id", str(domain), "--json",
                             "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        seen = _graph_seen(domain, proc, bag)
        out, err = proc.communicate(timeout=600)
    except BaseException:
        proc.kill()
        proc.communicate()
        raise
    assert proc.returncode == 0, err[-3000:]
    return bag, json.loads(out), seen


def test_three_trucks_through_the_graph_are_the_in_process_run(node_run):
    from ccc_studies.inprocess import run_in_process
    bag, summary, _ = node_run
    r = run_in_process(load_network(SCENARIO), duration=DURATION)
    values = _values(bag)
    truth = {k: v for (topic, k), v in values.items() if topic == "/sim/truth"}
    assert len(truth) == round(DURATION / STEP) + 1
    n = len(r.lengths)
    exact = _exact(summary)
    # every vehicle, trucks included, to 1e-6 m at every step
    assert max(np.abs(v[:n] - r.positions[k]).max() for k, v in truth.items()) < (1e-6 if exact else INEXACT_BOUND_M)
    for i in TRUCKS:
        torque = {k: v[0] for (topic, k), v in values.items() if topic == f"/truck_{i}/execution/command"}
        assert len(torque) == len(truth)
        if exact:
            assert max(abs(t - r.trucks[i].engine_torque[k]) for k, t in torque.items()) < 1e-6 * 2314.3
        assert summary["trucks"][str(i)]["min_gap_m"] == pytest.approx(r.metrics(truck=i)["min_gap_m"],
                                                                       abs=1e-6 if exact else INEXACT_BOUND_M)
    # the top level keeps the single-truck keys, for the first truck
    assert summary["min_gap_m"] == summary["trucks"]["2"]["min_gap_m"]


def test_the_graph_api_shows_each_trucks_namespaced_nodes_and_topics(node_run):
    _, _, (topics, nodes) = node_run
    for i in TRUCKS:
        assert {f"/truck_{i}/{t}" for t in TRUCK_TOPICS} <= topics, sorted(topics)
        assert {f"/truck_{i}/{n}" for n in ("perception_node", "planning_node", "execution_node")} <= nodes, nodes
    assert {"/clock", "/sim/truth", "/diagnostics"} <= topics
    assert not {"/vehicle/state", "/execution/command"} & topics      # no truck at the root


@pytest.mark.parametrize("processes", ["truck", "one"])
def test_composed_processes_give_the_same_bag(node_run, tmp_path, processes):
    bag, reference, _ = node_run
    code, summary, err = run_with_fault(SCENARIO, tmp_path / processes, None, "--duration", str(DURATION),
                                        "--processes", processes, "--domain-id", str(unique_domain_id()))
    assert code == 0, err[-3000:]
    logs = sorted(p.name for p in (tmp_path / processes / "logs").iterdir())
    assert logs == (["graph.log"] if processes == "one" else
                    ["recorder_node.log", "sim_node.log", "truck_2.log", "truck_4.log", "truck_6.log"])
    a, b = _values(bag), _values(tmp_path / processes)
    assert a.keys() == b.keys()
    if _exact(reference, summary):
        assert max(np.abs(a[k] - b[k]).max() for k in a) == 0.0
    else:
        assert max(np.abs(a[k] - b[k]).max() for k in a if k[0] == "/sim/truth") < INEXACT_BOUND_M


def test_a_killed_planning_node_of_one_truck_leaves_the_other_trucks_commanded(node_run, tmp_path):
    bag, _, _ = node_run
    run_dir = tmp_path / "kill"
    code, summary, err = run_with_fault(SCENARIO, run_dir, Fault("truck_4.planning_node", "kill", 2.0),
                                        "--duration", str(DURATION), "--respawn",
                                        "--domain-id", str(unique_domain_id()))
    assert code == 0, err[-3000:]
    assert [r["node"] for r in summary["respawned"]] == ["truck_4.planning_node"]
    a, b = _values(bag), _values(run_dir)
    steps = round(DURATION / STEP) + 1
    # The truck ahead of the fault does not see it: its commands are those of the undisturbed run, to the bit,
    # as long as each step had its own plan. A step answered without it (its planner starved past execution's
    # 0.5 s wait while the respawned node starts, on a loaded machine) uses the plan one step older carried to
    # the state: that plan is off by at most |du/dt| dt^3 / 6 = 4 m/s^3 (0.02 s)^3 / 6 = 5e-6 m of x_d
    # per such step, which the ASMC tracks back; 1 mm of truck position bounds it.
    ahead = sorted(k for k in a if k[0] == "/truck_2/execution/command")
    assert len(ahead) == steps and len([k for k in b if k[0] == "/truck_2/execution/command"]) == steps
    if summary["trucks"]["2"]["lockstep"]["unmatched_states"] == 0:
        assert all(np.array_equal(a[k], b[k]) for k in ahead)
    truth_a = {k: v for (topic, k), v in a.items() if topic == "/sim/truth"}
    truth_b = {k: v for (topic, k), v in b.items() if topic == "/sim/truth"}
    assert max(abs(truth_a[k][2] - truth_b[k][2]) for k in truth_a) < 1e-3
    # the truck behind drives after a truck whose planner died, so its numbers differ; but its own software
    # commanded every state without falling back
    assert len([k for k in b if k[0] == "/truck_6/execution/command"]) == steps
    assert summary["trucks"]["6"]["fallback_steps"] == 0 and summary["trucks"]["2"]["fallback_steps"] == 0
    # the truck whose planner died was commanded at every step too (execution's fallback, then the new planner)
    assert len([k for k in b if k[0] == "/truck_4/execution/command"]) == steps
    assert summary["trucks"]["4"]["fallback_steps"] > 0 and not summary["collision"]


def test_replay_of_one_truck_of_a_many_truck_bag(node_run, tmp_path):
    """``ccc replay --truck 4``: truck 4's recorded BSMs, radar and state go through perception and planning; the
    report covers exactly the senders truck 4's radio heard (not those of trucks 2 and 6)."""
    from .conftest import ccc
    bag, _, _ = node_run
    heard = {str(m.temporary_id) for _, _, m in read_messages(bag, ["/truck_4/v2x/bsm"])}
    proc = ccc("replay", str(bag), "--truck", "4", "--out", str(tmp_path / "replay"), "--rate", "2", "--quiet",
               "--domain-id", str(unique_domain_id()))
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(proc.stdout)
    assert set(report["senders"]) == heard and len(heard) >= 3
    bad = ccc("replay", str(bag), "--truck", "3", "--out", str(tmp_path / "bad"), "--quiet")
    assert bad.returncode == 2 and "no truck 3 (its trucks: 2, 4, 6)" in bad.stderr


def test_a_chain_without_a_truck_runs_as_the_sim_alone(tmp_path):
    """No CCC truck (the chapter-3 chains): ``ccc run`` records the sim alone and says so; the chain is the
    in-process world's to 1e-6 m."""
    from ccc_studies.inprocess import run_in_process
    scenario = REPO / "scenarios" / "nonlinear_41_benchmark_sinusoid.yaml"
    code, summary, err = run_with_fault(scenario, tmp_path / "chain", None, "--duration", "4",
                                        "--domain-id", str(unique_domain_id()))
    assert code == 0, err[-3000:]
    assert summary["completed"] and summary["design_check"] is None and "no CCC truck" in summary["sim_only"]
    assert "min_gap_m" not in summary and "trucks" not in summary
    truth = {round(stamp_s(m.header.stamp) / STEP): np.asarray(m.position)
             for _, _, m in read_messages(tmp_path / "chain", ["/sim/truth"])}
    r = run_in_process(load_network(scenario), duration=4.0)
    assert len(truth) == 201 and r.truck == -1
    assert max(np.abs(p - r.positions[k]).max() for k, p in truth.items()) < 1e-6
