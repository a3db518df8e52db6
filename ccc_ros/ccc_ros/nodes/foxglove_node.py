"""foxglove_node: serves every topic of the graph live over the Foxglove WebSocket protocol (foxglove-sdk).

Each ROS topic with a publisher becomes a Foxglove channel with its ros2msg schema and the CDR bytes as
published (subscribed raw: nothing is deserialised or re-serialised), and each vehicle of ``/sim/truth``
gets a ``foxglove.LocationFix`` channel ``/map/vehicle_<i>`` so Foxglove's map panel shows the platoon
(:mod:`ccc_ros.io.foxglove_view`). It is not on the control path: ``ccc run --foxglove`` starts it beside the
graph, and the run goes on without it when it dies.

Parameters: ``host`` (default 127.0.0.1: the view is local unless asked otherwise), ``port`` (8765; 0 = any
free port), ``fix_period_s`` (0.1 s of message time between two fixes of a vehicle), ``discovery_period_s``
(0.2 s), ``exclude`` (/rosout, /parameter_events), ``use_sim_time`` (log times in sim time).
"""
from __future__ import annotations

import sys

import foxglove
from foxglove.channels import LocationFixChannel
from foxglove.websocket import Capability
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message

from ..io.foxglove_view import FixThrottle, location_fix, ros2msg_schema, vehicle_fixes
from ..topics import TRUTH as TOPIC_TRUTH
from .common import run_node
from .qos import QOS_SENSOR, publisher_profile
from .recorder_node import message_class


class FoxgloveNode(Node):
    """Thin shell: rclpy subscriptions → foxglove channels."""

    def __init__(self) -> None:
        super().__init__("foxglove_node")
        p = self.declare_parameter
        host = p("host", "127.0.0.1").value
        port = int(p("port", 8765).value)
        if not 0 <= port <= 65535:
            raise ValueError(f"parameter port: {port} must be in 0..65535")
        self.exclude = set(p("exclude", ["/rosout", "/parameter_events"]).value)
        self.throttle = FixThrottle(float(p("fix_period_s", 0.1).value))
        self.server = foxglove.start_server(name="ccc", host=host, port=port, capabilities=[Capability.Time])
        # the launcher's log and a user reading stderr both learn the port (port 0 picks one)
        print(f"foxglove_node: Foxglove WebSocket server on ws://{host}:{self.server.port}", file=sys.stderr,
              flush=True)
        self.channels: dict[str, foxglove.Channel | None] = {}
        self.fix_channels: dict[int, LocationFixChannel] = {}
        self._subs = {}
        self._truth_cls = None
        # wall-clock timer: under use_sim_time a sim-time timer would wait for a /clock that may never come
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(float(p("discovery_period_s", 0.2).value), self.discover, clock=wall)
        self.discover()

    def discover(self) -> None:
        """Advertise and subscribe every new topic that has a publisher."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.channels or topic in self.exclude:
                continue
            infos = self.get_publishers_info_by_topic(topic)
            if not infos:
                continue
            msgtype = types[0]
            try:
                cls = message_class(msgtype)
                schema = ros2msg_schema(msgtype)
            except (ImportError, AttributeError, ValueError, KeyError) as exc:
                self.get_logger().warning(f"{topic}: {exc}; not served")
                self.channels[topic] = None
                continue
            self.channels[topic] = foxglove.Channel(topic, schema=schema, message_encoding="cdr")
            if topic == TOPIC_TRUTH:
                self._truth_cls = cls
            self._subs[topic] = self.create_subscription(cls, topic, self._callback(topic), self._qos(topic, infos),
                                                         raw=True)

    @staticmethod
    def _qos(topic: str, infos) -> QoSProfile:
        """The topic contract's QoS (the publishers' own); a topic outside it (a played bag's) gets QOS_SENSOR's
        depth with the reliability its publishers offer, since a reliable reader never matches a best-effort
        writer."""
        known = publisher_profile(topic)
        if known is not None:
            return known
        if all(i.qos_profile.reliability == ReliabilityPolicy.RELIABLE for i in infos):
            return QOS_SENSOR
        return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=QOS_SENSOR.depth,
                          reliability=ReliabilityPolicy.BEST_EFFORT, durability=DurabilityPolicy.VOLATILE)

    def _callback(self, topic: str):
        channel = self.channels[topic]

        def on_message(data: bytes) -> None:
            now = self.get_clock().now().nanoseconds
            channel.log(data, log_time=now)
            if topic == TOPIC_TRUTH:
                self._map(data, now)
        return on_message

    def _map(self, data: bytes, now_ns: int) -> None:
        """LocationFix of every vehicle, at most once per fix period of the truth's own stamps."""
        truth = deserialize_message(data, self._truth_cls)
        stamp_ns = truth.header.stamp.sec * 1_000_000_000 + truth.header.stamp.nanosec
        if not self.throttle.due(stamp_ns):
            return
        self.server.broadcast_time(now_ns)
        for fix in vehicle_fixes(truth.position, truth.speed, truth.truck_index):
            channel = self.fix_channels.get(fix.index)
            if channel is None:
                channel = self.fix_channels[fix.index] = LocationFixChannel(fix.topic)
            channel.log(location_fix(fix, stamp_ns), log_time=now_ns)

    def destroy_node(self) -> None:
        """Close the server (clients see it go) before the node goes."""
        self.server.stop()
        super().destroy_node()


def main(args=None) -> int:
    """Entry point: ``foxglove_node --ros-args -p port:=8765 [-p host:=0.0.0.0]``."""
    return run_node(FoxgloveNode, args)


if __name__ == "__main__":
    sys.exit(main())
