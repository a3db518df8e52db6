"""A rosbag2 (version 9) MCAP bag writer: metadata.yaml + one .mcap with ros2msg schemas, cdr, zstd chunks.

Messages arrive already CDR-serialised (from rclpy raw subscriptions or ``serialize_message``). The MCAP is
flushed chunk by chunk at least every ``flush_interval_s`` of wall time, so a recorder killed with SIGKILL
leaves a file readable up to the last complete chunk (``ccc bag reindex`` rebuilds metadata.yaml).
"""
from __future__ import annotations

import shutil
import time
from io import StringIO
from pathlib import Path
from typing import Any

import yaml
from mcap.writer import CompressionType, Writer

from .types import message_definition, type_hash

ROSBAG2_VERSION = 9


class BagError(RuntimeError):
    """A bag that cannot be written or read; the message names the path and the reason."""


# rmw's RMW_DURATION_INFINITE, as rosbag2 writes an unset deadline / lifespan / lease duration
INFINITE = {"sec": 9223372036, "nsec": 854775807}
# rmw's policy names in the order of their enum values (version 8 metadata writes the numbers; liveliness 2 is
# the deprecated manual_by_node)
HISTORY = ("system_default", "keep_last", "keep_all", "unknown")
RELIABILITY = ("system_default", "reliable", "best_effort", "unknown", "best_available")
DURABILITY = ("system_default", "transient_local", "volatile", "unknown", "best_available")
LIVELINESS = ("system_default", "automatic", "manual_by_node", "manual_by_topic", "unknown", "best_available")
# custom_data key of the offset between a bag's log time and the sim time its nodes ran on (ns, as a string:
# rosbag2 keeps custom_data as string -> string)
SIM_TIME_OFFSET_KEY = "ccc.sim_time_offset_ns"
CUSTOM_DATA_RECORD = "ccc_custom_data"     # MCAP metadata record holding custom_data from the start of the file


def qos_dict(reliability: str = "reliable", durability: str = "volatile", history: str = "keep_last",
             depth: int = 10, deadline: dict | None = None, lifespan: dict | None = None,
             liveliness: str = "automatic", liveliness_lease_duration: dict | None = None) -> dict[str, Any]:
    """One offered QoS profile in rosbag2's version 9 form: policies by name (rmw's ``*_to_str``; a version 8
    number is turned into its name), durations as ``{sec, nsec}`` (infinite unless given).

    Raises:
        BagError: a policy name rosbag2 would not parse (the message names the field and the value).
    """
    names = {}
    for field, value, allowed in (("history", history, HISTORY), ("reliability", reliability, RELIABILITY),
                                  ("durability", durability, DURABILITY), ("liveliness", liveliness, LIVELINESS)):
        if isinstance(value, int) and not isinstance(value, bool) and 0 <= value < len(allowed):
            value = allowed[value]
        if value not in allowed:
            raise BagError(f"offered QoS {field}: {value!r} is not one of {', '.join(allowed)}")
        names[field] = value
    history, reliability, durability, liveliness = (names[k] for k in ("history", "reliability", "durability",
                                                                       "liveliness"))
    if not (isinstance(depth, int) and depth >= 0):
        raise BagError(f"offered QoS depth: {depth!r} must be an integer >= 0")
    return {"history": history, "depth": depth, "reliability": reliability, "durability": durability,
            "deadline": dict(deadline or INFINITE), "lifespan": dict(lifespan or INFINITE), "liveliness": liveliness,
            "liveliness_lease_duration": dict(liveliness_lease_duration or INFINITE),
            "avoid_ros_namespace_conventions": False}


def dump_qos(profiles: list[dict[str, Any]]) -> str:
    """The offered QoS profiles as the YAML text rosbag2's MCAP plugin keeps in a channel's metadata (a string
    map, so text there; a YAML sequence, ``[]`` when there is none, like ``serialize_rclcpp_qos_vector``)."""
    return yaml.safe_dump(list(profiles), default_flow_style=False, sort_keys=False).strip()


def load_qos(text: str | list | None) -> list[dict[str, Any]]:
    """The profiles of a channel's ``offered_qos_profiles`` (YAML text) or of a metadata entry (a list)."""
    profiles = yaml.safe_load(text) if isinstance(text, str) else text
    if isinstance(profiles, dict):
        profiles = [profiles]
    return list(profiles or [])


class BagWriter:
    """Write one rosbag2 bag folder.

    Args:
        path: the bag folder; it may exist (e.g. with logs) but must not hold a bag already.
        chunk_size: bytes per MCAP chunk before it is closed (compression unit).
        flush_interval_s: close the open chunk after this much wall time even when it is not full.
        max_chunk_span_s: ... or when its messages span this much log time (sim time runs faster than
            the wall in lockstep), so a killed recorder loses at most about this much of the recording.

    Raises:
        BagError: the folder exists and is not empty, or a write fails.
    """

    def __init__(self, path: str | Path, chunk_size: int = 256 * 1024, flush_interval_s: float = 0.5,
                 file_name: str | None = None, max_chunk_span_s: float = 0.5,
                 custom_data: dict[str, str] | None = None) -> None:
        self.path = Path(path)
        if (self.path / "metadata.yaml").exists() or any(self.path.glob("*.mcap")):
            raise BagError(f"{self.path}: already holds a bag (metadata.yaml or .mcap); choose another folder")
        self.path.mkdir(parents=True, exist_ok=True)
        self.mcap_path = self.path / (file_name or f"{self.path.name}_0.mcap")
        self._fh = open(self.mcap_path, "wb")
        self._writer = Writer(self._fh, chunk_size=chunk_size, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library="ccc_ros")
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        if self.custom_data:
            # also at the start, so that ``ccc bag reindex`` of a killed recorder's bag (no rosbag2 record, which
            # is written at close) keeps it; readers ignore metadata records they do not know
            self._writer.add_metadata(CUSTOM_DATA_RECORD, dict(self.custom_data))
        self.flush_interval_s = flush_interval_s
        self._last_flush = time.monotonic()
        self.max_chunk_span_ns = int(max_chunk_span_s * 1e9)
        self._chunk_start_ns: int | None = None
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, dict[str, Any]] = {}
        self.closed = False
        self.t_min: int | None = None
        self.t_max: int | None = None

    def add_topic(self, topic: str, msgtype: str, offered_qos: list[dict[str, Any]] | None = None,
                  type_description_hash: str | None = None) -> None:
        """Declare a topic (once) with its type (e.g. ``ccc_msgs/msg/VehicleState``) and offered QoS."""
        if topic in self.topics:
            return
        if msgtype not in self._schemas:
            try:
                text = message_definition(msgtype)
            except Exception as exc:  # noqa: BLE001 - unknown type: say which
                raise BagError(f"{self.path}: topic {topic}: unknown message type {msgtype!r} ({exc})") from None
            self._schemas[msgtype] = self._writer.register_schema(msgtype, "ros2msg", text.encode())
        rihs = type_description_hash or type_hash(msgtype)
        qos = [qos_dict(**{k: v for k, v in q.items() if k != "avoid_ros_namespace_conventions"})
               for q in (offered_qos or [])]
        cid = self._writer.register_channel(topic, "cdr", self._schemas[msgtype],
                                            {"offered_qos_profiles": dump_qos(qos), "topic_type_hash": rihs})
        self.topics[topic] = {"id": cid, "type": msgtype, "qos": qos, "hash": rihs, "count": 0}

    def write(self, topic: str, log_time_ns: int, data: bytes, publish_time_ns: int | None = None) -> None:
        """Append one serialised message of a declared topic.

        ``log_time_ns`` is when it was received (rosbag2's ``recv_timestamp``), ``publish_time_ns`` when its sender
        sent it (``send_timestamp``: the DDS source timestamp); without one the log time stands for both."""
        info = self.topics.get(topic)
        if info is None:
            raise BagError(f"{self.path}: topic {topic} was not declared with add_topic")
        self._writer.add_message(info["id"], log_time=int(log_time_ns), data=bytes(data),
                                 publish_time=int(publish_time_ns if publish_time_ns is not None else log_time_ns),
                                 sequence=info["count"])
        info["count"] += 1
        self.t_min = log_time_ns if self.t_min is None else min(self.t_min, log_time_ns)
        self.t_max = log_time_ns if self.t_max is None else max(self.t_max, log_time_ns)
        if self._chunk_start_ns is None:
            self._chunk_start_ns = log_time_ns
        if log_time_ns - self._chunk_start_ns >= self.max_chunk_span_ns:
            self._flush()
        else:
            self.flush_if_due()

    def _flush(self) -> None:
        self._writer.flush()
        self._last_flush = time.monotonic()
        self._chunk_start_ns = None

    def flush_if_due(self) -> None:
        """Close the open chunk when ``flush_interval_s`` of wall time has passed since the last flush."""
        if time.monotonic() - self._last_flush >= self.flush_interval_s:
            self._flush()

    def metadata(self) -> dict[str, Any]:
        """The rosbag2 version 9 metadata of what was written so far, keys and YAML types as rosbag2 jazzy's
        ``yaml.hpp`` encodes them: ``offered_qos_profiles`` a sequence of maps, ``custom_data`` a string map
        (null when empty)."""
        start = self.t_min or 0
        duration = (self.t_max - self.t_min) if self.t_min is not None else 0
        count = sum(t["count"] for t in self.topics.values())
        return {"rosbag2_bagfile_information": {
            "version": ROSBAG2_VERSION, "storage_identifier": "mcap",
            "relative_file_paths": [self.mcap_path.name],
            "duration": {"nanoseconds": duration}, "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {"topic_metadata": {"name": name, "type": t["type"], "serialization_format": "cdr",
                                    "offered_qos_profiles": [dict(q) for q in t["qos"]],
                                    "type_description_hash": t["hash"]},
                 "message_count": t["count"]} for name, t in self.topics.items()],
            "compression_format": "", "compression_mode": "",
            "files": [{"path": self.mcap_path.name, "starting_time": {"nanoseconds_since_epoch": start},
                       "duration": {"nanoseconds": duration}, "message_count": count}],
            "custom_data": dict(self.custom_data) or None, "ros_distro": "jazzy"}}

    def close(self) -> None:
        """Finish the MCAP (summary, footer) and write metadata.yaml atomically. Idempotent."""
        if self.closed:
            return
        self.closed = True
        meta = self.metadata()
        text = StringIO()
        yaml.safe_dump(meta["rosbag2_bagfile_information"], text, sort_keys=False)
        self._writer.add_metadata("rosbag2", {"serialized_metadata": text.getvalue()})
        self._writer.finish()
        self._fh.close()
        tmp = self.path / "metadata.yaml.tmp"
        tmp.write_text(yaml.safe_dump(meta, sort_keys=False))
        tmp.replace(self.path / "metadata.yaml")

    def abort(self) -> None:
        """Remove everything written (used when an import fails half-way: no partial bag is left)."""
        if not self.closed:
            self.closed = True
            try:
                self._fh.close()
            finally:
                shutil.rmtree(self.path, ignore_errors=True)

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()
