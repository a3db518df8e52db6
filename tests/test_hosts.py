"""The graph beyond one machine: a run owns its DDS domain, and the three-truck graph split over three emulated
hosts (network namespaces on a bridge, tools/netns.py) gives the single-host bag, with multicast discovery on
the subnet and with the Fast DDS Discovery Server on the first host and no multicast route.

Placement: the sim and the recorder on host 1, truck 2's nodes on host 2, trucks 4 and 6 on host 3. Lockstep
makes the world's steps depend only on the messages, not on where the nodes run, so /sim/truth is the same.
"""
from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import time

import numpy as np
import pytest

from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.launch import dds
from ccc_ros.launch.graph import find_executable

from tools import netns  # the repository's tools/ (the emulated hosts); the repository root is on sys.path

from .conftest import REPO, ccc, unique_domain_id

pytestmark = pytest.mark.graph

SCENARIO = REPO / "scenarios" / "three_trucks.yaml"
DURATION = 6.0
STEP = 0.02
PARTS = {1: "sim,recorder", 2: "truck:2", 3: "truck:4,truck:6"}




NO_NETNS = netns.namespaces_unavailable()


def _truth(bag) -> dict[int, np.ndarray]:
    """Step -> every vehicle's position on /sim/truth."""
    return {round(stamp_s(m.header.stamp) / STEP): np.asarray(m.position)
            for topic, _, m in read_messages(bag) if topic == "/sim/truth"}


def _ccc_cmd(*args: str) -> list[str]:
    return [sys.executable, str(find_executable("ccc_ros", "ccc")), *args]


# ---- one domain, two runs --------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The single-host run (one process per node); while it runs, a second run asks for its domain."""
    bag = tmp_path_factory.mktemp("hosts") / "single"
    domain = unique_domain_id()
    first = subprocess.Popen(_ccc_cmd("run", str(SCENARIO), "--bag", str(bag), "--duration", str(DURATION),
                                      "--domain-id", str(domain), "--json", "--quiet"),
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        # the second run starts once the first one's sim node exists (its first log line)
        log = bag / "logs" / "sim_node.log"
        deadline = time.monotonic() + 180.0
        while time.monotonic() < deadline and first.poll() is None:
            if log.exists() and "scenario" in log.read_text(errors="replace"):
                break
            time.sleep(0.2)
        # the first run's sim is held (SIGSTOP) while the second asks: in lockstep the whole first run then waits
        # for it, so the second sees a live graph however quickly the first would otherwise finish, and the
        # first run's numbers do not change
        import signal
        from ccc_ros.launch.faults import node_pid
        sim = node_pid(bag, "sim_node")
        os.kill(sim, signal.SIGSTOP)
        try:
            second = ccc("run", str(SCENARIO), "--bag", str(bag.parent / "second"), "--duration", str(DURATION),
                         "--domain-id", str(domain), "--quiet")
        finally:
            os.kill(sim, signal.SIGCONT)
        out, err = first.communicate(timeout=300)
    finally:
        if first.poll() is None:
            first.kill()
    assert first.returncode == 0, err[-3000:]
    return {"bag": bag, "summary": json.loads(out), "second": second, "domain": domain}


def test_second_run_on_a_domain_is_refused(reference):
    second, domain = reference["second"], reference["domain"]
    assert second.returncode == 2, second.stderr[-2000:]
    assert f"ROS_DOMAIN_ID={domain} is in use" in second.stderr
    # it names what it saw: the first run's nodes (as many as it saw before it stopped listening)
    assert re.search(r"nodes (/sim_node|/recorder_node|/truck_[246]/\w+_node)", second.stderr), second.stderr
    assert not (reference["bag"].parent / "second" / "metadata.yaml").exists()   # it started nothing


def test_first_run_is_unaffected(reference):
    s = reference["summary"]
    assert s["completed"] and not s["failed_nodes"]
    assert s["dds"]["domain_id"] == reference["domain"]
    for truck in ("2", "4", "6"):
        assert s["trucks"][truck]["lockstep"]["late_inputs"] == {"radar": 0, "bsm": 0}
    truth = _truth(reference["bag"])
    assert len(truth) == round(DURATION / STEP) + 1     # every step of the 6 s recorded


def test_default_domain_is_an_exported_one(monkeypatch):
    monkeypatch.setenv("ROS_DOMAIN_ID", "77")
    assert dds.default_domain_id(dds.Discovery("localhost")) == 77
    monkeypatch.setenv("ROS_DOMAIN_ID", "seven")
    with pytest.raises(dds.DiscoveryError, match="ROS_DOMAIN_ID: 'seven'"):
        dds.default_domain_id(dds.Discovery("localhost"))


def test_discovery_and_role_options():
    assert dds.parse_discovery("subnet").env() == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
    d = dds.parse_discovery("server=10.0.0.1:11811,10.0.0.2:11900")
    assert d.env(super_client=True)["ROS_DISCOVERY_SERVER"] == "10.0.0.1:11811;10.0.0.2:11900"
    assert d.env(super_client=True)["ROS_SUPER_CLIENT"] == "TRUE" and not d.start_server
    assert dds.parse_discovery("server").start_server
    with pytest.raises(dds.DiscoveryError, match="port 'x'"):
        dds.parse_discovery("server=10.0.0.1:x")
    with pytest.raises(dds.DiscoveryError, match="'multicast'"):
        dds.parse_discovery("multicast")
    assert dds.parse_roles("sim,truck:4", [2, 4, 6]) == {"sim", "truck:4"}
    with pytest.raises(dds.DiscoveryError, match="vehicles 2, 4, 6"):
        dds.parse_roles("truck:3", [2, 4, 6])


def test_launcher_started_discovery_server(tmp_path):
    """``--discovery server`` alone: the launcher's own server on a free port of 127.0.0.1, stopped at the end."""
    out = ccc("run", str(REPO / "scenarios" / "default.yaml"), "--bag", str(tmp_path / "ds"), "--duration", "1",
              "--discovery", "server", "--json", "--quiet")   # no --domain-id: a free one is picked
    assert out.returncode == 0, out.stderr[-3000:]
    s = json.loads(out.stdout)
    assert s["completed"] and s["dds"]["discovery"].startswith("server=127.0.0.1:")
    assert "Server is running" in (tmp_path / "ds" / "logs" / "discovery_server.log").read_text()
    port = s["dds"]["discovery"].split(":")[1].split()[0]
    assert not [p for p in subprocess.run(["pgrep", "-af", "fast-discovery-server"], capture_output=True,
                                          text=True).stdout.splitlines() if f"-p {port}" in p]


# ---- emulated hosts --------------------------------------------------------------------------------------------
needs_netns = pytest.mark.skipif(NO_NETNS is not None, reason=f"no emulated hosts: {NO_NETNS}")


@needs_netns
def test_hosts_are_removed_after_a_failure():
    with pytest.raises(RuntimeError, match="boom"):
        with netns.Hosts(2, name=f"ccc{__import__('os').getpid() % 100000}f") as hosts:
            name = hosts.name
            assert hosts.run(2, ["ip", "-o", "addr", "show", "eth0"], capture_output=True, text=True
                             ).stdout.count(hosts.address(2)) == 1
            raise RuntimeError("boom")
    assert not [n for n in netns.list_namespaces() if n.startswith(name + "-")]
    assert not [n for n in netns.list_links() if n.startswith(name)]


@needs_netns
def test_hosts_are_removed_after_ctrl_c():
    import os
    import signal
    name = f"ccc{os.getpid() % 100000}c"
    proc = subprocess.Popen([sys.executable, str(REPO / "tools" / "netns.py"), "run", "2", "--name", name, "--",
                             "sleep", "60"], start_new_session=True)
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and len([n for n in netns.list_namespaces() if n.startswith(name)]) < 2:
        time.sleep(0.1)
    os.killpg(proc.pid, signal.SIGINT)
    assert proc.wait(30) == 130
    assert not [n for n in netns.list_namespaces() if n.startswith(name + "-")]
    assert not [n for n in netns.list_links() if n.startswith(name)]


@needs_netns
@pytest.mark.parametrize("mode", ["subnet", "server"])
def test_split_graph_gives_the_single_host_bag(reference, tmp_path, mode):
    import os
    name = f"ccc{os.getpid() % 100000}{mode[0]}"
    parts = netns.run_split_graph(_ccc_cmd(), SCENARIO, PARTS, mode, tmp_path, unique_domain_id(),
                                  ("--duration", str(DURATION)), name=name)
    assert not [n for n in netns.list_namespaces() if n.startswith(name + "-")]
    # every part's exit code and the tail of each failed part's stderr (the one that failed first stops the rest)
    assert all(part["rc"] == 0 for part in parts.values()), "\n".join(
        f"host {k}: rc {part['rc']}: {part['stderr'][-1500:]}" for k, part in parts.items() if part["rc"] != 0)
    for k, part in parts.items():
        assert part["summary"]["completed"]
        assert part["summary"]["dds"]["split"]
    # each part ran its own nodes only, and heard the topics its nodes subscribe to
    assert parts[1]["summary"]["dds"]["ran"] == ["recorder_node", "sim_node"]
    assert parts[2]["summary"]["dds"]["ran"] == ["truck_2.perception_node", "truck_2.planning_node",
                                                 "truck_2.execution_node"]
    assert {k.split(".")[0] for k in parts[3]["summary"]["dds"]["ran"]} == {"truck_4", "truck_6"}
    steps = round(DURATION / STEP)
    heard = parts[2]["summary"]["dds"]["heard"]
    assert heard["/truck_2/vehicle/state"] >= 3 * steps      # perception, planning and execution: every state
    assert not any(t.startswith(("/truck_4", "/truck_6")) for t in heard)
    lockstep = {i: block["lockstep"] for k in (2, 3) for i, block in parts[k]["summary"]["trucks"].items()}
    assert sorted(lockstep) == ["2", "4", "6"]
    assert all(b["late_inputs"] == {"radar": 0, "bsm": 0} for b in lockstep.values()), lockstep
    assert parts[1]["summary"]["dds"]["startup_s"] > 0
    ref, got = _truth(reference["bag"]), _truth(tmp_path / "host1")
    assert sorted(got) == sorted(ref)
    worst = max(float(np.max(np.abs(got[k] - ref[k]))) for k in ref)
    # a state execution answered without its plan (unmatched_states: planning starved past lockstep_wait_s on
    # an overloaded machine) changes the world, and the message says so
    single = {i: t["lockstep"]["unmatched_states"] for i, t in reference["summary"]["trucks"].items()}
    # lockstep promises identical numbers when every step of every truck used its own inputs; a run that answered
    # a state without its plan is held to 1 mm (the plan one step older carried to the state: 5e-6 m of x_d a step)
    exact = all(b["exact"] for b in lockstep.values()) and \
        all(t["lockstep"]["exact"] for t in reference["summary"]["trucks"].values())
    assert worst <= (1e-6 if exact else 1e-3), (f"{mode}: /sim/truth differs from the single-host run by {worst:.3g} m; unmatched "
                           f"states {({i: b['unmatched_states'] for i, b in lockstep.items()})}, single host {single}")


def test_which_nodes_a_part_accepts_on_its_domain(tmp_path):
    """A part of a split graph accepts the other parts' nodes (and their helper nodes), refuses its own (started
    twice) and anything else; a whole-graph run accepts nothing but a concurrent probe that gives way to it."""
    from ccc_ros.launch.graph import Graph, RunOptions
    from ccc_ros.network import load_network
    network = load_network(SCENARIO)
    part = Graph(network, RunOptions(scenario=SCENARIO, run_dir=tmp_path, roles=dds.parse_roles("truck:2",
                                                                                                [2, 4, 6])))
    assert part.split()
    assert part.own_node("/sim_node") and part.own_node("/truck_4/planning_node_bsm_reader")
    assert not part.own_node("/truck_2/planning_node") and not part.own_node("/talker")
    whole = Graph(network, RunOptions(scenario=SCENARIO, run_dir=tmp_path))
    assert not whole.split() and not whole.own_node("/sim_node")
    assert whole.own_node(f"/{dds.PROBE_NODE}_{10 ** 9}") and not whole.own_node(f"/{dds.PROBE_NODE}_1")
