"""The topic contract's QoS as rclpy profiles (the values, and why they are what they are: :mod:`ccc_ros.topics`).

Apart from the contract because a QoSProfile loads rclpy's C extension: the bag tools and the analysis read
the contract's names and QoS from :mod:`ccc_ros.topics` without it.
"""
from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from .. import topics

_RELIABILITY = {"reliable": ReliabilityPolicy.RELIABLE, "best_effort": ReliabilityPolicy.BEST_EFFORT}
_HISTORY = {"keep_last": HistoryPolicy.KEEP_LAST, "keep_all": HistoryPolicy.KEEP_ALL}
_DURABILITY = {"volatile": DurabilityPolicy.VOLATILE, "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}


def profile(spec: topics.QosSpec) -> QoSProfile:
    """The rclpy profile of one of the contract's QoS specs."""
    return QoSProfile(history=_HISTORY[spec.history], depth=spec.depth, reliability=_RELIABILITY[spec.reliability],
                      durability=_DURABILITY[spec.durability])


QOS_BSM = profile(topics.SPEC_BSM)
QOS_SENSOR = profile(topics.SPEC_SENSOR)
QOS_NEWEST = profile(topics.SPEC_NEWEST)
QOS_SENSOR_BACKLOG = profile(topics.SPEC_SENSOR_BACKLOG)
QOS_BSM_BACKLOG = profile(topics.SPEC_BSM_BACKLOG)
QOS_CLOCK = profile(topics.SPEC_CLOCK)


def publisher_profile(topic: str) -> QoSProfile | None:
    """The profile the publishers of an absolute ``topic`` offer (in any truck's namespace), None outside the
    contract."""
    spec = topics.publisher_qos(topic)
    return None if spec is None else profile(spec)
