"""One side of tests/test_stalled_reader.py: ``python -m tests.reliable_peer writer|reader TOPIC``.

The writer offers the sim's QoS on a state topic (topics.SPEC_SENSOR) and publishes on request: each stdin line
``N`` publishes N states at once, ``pace`` one state, and it answers ``sent SEQ`` (the newest sequence number,
in the state's position field). The reader reads it as the planning node reads /vehicle/state
(topics.SPEC_NEWEST) and prints ``heard SEQ`` for every state it takes.
"""
from __future__ import annotations

import sys

import rclpy
from ccc_msgs.msg import VehicleState
from rclpy.node import Node

from ccc_ros.nodes.qos import QOS_NEWEST, QOS_SENSOR


def main(role: str, topic: str) -> None:
    rclpy.init()
    node = Node(f"reliable_peer_{role}")
    if role == "writer":
        pub = node.create_publisher(VehicleState, topic, QOS_SENSOR)
        seq = 0
        for line in sys.stdin:
            for _ in range(1 if line.strip() == "pace" else int(line)):
                seq += 1
                pub.publish(VehicleState(position=float(seq)))
            print("sent", seq, flush=True)
    elif role == "reader":
        node.create_subscription(VehicleState, topic, lambda m: print("heard", int(m.position), flush=True),
                                 QOS_NEWEST)
        rclpy.spin(node)
    else:
        raise ValueError(f"role: {role!r} must be writer or reader")


if __name__ == "__main__":
    main(*sys.argv[1:3])
