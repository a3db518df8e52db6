"""The topic contract of the graph (DESIGN.md): every topic's name, message type and QoS, without rclpy.

A truck's topics are RELATIVE names, resolved in the namespace its nodes run in (``truck_<index>``): started
with ``--ros-args -r __ns:=/truck_3`` its planning node reads ``/truck_3/vehicle/state``; started without a
namespace it reads ``/vehicle/state``, the single truck's topics of a graph with one truck and of the bags
recorded before there were namespaces. ``/clock``, ``/sim/truth`` and ``/diagnostics`` are global (absolute):
one clock, one ground truth, one diagnostics stream for the whole graph.

The QoS profiles are plain data here (:class:`QosSpec`) so that the bag tools and the analysis can read the
contract without loading rclpy; :mod:`ccc_ros.nodes.qos` builds the rclpy profiles the nodes use from them.
"""
from __future__ import annotations

import re
from dataclasses import dataclass
from typing import NamedTuple

# a truck's topics, relative to its namespace
BSM = "v2x/bsm"
RADAR = "radar/lead"
STATE = "vehicle/state"
LINKS = "perception/links"
DESIRED = "planning/desired"
COMMAND = "execution/command"
CERTIFICATE = "planning/certificate"     # the gains' runtime certificate, once a second (designed gains)
TRUCK_TOPICS = (BSM, RADAR, STATE, LINKS, DESIRED, COMMAND, CERTIFICATE)

# the graph's global topics
CLOCK = "/clock"
TRUTH = "/sim/truth"
DIAGNOSTICS = "/diagnostics"
GLOBAL_TOPICS = (CLOCK, TRUTH, DIAGNOSTICS)

TYPES = {BSM: "ccc_msgs/msg/BasicSafetyMessage", RADAR: "ccc_msgs/msg/RadarTrack",
         STATE: "ccc_msgs/msg/VehicleState", LINKS: "ccc_msgs/msg/PerceptionReport",
         DESIRED: "ccc_msgs/msg/DesiredState", COMMAND: "ccc_msgs/msg/ActuatorCommand",
         CERTIFICATE: "ccc_msgs/msg/GainCertificate",
         CLOCK: "rosgraph_msgs/msg/Clock", TRUTH: "ccc_msgs/msg/SimTruth",
         DIAGNOSTICS: "diagnostic_msgs/msg/DiagnosticArray"}

NAMESPACE_PREFIX = "truck_"
_TRUCK_NAMESPACE = re.compile(r"^/?truck_(0|[1-9][0-9]*)$")


@dataclass(frozen=True)
class QosSpec:
    """One QoS profile of the contract, by rosbag2's policy names (history keep_last, durability volatile)."""

    reliability: str      # "reliable" or "best_effort"
    depth: int
    history: str = "keep_last"
    durability: str = "volatile"


# BSMs are best effort like a radio; the rest is reliable. A reliable KEEP_LAST writer drops its oldest sample
# when its history is full, acknowledged or not: the depth is what a stalled reader (a recorder paused for
# seconds) can catch up on, 20 s at 50 Hz.
SPEC_BSM = QosSpec("best_effort", 200)
SPEC_SENSOR = QosSpec("reliable", 1000)
# The control path reads only the newest state and plan: after a pause (a stalled process, a loaded machine) the
# reader holds just the last sample, so a node never answers states that are already history. Lockstep has one
# state outstanding at a time, so nothing it needs is dropped.
SPEC_NEWEST = QosSpec("reliable", 1)
# A node outside the lockstep loop (perception: its identifier fit takes 0.2-2 s of wall time while the sim runs
# on) must not lose inputs while it computes: a backlog of a minute of states, radar and BSMs.
SPEC_SENSOR_BACKLOG = QosSpec("reliable", 3000)
SPEC_BSM_BACKLOG = QosSpec("best_effort", 6000)
SPEC_CLOCK = QosSpec("reliable", 1000)

# The QoS each topic's publishers offer (sim, planning, execution, perception). DDS discovery does not carry
# history and depth, so the recorder writes them into a bag's offered QoS from here.
PUBLISHER_QOS = {BSM: SPEC_BSM, RADAR: SPEC_SENSOR, STATE: SPEC_SENSOR, LINKS: SPEC_SENSOR, DESIRED: SPEC_SENSOR,
                 COMMAND: SPEC_SENSOR, CERTIFICATE: SPEC_SENSOR, TRUTH: SPEC_SENSOR, DIAGNOSTICS: SPEC_SENSOR, CLOCK: SPEC_CLOCK}


def truck_namespace(index: int) -> str:
    """The namespace of truck ``index``'s nodes: ``truck_namespace(3) == "truck_3"``."""
    if isinstance(index, bool) or not isinstance(index, int) or index < 0:
        raise ValueError(f"truck index: {index!r} must be an integer >= 0")
    return f"{NAMESPACE_PREFIX}{index}"


def truck_topic(truck: int | str | None, name: str) -> str:
    """The absolute name of a truck's topic: ``truck_topic(3, "v2x/bsm") == truck_topic("truck_3", "v2x/bsm")
    == "/truck_3/v2x/bsm"``; ``truck`` None (or "" or "/"): the single un-namespaced truck, ``"/v2x/bsm"``."""
    if name not in TRUCK_TOPICS:
        raise ValueError(f"truck topic: {name!r} is not one of {', '.join(TRUCK_TOPICS)}")
    if truck is None or truck in ("", "/"):
        return f"/{name}"
    if isinstance(truck, str):
        if not _TRUCK_NAMESPACE.match(truck):
            raise ValueError(f"truck namespace: {truck!r} is not truck_<index>")
        return f"/{truck.lstrip('/')}/{name}"
    return f"/{truck_namespace(truck)}/{name}"


class TruckTopic(NamedTuple):
    """A recorded topic that belongs to a truck: its index (None: the single un-namespaced truck) and its
    relative name."""

    truck: int | None
    name: str


def parse_truck_topic(topic: str) -> TruckTopic | None:
    """Which truck a (recorded) topic belongs to: ``"/truck_3/v2x/bsm"`` → TruckTopic(3, "v2x/bsm"),
    ``"/v2x/bsm"`` → TruckTopic(None, "v2x/bsm") (the single truck: bags from before namespaces still read);
    None for a global topic or one outside the contract."""
    path = topic.strip("/")
    for name in TRUCK_TOPICS:
        if path == name:
            return TruckTopic(None, name)
        if path.endswith("/" + name):
            m = _TRUCK_NAMESPACE.match(path[:-len(name) - 1])
            if m:
                return TruckTopic(int(m.group(1)), name)
    return None


def contract_name(topic: str) -> str | None:
    """The contract's name of an absolute topic (relative for a truck's, absolute for a global one), or None."""
    if topic in GLOBAL_TOPICS:
        return topic
    parsed = parse_truck_topic(topic)
    return None if parsed is None else parsed.name


def publisher_qos(topic: str) -> QosSpec | None:
    """The QoS the publishers of an absolute ``topic`` offer (any truck's namespace), None outside the contract."""
    name = contract_name(topic)
    return None if name is None else PUBLISHER_QOS[name]


# The single (un-namespaced) truck's absolute names, for what reads or writes one truck's topics by name: the
# sim of a one-truck graph, the importers of real recordings, replay and the tests.
TOPIC_BSM = truck_topic(None, BSM)
TOPIC_RADAR = truck_topic(None, RADAR)
TOPIC_STATE = truck_topic(None, STATE)
TOPIC_LINKS = truck_topic(None, LINKS)
TOPIC_DESIRED = truck_topic(None, DESIRED)
TOPIC_COMMAND = truck_topic(None, COMMAND)
TOPIC_CERTIFICATE = truck_topic(None, CERTIFICATE)
TOPIC_TRUTH = TRUTH
TOPIC_DIAGNOSTICS = DIAGNOSTICS
TOPIC_CLOCK = CLOCK
