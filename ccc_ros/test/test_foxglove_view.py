"""ccc_ros.io.foxglove_view: the map positions are the sim's BSM coordinates, the fixes encode as
foxglove.LocationFix, the schemas are the bag's."""
from __future__ import annotations

import math

import pytest

from ccc_ros.bag.types import message_definition
from ccc_ros.io.foxglove_view import FixThrottle, location_fix, ros2msg_schema, vehicle_fixes
from sim_node.world import road_to_wgs84


def test_fixes_are_the_sims_road_coordinates():
    fixes = vehicle_fixes([500.0, 470.2, 441.0], [20.0, 19.5, 21.0], truck_index=2)
    assert [f.topic for f in fixes] == ["/map/vehicle_0", "/map/vehicle_1", "/map/vehicle_2"]
    assert [f.is_truck for f in fixes] == [False, False, True]
    for f, s in zip(fixes, (500.0, 470.2, 441.0)):
        assert (f.latitude, f.longitude) == road_to_wgs84(s)
    # east-bound: 59 m of road between head and truck is 59 m of longitude at the origin's latitude
    metres = (fixes[0].longitude - fixes[2].longitude) * math.pi / 180 * 6_378_137.0 * math.cos(
        math.radians(fixes[0].latitude))
    assert metres == pytest.approx(59.0, abs=1e-6)
    with pytest.raises(ValueError, match="3 positions but 2 speeds"):
        vehicle_fixes([1.0, 2.0, 3.0], [1.0, 2.0], 0)


def test_location_fix_decodes_with_its_own_schema():
    from foxglove.messages import LocationFix
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory
    schema = LocationFix.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for fd in descriptor_pb2.FileDescriptorSet.FromString(schema.data).file:
        pool.Add(fd)
    cls = message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name))
    truck = vehicle_fixes([100.0], [20.0], 0)[0]
    msg = cls.FromString(location_fix(truck, 1_700_000_000_250_000_000).encode())
    assert (msg.latitude, msg.longitude) == road_to_wgs84(100.0)
    assert (msg.timestamp.seconds, msg.timestamp.nanos) == (1_700_000_000, 250_000_000)
    assert msg.frame_id == "vehicle_0"
    assert (msg.color.r, msg.color.g, msg.color.b) == pytest.approx((0.90, 0.30, 0.10))   # the truck's colour


def test_throttle_passes_one_sample_per_period_and_restarts_on_a_loop():
    t = FixThrottle(0.1)
    stamps = [int(k * 20e6) for k in range(11)]          # 50 Hz for 0.2 s
    assert [s for s in stamps if t.due(s)] == [0, 100_000_000, 200_000_000]
    assert t.due(0)                                       # a looped bag starts over
    with pytest.raises(ValueError, match="fix_period_s"):
        FixThrottle(-1.0)


def test_schema_is_the_bags_message_definition():
    schema = ros2msg_schema("ccc_msgs/msg/VehicleState")
    assert (schema.name, schema.encoding) == ("ccc_msgs/msg/VehicleState", "ros2msg")
    assert schema.data.decode() == message_definition("ccc_msgs/msg/VehicleState")
    with pytest.raises(KeyError, match="ccc_msgs/msg/NoSuchType"):
        ros2msg_schema("ccc_msgs/msg/NoSuchType")
