"""Bags as rosbag2 jazzy writes them: metadata.yaml (and the MCAP's embedded ``rosbag2`` record) compared field by
field and by YAML type with rosbags' version 9 Writer, and parsed by a strict reader written here to rosbag2
jazzy's ``yaml.hpp`` / ``qos.cpp`` rules; the ros2msg schemas are the installed ``.msg`` texts; the recorder
writes the DDS source timestamp as publish time and the publishers' offered QoS; sim bags start at the
scenario's ``start_time``."""
from __future__ import annotations

import os
import time
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ccc_ros.bag.types import message_definition, msg_file, typestore
from ccc_ros.bag.writer import BagWriter, qos_dict
from ccc_ros.network import DEFAULT_START_TIME, NetworkError, parse_network, start_time_ns

from .test_graph import SCENARIO

BSM = "ccc_msgs/msg/BasicSafetyMessage"
STATE = "ccc_msgs/msg/VehicleState"
TOPICS = {"/v2x/bsm": (BSM, qos_dict("best_effort", depth=200)),
          "/vehicle/state": (STATE, qos_dict("reliable", "transient_local", depth=1000))}
T0 = 1_735_689_600_000_000_000      # 2025-01-01T00:00:00Z


def _messages():
    """(topic, log ns, publish ns, cdr) of 20 messages on two topics."""
    store = typestore()
    st, bs = store.types[STATE], store.types[BSM]
    out = []
    for k in range(10):
        t = T0 + k * 20_000_000
        msg = st(**{f: _zero(st, f) for f in _fields(st)})
        out.append(("/vehicle/state", t, t - 1_500_000, bytes(store.serialize_cdr(msg, STATE))))
        bsm = bs(**{f: _zero(bs, f) for f in _fields(bs)})
        out.append(("/v2x/bsm", t + 5_000_000, t + 1_000_000, bytes(store.serialize_cdr(bsm, BSM))))
    return out


def _fields(cls):
    import dataclasses
    return [f.name for f in dataclasses.fields(cls) if not f.name.startswith("__")]


def _zero(cls, field):
    """A zero value of ``cls.field`` (rosbags dataclasses: nested messages built recursively)."""
    import numpy as np
    ann = cls.__dataclass_fields__[field].type
    store = typestore()
    if ann in ("int", "float", "bool"):
        return {"int": 0, "float": 0.0, "bool": False}[ann]
    if ann == "str":
        return ""
    if "ndarray" in str(ann) or "list" in str(ann):
        return np.zeros(0) if "ndarray" in str(ann) else []
    sub = store.types[str(ann).replace("__", "/").split(".")[-1]] if "__" in str(ann) else None
    if sub is None:
        raise AssertionError(f"{cls.__name__}.{field}: no zero for {ann}")
    return sub(**{f: _zero(sub, f) for f in _fields(sub)})


def _ccc_bag(path: Path) -> Path:
    with BagWriter(path) as w:
        for topic, (msgtype, qos) in TOPICS.items():
            w.add_topic(topic, msgtype, [qos])
        for topic, log, pub, data in _messages():
            w.write(topic, log, data, pub)
    return path


def _rosbags_bag(path: Path) -> Path:
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer
    inf = QosTime(9223372036, 854775807)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conns = {}
        for topic, (msgtype, q) in TOPICS.items():
            qos = Qos(QosHistory[q["history"].upper()], q["depth"], QosReliability[q["reliability"].upper()],
                      QosDurability[q["durability"].upper()], inf, inf, QosLiveliness.AUTOMATIC, inf, False)
            conns[topic] = w.add_connection(topic, msgtype, typestore=typestore(), offered_qos_profiles=[qos])
        for topic, log, _pub, data in _messages():
            w.write(conns[topic], log, data)
    return path


def _shape(node, path="") -> dict[str, tuple[type, object]]:
    """Every leaf of a YAML tree: path -> (python type of the YAML node, value)."""
    if isinstance(node, dict):
        out = {f"{path}": (dict, None)}
        for k, v in node.items():
            out.update(_shape(v, f"{path}.{k}"))
        return out
    if isinstance(node, list):
        out = {f"{path}": (list, len(node))}
        for i, v in enumerate(node):
            out.update(_shape(v, f"{path}[{i}]"))
        return out
    return {path: (type(node), node)}


def test_metadata_equals_rosbags_v9_writer_field_by_field(tmp_path):
    ours = yaml.safe_load((_ccc_bag(tmp_path / "ccc") / "metadata.yaml").read_text())
    theirs = yaml.safe_load((_rosbags_bag(tmp_path / "rb") / "metadata.yaml").read_text())
    a, b = _shape(ours), _shape(theirs)
    assert set(a) == set(b)
    differ = {k: (a.get(k), b.get(k)) for k in set(a) | set(b) if a.get(k) != b.get(k)}
    # the only differences: who wrote it, the file name (rosbags names it after the folder too: rb_0 / ccc_0)
    assert set(differ) == {".rosbag2_bagfile_information.ros_distro",
                           ".rosbag2_bagfile_information.relative_file_paths[0]",
                           ".rosbag2_bagfile_information.files[0].path"}, differ
    assert a[".rosbag2_bagfile_information.ros_distro"] == (str, "jazzy")
    qos = ".rosbag2_bagfile_information.topics_with_message_count[0].topic_metadata.offered_qos_profiles"
    assert a[qos] == (list, 1) and a[qos + "[0].depth"] == (int, 200)
    assert a[qos + "[0].reliability"] == (str, "best_effort") and a[qos + "[0].history"] == (str, "keep_last")
    assert a[".rosbag2_bagfile_information.message_count"] == (int, 20)
    assert a[".rosbag2_bagfile_information.starting_time.nanoseconds_since_epoch"] == (int, T0)


# ---- a strict reader to rosbag2 jazzy's rules (rosbag2_storage yaml.hpp, qos.cpp) -------------------------
class Rejected(ValueError):
    """What rosbag2 reports as 'Exception on parsing info file ... bad conversion'."""


def _need(node: dict, key: str, kind, where: str):
    if not isinstance(node, dict) or key not in node:
        raise Rejected(f"{where}.{key}: missing")
    value = node[key]
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if isinstance(value, bool) and bool not in kinds or not isinstance(value, kinds):
        raise Rejected(f"{where}.{key}: {value!r} is not {kind}")
    if int in kinds and not isinstance(value, bool) and value < 0 and key != "sec":
        raise Rejected(f"{where}.{key}: {value} does not convert to uint64")
    return value


def _time(node, key, where, field):
    return _need(_need(node, key, dict, where), field, int, f"{where}.{key}")


def _qos(q: dict, where: str) -> None:
    policies = {"history": {"system_default", "keep_last", "keep_all", "unknown"},
                "reliability": {"system_default", "reliable", "best_effort", "unknown", "best_available"},
                "durability": {"system_default", "transient_local", "volatile", "unknown", "best_available"},
                "liveliness": {"system_default", "automatic", "manual_by_topic", "unknown", "best_available"}}
    for key, names in policies.items():
        if _need(q, key, str, where) not in names:
            raise Rejected(f"{where}.{key}: {q[key]!r} is no rmw policy name")
    if q["history"] == "keep_last":
        _need(q, "depth", int, where)
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        _time(q, key, where, "sec"), _time(q, key, where, "nsec")
    _need(q, "avoid_ros_namespace_conventions", bool, where)


def strict_read(meta: dict) -> dict:
    """Decode BagMetadata as rosbag2 jazzy does, for version 9; raise Rejected where yaml-cpp's ``as<>`` throws."""
    w = "metadata"
    version = _need(meta, "version", int, w)
    if version != 9:
        raise Rejected(f"version: {version} (this reader implements 9)")
    _need(meta, "storage_identifier", str, w)
    _need(meta, "duration", dict, w), _time(meta, "duration", w, "nanoseconds")
    _time(meta, "starting_time", w, "nanoseconds_since_epoch")
    _need(meta, "message_count", int, w)
    topics = _need(meta, "topics_with_message_count", list, w)
    for i, t in enumerate(topics):
        tw = f"topics_with_message_count[{i}]"
        tm = _need(t, "topic_metadata", dict, tw)
        for key in ("name", "type", "serialization_format", "type_description_hash"):
            _need(tm, key, str, f"{tw}.topic_metadata")
        profiles = _need(tm, "offered_qos_profiles", list, f"{tw}.topic_metadata")   # IsSequence() for >= 9
        for j, q in enumerate(profiles):
            _qos(q, f"{tw}.topic_metadata.offered_qos_profiles[{j}]")
        _need(t, "message_count", int, tw)
    paths = _need(meta, "relative_file_paths", list, w)
    if not all(isinstance(p, str) for p in paths):
        raise Rejected(f"relative_file_paths: {paths!r} is not a list of strings")
    _need(meta, "compression_format", str, w), _need(meta, "compression_mode", str, w)
    for i, f in enumerate(_need(meta, "files", list, w)):
        _need(f, "path", str, f"files[{i}]"), _need(f, "message_count", int, f"files[{i}]")
        _time(f, "starting_time", f"files[{i}]", "nanoseconds_since_epoch")
        _time(f, "duration", f"files[{i}]", "nanoseconds")
    if "custom_data" not in meta:
        raise Rejected("custom_data: missing")
    custom = meta["custom_data"]
    if custom is not None and not (isinstance(custom, dict) and all(isinstance(v, str) for v in custom.values())):
        raise Rejected(f"custom_data: {custom!r} is not a string map")
    _need(meta, "ros_distro", str, w)
    return meta


def _embedded(mcap_path: Path) -> dict:
    with open(mcap_path, "rb") as fh:
        records = [m for m in make_reader(fh).iter_metadata() if m.name == "rosbag2"]
    assert len(records) == 1
    return yaml.safe_load(records[0].metadata["serialized_metadata"])


def test_strict_jazzy_reader_accepts_ccc_metadata_and_the_embedded_record(tmp_path):
    bag = _ccc_bag(tmp_path / "ccc")
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    strict_read(meta)
    embedded = _embedded(bag / "ccc_0.mcap")
    strict_read(embedded)
    assert embedded == meta
    # the reader is strict: the version 8 form (QoS as a YAML string) and a missing key are refused
    old = dict(meta, topics_with_message_count=[
        {**t, "topic_metadata": {**t["topic_metadata"], "offered_qos_profiles": yaml.safe_dump(
            t["topic_metadata"]["offered_qos_profiles"])}} for t in meta["topics_with_message_count"]])
    with pytest.raises(Rejected, match="offered_qos_profiles"):
        strict_read(old)
    with pytest.raises(Rejected, match="ros_distro"):
        strict_read({k: v for k, v in meta.items() if k != "ros_distro"})
    # the channel metadata holds the same profiles as YAML text (rosbag2's serialize_rclcpp_qos_vector)
    with open(bag / "ccc_0.mcap", "rb") as fh:
        summary = make_reader(fh).get_summary()
    for ch in summary.channels.values():
        assert yaml.safe_load(ch.metadata["offered_qos_profiles"]) == [TOPICS[ch.topic][1]]


def test_schemas_are_the_installed_msg_texts_and_every_reader_decodes(tmp_path):
    bag = _ccc_bag(tmp_path / "ccc")
    state_text = msg_file(STATE).read_text()
    with open(bag / "ccc_0.mcap", "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        schemas = {s.name: s for s in reader.get_summary().schemas.values()}
        decoded = [(c.topic, m.log_time, m.publish_time, d)
                   for s, c, m, d in reader.iter_decoded_messages(log_time_order=True)]
    text = schemas[STATE].data.decode()
    assert schemas[STATE].encoding == "ros2msg"
    assert text.startswith(state_text) and "# [m/s]" in text
    header = msg_file("std_msgs/msg/Header").read_text()
    assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" + header in text
    assert "MSG: builtin_interfaces/Time\n" in text and text == message_definition(STATE)
    assert len(decoded) == 20
    assert [(t, lt, pt) for t, lt, pt, _ in decoded] == [(t, lt, pt) for t, lt, pt, _ in
                                                         sorted(_messages(), key=lambda x: x[1])]
    from ccc_ros.bag.reader import read_messages
    assert len(list(read_messages(bag))) == 20


def test_start_time_default_and_plausibility():
    assert start_time_ns() == T0 and DEFAULT_START_TIME == "2025-01-01T00:00:00Z"
    assert parse_network(SCENARIO).start_time_ns == T0
    data = yaml.safe_load("start_time: 2026-06-01T12:00:00+02:00")
    assert parse_network({**SCENARIO, **data}).start_time_ns == 1_780_308_000 * 1_000_000_000
    with pytest.raises(NetworkError, match=r"start_time: 1970-01-01T00:00:00Z is implausible"):
        parse_network({**SCENARIO, "start_time": "1970-01-01T00:00:00Z"})
    with pytest.raises(NetworkError, match="no time zone"):
        parse_network({**SCENARIO, "start_time": "2025-01-01T00:00:00"})


def test_recorder_writes_the_senders_stamp_and_offered_qos(tmp_path):
    """In-process: a publisher of the contract's /vehicle/state QoS and one of a foreign topic without a header;
    the bag has log time = receive time + the offset, publish time = the header stamp + the offset (the log time
    for a type without a stamp), and the offered QoS with the publisher's history / depth where ccc knows them."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    import rclpy
    from builtin_interfaces.msg import Time
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Header, String

    from ccc_ros.nodes.qos import QOS_SENSOR
    from ccc_ros.nodes.recorder_node import RecorderNode

    offset = 1_000_000_000_000_000_000
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        rec = RecorderNode(context=ctx, parameter_overrides=[Parameter("output", value=str(tmp_path / "bag")),
                                                             Parameter("log_time_offset_ns", value=offset)])
        pub_node = Node("pub", context=ctx)
        state = pub_node.create_publisher(Header, "/vehicle/state", QOS_SENSOR)
        foreign = pub_node.create_publisher(String, "/foreign",
                                            QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT))
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(rec), ex.add_node(pub_node)
        wall0 = time.time_ns()
        deadline = time.monotonic() + 30
        k = 0
        while time.monotonic() < deadline and not all(rec.stats.received.get(t, 0) >= 5
                                                      for t in ("/vehicle/state", "/foreign")):
            state.publish(Header(stamp=Time(sec=1000 + k, nanosec=250_000_000), frame_id="x"))
            foreign.publish(String(data="y"))
            k += 1
            ex.spin_once(timeout_sec=0.05)
        assert all(rec.stats.received.get(t, 0) >= 5 for t in ("/vehicle/state", "/foreign")), \
            dict(rec.stats.received)
        rec.destroy_node()
        pub_node.destroy_node()
        wall1 = time.time_ns()
    finally:
        rclpy.shutdown(context=ctx)
    meta = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    strict_read(meta)
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in meta["topics_with_message_count"]}
    assert [(q["history"], q["depth"], q["reliability"]) for q in qos["/vehicle/state"]] == \
        [("keep_last", 1000, "reliable")]
    # a topic outside the contract: DDS discovery does not carry history / depth, so they stay as reported
    assert [(q["history"], q["depth"], q["reliability"]) for q in qos["/foreign"]] == [("unknown", 0, "best_effort")]
    assert meta["custom_data"] == {"ccc.sim_time_offset_ns": str(offset)}
    with open(next((tmp_path / "bag").glob("*.mcap")), "rb") as fh:
        got = [(c.topic, m) for _, c, m in make_reader(fh).iter_messages()]
    stamps = {offset + (1000 + i) * 1_000_000_000 + 250_000_000 for i in range(k)}
    for topic, m in got:
        assert wall0 <= m.log_time - offset <= wall1
        if topic == "/vehicle/state":
            assert m.publish_time in stamps
        else:
            assert m.publish_time == m.log_time
    assert sum(t == "/vehicle/state" for t, _ in got) >= 5


def test_reindex_of_a_killed_recorders_bag_keeps_custom_data_and_the_format(tmp_path):
    """A writer that never closes (a SIGKILLed recorder): its chunks so far, reindexed, give a bag that the strict
    reader accepts, with the start_time offset still in custom_data and the offered QoS as a sequence."""
    import shutil

    from ccc_ros.bag.reindex import reindex
    w = BagWriter(tmp_path / "live", flush_interval_s=0.0, custom_data={"ccc.sim_time_offset_ns": str(T0)})
    for topic, (msgtype, qos) in TOPICS.items():
        w.add_topic(topic, msgtype, [qos])
    for topic, log, pub, data in _messages():
        w.write(topic, log, data, pub)
    w._fh.flush()
    killed = tmp_path / "killed"
    killed.mkdir()
    shutil.copy(w.mcap_path, killed / "killed_0.mcap")
    w.abort()
    res = reindex(killed)
    assert sum(res["topics"].values()) == 20
    meta = strict_read(yaml.safe_load((killed / "metadata.yaml").read_text())["rosbag2_bagfile_information"])
    assert meta["custom_data"] == {"ccc.sim_time_offset_ns": str(T0)}
    assert [t["topic_metadata"]["offered_qos_profiles"] for t in meta["topics_with_message_count"]] == \
        [[q] for _, q in TOPICS.values()]
    from ccc_ros.bag.reader import sim_time_offset_ns
    assert sim_time_offset_ns(killed) == T0


def test_version_8_policy_numbers_become_names_and_bad_ones_are_refused():
    from ccc_ros.bag.writer import BagError
    assert qos_dict(2, 2, 1, 5, liveliness=1) == qos_dict("best_effort", "volatile", "keep_last", 5)
    with pytest.raises(BagError, match=r"offered QoS reliability: 'reliablee' is not one of"):
        qos_dict("reliablee")
    with pytest.raises(BagError, match=r"offered QoS depth: -1 must be an integer >= 0"):
        qos_dict(depth=-1)
