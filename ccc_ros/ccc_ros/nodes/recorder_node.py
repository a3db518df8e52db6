"""recorder_node: records topics of the graph into a rosbag2 (v9) MCAP bag, like ``ros2 bag record``.

Discovers topics and types every ``discovery_period_s``, subscribes (raw, no deserialisation) with a QoS that
matches the publishers' offered reliability, and writes each message as rosbag2 jazzy's recorder does:

* log time = receive time: the node clock (sim time under use_sim_time) plus ``log_time_offset_ns``. ``ccc run``
  passes the scenario's ``start_time`` there, so a sim bag is dated like a drive, while the nodes keep running
  on sim time from 0; the offset is kept in the metadata's custom_data (``SIM_TIME_OFFSET_KEY``), and
  ``ccc bag play --clock`` subtracts it, so a replayed /clock equals the recorded one and the header stamps.
* publish time = the sender's timestamp: the message's header stamp (a Clock's time) plus the same offset, so it
  is on the log time's time base (sim time in a sim run) and not after it; a type without a leading stamp gets
  the log time. rosbag2 writes the DDS source timestamp (the message info) instead, but rclpy 7.1.5's
  EventsExecutor, which every node spins (:func:`~ccc_ros.nodes.common.make_executor`), cannot call a
  callback that takes the message info, and that timestamp is on the wall clock even under sim time.
* offered QoS = each publisher's profile: reliability, durability, deadline, lifespan and liveliness as DDS
  discovery reports them; history and depth, which DDS discovery does not carry (it reports ``unknown``, 0), from
  the topic contract (:func:`ccc_ros.topics.publisher_qos`) for ccc's topics (in any truck's namespace), else as
  reported.

On Ctrl-C / SIGTERM / the end of the run the bag is closed with its metadata.
"""
from __future__ import annotations

import importlib
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..bag.types import has_leading_stamp, leading_stamp_ns
from ..bag.writer import SIM_TIME_OFFSET_KEY, BagWriter, qos_dict
from ..topics import publisher_qos
from .common import TopicStats, run_node


def _duration(d) -> dict[str, int]:
    """An rclpy Duration as rosbag2's ``{sec, nsec}`` (rmw's infinite is 9223372036 s 854775807 ns)."""
    ns = int(d.nanoseconds)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def offered_qos(topic: str, profile: QoSProfile) -> dict:
    """The rosbag2 form of one publisher's offered ``profile`` as discovery reports it (see the module doc)."""
    history, depth = profile.history.name.lower(), int(profile.depth)
    known = publisher_qos(topic)
    if known is not None and history == "unknown":
        history, depth = known.history, known.depth
    return qos_dict(profile.reliability.name.lower(), profile.durability.name.lower(), history, depth,
                    _duration(profile.deadline), _duration(profile.lifespan), profile.liveliness.name.lower(),
                    _duration(profile.liveliness_lease_duration))


def message_class(msgtype: str):
    """The Python class of a ROS type name such as ``ccc_msgs/msg/VehicleState``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class RecorderNode(Node):
    """Thin shell around :class:`BagWriter`."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("recorder_node", **node_kwargs)
        p = self.declare_parameter
        self.out = p("output", "").value
        if not self.out:
            raise ValueError("parameter output: the bag folder to write is required")
        self.wanted = set(p("topics", [""]).value) - {""}
        self.exclude = set(p("exclude", ["/rosout", "/parameter_events"]).value)
        self.stats = TopicStats("recorder_node", p("stats_file", "").value)
        self.offset_ns = int(p("log_time_offset_ns", 0).value)
        self.bag = BagWriter(self.out, flush_interval_s=p("flush_interval_s", 0.5).value,
                             custom_data={SIM_TIME_OFFSET_KEY: str(self.offset_ns)} if self.offset_ns else None)
        self._subs = {}
        # wall-clock timers: under use_sim_time a sim-time timer would wait for a /clock that may never come
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p("discovery_period_s", 0.2).value, self.discover, clock=wall)
        self.create_timer(0.25, self.bag.flush_if_due, clock=wall)
        self.discover()

    def discover(self) -> None:
        """Subscribe to every new topic with a publisher (or to the asked ones)."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self.exclude or (self.wanted and topic not in self.wanted):
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            msgtype = types[0]
            offered = [offered_qos(topic, i.qos_profile) for i in infos]
            reliable = all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                             reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.VOLATILE)
            try:
                cls = message_class(msgtype)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warning(f"{topic}: type {msgtype} is not importable here; not recorded")
                self._subs[topic] = None
                continue
            rihs = str(infos[0].topic_type_hash) if getattr(infos[0], "topic_type_hash", None) else None
            self.bag.add_topic(topic, msgtype, offered, rihs if rihs and rihs.startswith("RIHS01_") else None)
            # looked up now, not in the first message's callback: the first lookup builds the type store
            # (0.3 s), and a callback stalled that long lets the node's sim clock run ahead of the messages
            # it is taking, so their log times jumped by 0.6-0.9 s of sim time at the start of a run
            has_leading_stamp(msgtype)
            self._subs[topic] = self.create_subscription(cls, topic, self._callback(topic), qos, raw=True)

    def _callback(self, topic: str):
        msgtype = self.bag.topics[topic]["type"]

        def on_message(data: bytes) -> None:
            self.stats.received[topic] += 1
            log_ns = self.get_clock().now().nanoseconds + self.offset_ns
            stamp = leading_stamp_ns(msgtype, data)
            if stamp is not None:
                self.stats.hops.mark_ns("message_received", stamp)
            self.bag.write(topic, log_ns, data, log_ns if stamp is None else stamp + self.offset_ns)
        return on_message

    def destroy_node(self) -> None:
        """Close the bag (metadata written) before the node goes."""
        self.bag.close()
        super().destroy_node()


def main(args=None) -> int:
    """Entry point: ``recorder_node --ros-args -p output:=DIR [-p topics:="[...]"]``."""
    return run_node(RecorderNode, args)


if __name__ == "__main__":
    sys.exit(main())
