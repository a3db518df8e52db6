"""Bag tools across processes: record a short ``ccc run``, play it back while ``ccc bag record`` records again ->
identical messages and order per topic (rosbags and mcap + rclpy both read both bags); /clock playback; broken
inputs give exit code 2 and a message naming the problem."""
from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
from collections import defaultdict

import numpy as np
import pytest
import yaml

from ccc_ros.bag.reader import read_messages, sim_time_offset_ns
from ccc_ros.launch.graph import find_executable

from .conftest import REPO, ccc, unique_domain_id
from .test_graph import SCENARIO, _values

DURATION = 10.0
LOCAL = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
SPMD = REPO / "ccc_ros" / "test" / "data" / "spmd"


def _start_recorder(out, domain, *extra):
    exe = find_executable("ccc_ros", "ccc")
    return subprocess.Popen([sys.executable, str(exe), "bag", "record", *extra, "--out", str(out),
                             "--domain-id", str(domain)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, **LOCAL})


def _stop(proc, timeout=30):
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out, err


@pytest.fixture(scope="module")
def original(tmp_path_factory):
    """A 10 s lockstep run of the graph test's scenario, recorded by ``ccc run``."""
    base = tmp_path_factory.mktemp("bags")
    data = yaml.safe_load(yaml.safe_dump(SCENARIO))
    data["duration"] = DURATION
    scenario = base / "scenario.yaml"
    scenario.write_text(yaml.safe_dump(data))
    bag = base / "run"
    proc = ccc("run", str(scenario), "--bag", str(bag), "--domain-id", str(unique_domain_id()), "--json")
    assert proc.returncode == 0, proc.stderr[-3000:]
    return bag


@pytest.fixture(scope="module")
def replayed(original, tmp_path_factory):
    """``ccc bag play`` of the run (rate 2) into a ``ccc bag record`` of every topic."""
    out = tmp_path_factory.mktemp("replay") / "rec"
    domain = unique_domain_id()
    rec = _start_recorder(out, domain)
    play = ccc("bag", "play", str(original), "--rate", "2", "--wait-subscribers", "20", "--domain-id", str(domain),
               env=LOCAL, timeout=120)
    code, rec_out, rec_err = _stop(rec)
    assert play.returncode == 0, play.stderr[-3000:]
    assert code == 0, rec_err[-3000:]
    return out, json.loads(play.stdout.strip().splitlines()[-1]), json.loads(rec_out.strip().splitlines()[-1])


def _by_topic_rosbags(bag):
    out = defaultdict(list)
    for topic, _, msg in read_messages(bag):
        out[topic].append(_values(msg))
    return out


def _by_topic_mcap(bag):
    """(raw bytes, repr of the rclpy message) per topic, read with the mcap package and rclpy."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    from ccc_ros.nodes.recorder_node import message_class
    out = defaultdict(list)
    with open(next(bag.glob("*.mcap")), "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            msg = deserialize_message(message.data, message_class(schema.name))
            out[channel.topic].append((bytes(message.data), repr(msg)))
    return out


def test_round_trip_gives_identical_messages_and_order_per_topic(original, replayed):
    bag2, play, rec = replayed
    a, b = _by_topic_rosbags(original), _by_topic_rosbags(bag2)
    assert set(a) == set(b) and {"/v2x/bsm", "/vehicle/state", "/sim/truth", "/clock"} <= set(a)
    for topic in a:
        assert len(a[topic]) == len(b[topic]) == play["published"][topic], topic
        assert a[topic] == b[topic], topic                    # same contents in the same order
    ma, mb = _by_topic_mcap(original), _by_topic_mcap(bag2)
    for topic in ma:
        assert [x[0] for x in ma[topic]] == [x[0] for x in mb[topic]], topic     # byte-identical CDR
        assert [x[1] for x in ma[topic]] == [x[1] for x in mb[topic]], topic     # rclpy-decoded, same values
    assert rec["messages"] == {t: len(v) for t, v in a.items()}


def test_replay_offers_the_recorded_qos_and_keeps_the_timing(original, replayed):
    bag2, play, _ = replayed

    def reliability(bag):
        meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
        return {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]["reliability"]
                for t in meta["topics_with_message_count"]}
    ra, rb = reliability(original), reliability(bag2)
    assert ra["/v2x/bsm"] == "best_effort" and ra["/vehicle/state"] == "reliable"
    assert ra == rb
    # played at rate 2: 10 s of bag in about 5 s of wall time
    assert play["bag_s"] == pytest.approx(DURATION, abs=0.05)
    assert 0.45 * DURATION <= play["wall_s"] <= 0.5 * DURATION + 1.5
    # the re-recording's log times (wall clock) keep the recorded spacing / 2
    ta = np.array([ns for _, ns, _ in read_messages(original, ["/vehicle/state"])]) / 1e9
    tb = np.array([ns for _, ns, _ in read_messages(bag2, ["/vehicle/state"])]) / 1e9
    err = (tb - tb[0]) - (ta - ta[0]) / 2
    assert np.percentile(np.abs(err), 95) < 0.05


def test_clock_playback_drives_a_sim_time_recorder(original, tmp_path):
    out = tmp_path / "clocked"
    domain = unique_domain_id()
    rec = _start_recorder(out, domain, "/vehicle/state", "/clock", "--use-sim-time")
    play = ccc("bag", "play", str(original), "--topics", "/vehicle/state", "--clock", "--rate", "4",
               "--wait-subscribers", "20", "--domain-id", str(domain), env=LOCAL, timeout=120)
    code, _, err = _stop(rec)
    assert play.returncode == 0 and code == 0, play.stderr[-2000:] + err[-2000:]
    stats = json.loads(play.stdout.strip().splitlines()[-1])
    assert stats["clock_messages"] >= 501 and set(stats["published"]) == {"/vehicle/state"}
    # the run's bag is dated from the scenario's start_time (default 2025-01-01T00:00:00Z); --clock plays the
    # sim time (log time - that offset), which the sim-time recorder (offset 0) writes as its log time
    offset = sim_time_offset_ns(original)
    assert offset == 1_735_689_600_000_000_000
    orig = [ns - offset for _, ns, _ in read_messages(original, ["/vehicle/state"])]
    new = [ns for _, ns, _ in read_messages(out, ["/vehicle/state"])]
    assert len(new) == len(orig)
    # the recorder's sim-time log time is the newest /clock it had taken when it took the message: its two
    # subscriptions are served in turn, so a delay of the recorder's process puts the log time behind or ahead
    # of the message's by that delay times the rate (4): 0 on an idle machine, a median of 25 ms of bag time
    # beside two CPU hogs; 0.1 s of bag time is 25 ms of wall time per message
    d = np.abs(np.array(new) - np.array(orig)) / 1e9
    assert np.median(d) <= 0.1 and np.percentile(d, 95) <= 0.4 and d.max() < 1.0, np.percentile(d, [50, 95, 100])
    clocks = [m.clock.sec + m.clock.nanosec * 1e-9 for _, _, m in read_messages(out, ["/clock"])]
    assert clocks == sorted(clocks) and clocks[-1] == pytest.approx(DURATION, abs=0.02)


def test_record_stops_after_duration_and_closes_the_bag(tmp_path):
    out = tmp_path / "empty"
    proc = ccc("bag", "record", "/nothing/here", "--out", str(out), "--duration", "1",
               "--domain-id", str(unique_domain_id()), env=LOCAL, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert (out / "metadata.yaml").exists()
    assert ccc("bag", "info", str(out)).returncode == 0


def test_plot_of_a_run(original, tmp_path):
    png = tmp_path / "run.png"
    proc = ccc("bag", "plot", str(original), "--out", str(png))
    assert proc.returncode == 0, proc.stderr
    info = json.loads(proc.stdout)
    assert png.stat().st_size > 10_000
    assert "ego (/vehicle/state)" in info["series"]["speed"] and "radar range" in info["series"]["gap"]


def _unknown_type_bag(path):
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_types_from_msg, get_typestore
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg("float64 x\n", "foo_msgs/msg/Bar"))
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/v2x/bsm", "foo_msgs/msg/Bar", typestore=store)
        Bar = store.types["foo_msgs/msg/Bar"]
        for k in range(3):
            w.write(conn, k * 10**8, store.serialize_cdr(Bar(x=float(k)), "foo_msgs/msg/Bar"))


def test_broken_inputs_give_exit_code_2_and_a_clear_message(original, tmp_path):
    truncated = tmp_path / "truncated"
    shutil.copytree(original, truncated, ignore=shutil.ignore_patterns("logs", "params", "stats", "pki"))
    mcap = next(truncated.glob("*.mcap"))
    os.truncate(mcap, mcap.stat().st_size * 6 // 10)
    nometa = tmp_path / "nometa"
    shutil.copytree(original, nometa, ignore=shutil.ignore_patterns("logs", "params", "stats", "pki"))
    (nometa / "metadata.yaml").unlink()
    unknown = tmp_path / "unknown"
    _unknown_type_bag(unknown)
    out = tmp_path / "never"
    bad_acc = tmp_path / "not_openacc.csv"
    bad_acc.write_text("Time,Speed1\n0.1,8.0\n")
    cases = [
        (("bag", "info", str(truncated)), ["truncated", "cannot open bag"]),
        (("bag", "play", str(truncated)), ["truncated", "cannot open bag", "ccc bag reindex"]),
        (("bag", "plot", str(truncated), "--out", str(tmp_path / "t.png")), ["truncated", "cannot open bag"]),
        (("bag", "info", str(nometa)), ["nometa", "no metadata.yaml"]),
        (("bag", "play", str(nometa)), ["nometa", "no metadata.yaml"]),
        (("bag", "play", str(unknown)), ["unknown", "foo_msgs/msg/Bar", "not known"]),
        (("bag", "plot", str(unknown), "--out", str(tmp_path / "u.png")), ["foo_msgs/msg/Bar"]),
        (("bag", "play", str(original), "--topics", "/no/such"), ["no topic /no/such"]),
        (("bag", "play", str(original), "--rate", "0"), ["--rate"]),
        (("bag", "import-spmd", str(SPMD / "bsm_malformed.csv"), "--out", str(out)),
         ["bsm_malformed.csv", "line 4", "column Latitude"]),
        (("bag", "import-spmd", str(tmp_path / "missing.csv"), "--out", str(out)), ["missing.csv", "cannot open"]),
        (("bag", "import-openacc", str(bad_acc), "--ego", "2", "--out", str(out)), ["not_openacc.csv", "line 1"]),
        (("bag", "import-openacc", str(SPMD / "bsm_header.csv"), "--ego", "2", "--out", str(out)),
         ["bsm_header.csv", "line 1"]),
    ]
    # two as real processes (the exit code of the command itself), the rest in-process (same code path, faster)
    env = {**LOCAL, "ROS_DOMAIN_ID": str(unique_domain_id())}
    for k, (args, words) in enumerate(cases):
        if k in (0, 9):
            proc = ccc(*args, env=env, timeout=60)
            code, stderr = proc.returncode, proc.stderr
        else:
            code, stderr = _in_process(args)
        assert code == 2, (args, stderr)
        line = stderr.strip().splitlines()[-1]
        assert "Traceback" not in stderr, (args, stderr)
        for w in words:
            assert w in line, (args, line)
    assert not out.exists()                      # no partial bag from a failed import


def _in_process(args):
    import contextlib
    import io

    from ccc_ros.cli.main import main
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            code = main(list(args))
        except SystemExit as exc:
            code = exc.code
    return code, err.getvalue()
