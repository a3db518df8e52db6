"""The whole graph as separate processes over Fast DDS: timing, loss, latency, recording, determinism."""
from __future__ import annotations

import json
import math
from collections import defaultdict

import numpy as np
import pytest
import yaml

from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.launch.graph import find_executable

from .conftest import REPO, ccc, unique_domain_id

LOSS = 0.2
LATENCY = 0.1
DURATION = 20.0
SCENARIO = {
    "range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0},
    "vehicles": [
        {"length": 4.8, "broadcasts": True,
         "profile": {"kind": "sinusoid", "mean": 18.0, "amplitude": 2.0, "omega": 0.6}},
        {"length": 4.5, "broadcasts": True, "links": [{"from": 0, "alpha": 0.5, "beta": 0.7, "delay": 0.8}]},
        {"length": 4.0, "links": [{"from": 1, "alpha": 0.3, "beta": 0.6, "delay": 0.6}]},
        {"kind": "truck", "length": 12.0, "links": [{"from": 2, "alpha": 0.3, "beta": 0.5, "delay": 0.5},
                                                    {"from": 1, "alpha": 0.0, "beta": 1.0, "delay": 0.2},
                                                    {"from": 0, "alpha": 0.2, "beta": 0.2, "delay": 0.2}]},
    ],
    "channel": {"latency": LATENCY, "jitter": 0.0, "loss": LOSS, "range": 1000.0},
    "disturbances": True, "duration": DURATION, "seed": 7,
}
COMPARED = ("/sim/truth", "/v2x/bsm", "/radar/lead", "/vehicle/state", "/planning/desired", "/execution/command")


def _values(msg):
    """A message's field values as nested plain Python (for equality between runs)."""
    if hasattr(msg, "__dataclass_fields__"):
        return tuple((k, _values(getattr(msg, k))) for k in msg.__dataclass_fields__ if k != "__msgtype__")
    if isinstance(msg, np.ndarray):
        return tuple(msg.tolist())
    if isinstance(msg, (list, tuple)):
        return tuple(_values(m) for m in msg)
    if isinstance(msg, float) and math.isnan(msg):
        return "nan"          # NaN != NaN, but two NaNs in the same field are the same value here
    return msg


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two lockstep runs of the same scenario and seed."""
    base = tmp_path_factory.mktemp("graph")
    scenario = base / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(SCENARIO))
    out = []
    for k in range(2):
        bag = base / f"run{k}"
        proc = ccc("run", str(scenario), "--bag", str(bag), "--domain-id", str(unique_domain_id()), "--json")
        assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-2000:]
        out.append((bag, json.loads(proc.stdout)))
    return out


def test_summary_has_the_contract_fields(runs):
    _, summary = runs[0]
    for key in ("duration_s", "collision", "min_gap_m", "tracking_rms_gap_m", "tracking_rms_speed_mps",
                "speed_amplification", "torque_min_nm", "torque_max_nm", "gear_shifts", "realtime_factor",
                "topics"):
        assert key in summary, key
    assert summary["completed"] and summary["collision"] is False
    assert summary["duration_s"] == pytest.approx(DURATION)
    assert summary["min_gap_m"] > 5.0
    assert -500.0 - 1e-6 <= summary["torque_min_nm"] <= summary["torque_max_nm"] <= 2314.3 + 1e-6
    # the truck follows its desired state closely on this mild profile
    assert summary["tracking_rms_gap_m"] < 1.0
    assert summary["realtime_factor"] > 0      # its speed is measured by benchmarks/bench_graph.py, not asserted
    # every input was used in the step its stamp belongs to, every state answered with its own plan, and
    # perception's identifier models (if it fitted any in this short run) each attached at its fixed tick
    assert summary["lockstep"] == {"late_inputs": {"radar": 0, "bsm": 0}, "unmatched_states": 0,
                                   "late_guard_radar": 0, "resent_states": 0, "exact": True,
                                   "late_fits": 0, "reports_exact": True}


def test_bsms_are_10hz_lossy_and_arrive_after_the_latency(runs):
    bag, summary = runs[0]
    gen = defaultdict(list)
    ages = []
    for _, _, msg in read_messages(bag, ["/v2x/bsm"]):
        gen[msg.temporary_id].append((stamp_s(msg.generation_time), msg.msg_count))
        ages.append(stamp_s(msg.header.stamp) - stamp_s(msg.generation_time))
    assert sorted(gen) == [1, 2]                     # vehicles 0 and 1 broadcast (ids = index + 1)
    sent_per_sender = int(round(DURATION / 0.1)) + 1
    assert summary["channel"]["sent"] == 2 * sent_per_sender
    for sender, samples in gen.items():
        t = np.array([s[0] for s in samples])
        count = np.array([s[1] for s in samples])
        steps = np.round(t / 0.1)
        assert np.allclose(t, steps * 0.1, atol=1e-6)                      # generated on the 10 Hz grid
        assert np.all((count - steps) % 128 == count[0] - steps[0])         # msg_count +1 per period
        received = len(samples) / sent_per_sender
        sigma = math.sqrt(LOSS * (1 - LOSS) / sent_per_sender)
        assert abs(received - (1 - LOSS)) < 4 * sigma, (sender, received)
    assert np.allclose(ages, LATENCY, atol=1e-6)
    # the planner heard every BSM put on the topic
    topics = summary["topics"]
    assert topics["/v2x/bsm"]["published"] == sum(len(v) for v in gen.values())
    assert topics["/v2x/bsm"]["received"] == topics["/v2x/bsm"]["published"] * topics["/v2x/bsm"]["subscribers"]


def test_the_bag_holds_every_topic_with_the_expected_counts(runs):
    bag, summary = runs[0]
    from rosbags.rosbag2 import Reader
    with Reader(bag) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
        types = {c.topic: c.msgtype for c in reader.connections}
    steps = int(round(DURATION / 0.02)) + 1
    for topic in ("/vehicle/state", "/planning/desired", "/execution/command", "/sim/truth", "/clock"):
        assert counts[topic] == steps, topic
    assert counts["/radar/lead"] == int(round(DURATION * 20)) + 1
    assert types["/v2x/bsm"] == "ccc_msgs/msg/BasicSafetyMessage"
    assert types["/diagnostics"] == "diagnostic_msgs/msg/DiagnosticArray"
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    hashes = {t["topic_metadata"]["name"]: t["topic_metadata"]["type_description_hash"]
              for t in meta["topics_with_message_count"]}
    assert all(h.startswith("RIHS01_") for h in hashes.values())


def test_same_seed_gives_identical_message_values(runs):
    (bag_a, _), (bag_b, _) = runs
    a = defaultdict(list)
    b = defaultdict(list)
    for store, bag in ((a, bag_a), (b, bag_b)):
        for topic, _, msg in read_messages(bag, list(COMPARED)):
            store[topic].append(_values(msg))
    for topic in COMPARED:
        assert len(a[topic]) == len(b[topic]) > 0, topic
        assert sorted(a[topic]) == sorted(b[topic]), topic


def test_ament_index_finds_the_executables_like_ros2_run():
    for package, exe in (("sim_node", "sim_node"), ("ccc_ros", "planning_node"), ("ccc_ros", "execution_node"),
                         ("ccc_ros", "recorder_node"), ("ccc_ros", "ccc")):
        path = find_executable(package, exe)
        assert path.parent.name == package and path.parent.parent.name == "lib"
        assert path.parents[2].name == package                  # install/<pkg>/lib/<pkg>/<exe>


@pytest.mark.parametrize("mutation, message", [
    (lambda s: s["channel"].__setitem__("loss", 1.5), "channel.loss: 1.5 must be <= 1"),
    (lambda s: s["vehicles"][3]["links"][0].__setitem__("delay", -0.2), "links[0].delay: -0.2 must be >= 0"),
    (lambda s: s["vehicles"][1]["links"][0].__setitem__("from", 3), "links[0].from: 3 is not a vehicle ahead"),
    (lambda s: s.__setitem__("colour", "red"), "scenario.colour: unknown key"),
    (lambda s: s["vehicles"][1].__setitem__("broadcasts", False), "vehicle 1 does not broadcast"),
])
def test_a_bad_scenario_fails_before_anything_starts(tmp_path, mutation, message):
    data = yaml.safe_load(yaml.safe_dump(SCENARIO))
    mutation(data)
    scenario = tmp_path / "bad.yaml"
    scenario.write_text(yaml.safe_dump(data))
    bag = tmp_path / "bag"
    proc = ccc("run", str(scenario), "--bag", str(bag), timeout=60)
    assert proc.returncode == 2
    assert message in proc.stderr
    assert not bag.exists()


def test_dot_ccc_says_to_build_first(tmp_path):
    import shutil
    import subprocess
    fake = tmp_path / "repo"
    fake.mkdir()
    shutil.copy(REPO / "ccc", fake / "ccc")
    proc = subprocess.run([str(fake / "ccc"), "run"], capture_output=True, text=True)
    assert proc.returncode == 2 and "run 'make'" in proc.stderr


def test_the_in_process_loop_reproduces_the_graph(runs, tmp_path):
    """ccc_studies.inprocess (used by the sweeps) calls the same objects in the same order as the graph."""
    from ccc_ros.network import parse_network
    from ccc_studies.inprocess import run_in_process
    bag, _ = runs[0]
    truth = {round(stamp_s(m.header.stamp), 6): m.position[3] for _, _, m in read_messages(bag, ["/sim/truth"])}
    res = run_in_process(parse_network(SCENARIO, base_dir=REPO))
    graph = np.array([truth[round(t, 6)] for t in res.t])
    assert np.max(np.abs(graph - res.positions[:, 3])) < 1e-6
