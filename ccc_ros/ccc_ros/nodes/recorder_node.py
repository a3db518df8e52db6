"""recorder_node: records topics of the graph into a rosbag2 (v9) MCAP bag, like ``ros2 bag record``.

Discovers topics and types every ``discovery_period_s``, subscribes (raw, no deserialisation) with a QoS that
matches the publishers' offered reliability, and writes each message with its receive time (the node clock:
sim time under use_sim_time). On Ctrl-C / SIGTERM / the end of the run the bag is closed with its metadata.
"""
from __future__ import annotations

import importlib
import sys

from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..bag.writer import BagWriter, qos_dict
from .common import TopicStats, run_node

_RELIABILITY = {ReliabilityPolicy.RELIABLE: "reliable", ReliabilityPolicy.BEST_EFFORT: "best_effort"}
_DURABILITY = {DurabilityPolicy.VOLATILE: "volatile", DurabilityPolicy.TRANSIENT_LOCAL: "transient_local"}


def message_class(msgtype: str):
    """The Python class of a ROS type name such as ``ccc_msgs/msg/VehicleState``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class RecorderNode(Node):
    """Thin shell around :class:`BagWriter`."""

    def __init__(self) -> None:
        super().__init__("recorder_node")
        p = self.declare_parameter
        self.out = p("output", "").value
        if not self.out:
            raise ValueError("parameter output: the bag folder to write is required")
        self.wanted = set(p("topics", [""]).value) - {""}
        self.exclude = set(p("exclude", ["/rosout", "/parameter_events"]).value)
        self.stats = TopicStats("recorder_node", p("stats_file", "").value)
        self.bag = BagWriter(self.out, flush_interval_s=p("flush_interval_s", 0.5).value)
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
            offered = [qos_dict(_RELIABILITY.get(i.qos_profile.reliability, "reliable"),
                                _DURABILITY.get(i.qos_profile.durability, "volatile"),
                                depth=i.qos_profile.depth) for i in infos]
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
            self._subs[topic] = self.create_subscription(cls, topic, self._callback(topic), qos, raw=True)

    def _callback(self, topic: str):
        def on_message(data: bytes) -> None:
            self.stats.received[topic] += 1
            self.bag.write(topic, self.get_clock().now().nanoseconds, data)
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
