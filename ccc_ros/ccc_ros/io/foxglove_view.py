"""What the Foxglove live view serves (no rclpy): ros2msg schemas of the graph's topics and each vehicle's
WGS84 position as a ``foxglove.LocationFix``.

The ROS topics go out as ROS tools send them: the CDR bytes as published, under the ros2msg schema rosbag2
writes into a bag (:func:`ccc_ros.bag.types.message_definition`, one implementation for bags and the view), so
Foxglove decodes them as it decodes a ccc bag. The map positions come from ``/sim/truth``'s along-road
positions through the sim's own road-to-WGS84 mapping (:func:`sim_node.world.road_to_wgs84`, the one the BSM
latitude/longitude come from), so a vehicle on the map sits where its BSMs say it is.
"""
from __future__ import annotations

from dataclasses import dataclass

FIX_TOPIC_PREFIX = "/map/vehicle_"   # one LocationFix channel per vehicle: the map panel draws each as a layer
FIX_PERIOD_S = 0.1                   # [s] of message time between two fixes of a vehicle (a map needs no 50 Hz)
# RGBA of the CCC truck and of every other vehicle on the map
TRUCK_COLOR = (0.90, 0.30, 0.10, 1.0)
OTHER_COLOR = (0.15, 0.45, 0.85, 1.0)


def ros2msg_schema(msgtype: str):
    """The foxglove Schema of a ROS type (``ccc_msgs/msg/VehicleState``): the ros2msg text with its dependent
    definitions, as in the bag; KeyError naming the type when the type store does not know it."""
    import foxglove
    from ..bag.types import message_definition
    try:
        text = message_definition(msgtype)
    except Exception as exc:  # noqa: BLE001 - rosbags raises its own TypesysError for an unknown type
        raise KeyError(f"type {msgtype!r}: no message definition ({exc})") from None
    return foxglove.Schema(name=msgtype, encoding="ros2msg", data=text.encode())


@dataclass(frozen=True)
class VehicleFix:
    """One vehicle's position on the map."""

    index: int            # vehicle index, 0 = head
    latitude: float       # [deg] WGS84
    longitude: float      # [deg] WGS84
    speed: float          # [m/s]
    is_truck: bool

    @property
    def topic(self) -> str:
        return f"{FIX_TOPIC_PREFIX}{self.index}"

    @property
    def frame_id(self) -> str:
        return f"vehicle_{self.index}"


def vehicle_fixes(positions, speeds, truck_index: int) -> list[VehicleFix]:
    """Every vehicle of a ``/sim/truth`` sample (along-road positions [m], speeds [m/s]) on the map."""
    from sim_node.world import road_to_wgs84
    if len(speeds) != len(positions):
        raise ValueError(f"/sim/truth: {len(positions)} positions but {len(speeds)} speeds")
    out = []
    for i, (s, v) in enumerate(zip(positions, speeds)):
        lat, lon = road_to_wgs84(float(s))
        out.append(VehicleFix(i, lat, lon, float(v), i == truck_index))
    return out


def location_fix(fix: VehicleFix, stamp_ns: int):
    """The ``foxglove.LocationFix`` message of ``fix`` at ``stamp_ns`` (altitude 0: the road is flat on the map)."""
    from foxglove.messages import Color, LocationFix, Timestamp
    r, g, b, a = TRUCK_COLOR if fix.is_truck else OTHER_COLOR
    return LocationFix(timestamp=Timestamp(sec=stamp_ns // 1_000_000_000, nsec=stamp_ns % 1_000_000_000),
                       frame_id=fix.frame_id, latitude=fix.latitude, longitude=fix.longitude, altitude=0.0,
                       color=Color(r=r, g=g, b=b, a=a))


class FixThrottle:
    """Passes one sample per ``period_s`` of message time (the first one always); a stamp that goes back (a
    looped bag) starts over."""

    def __init__(self, period_s: float = FIX_PERIOD_S) -> None:
        if not period_s >= 0:
            raise ValueError(f"fix_period_s: {period_s} must be >= 0")
        self.period_ns = int(round(period_s * 1e9))
        self.last_ns: int | None = None

    def due(self, stamp_ns: int) -> bool:
        if self.last_ns is None or stamp_ns < self.last_ns or stamp_ns - self.last_ns >= self.period_ns:
            self.last_ns = stamp_ns
            return True
        return False
