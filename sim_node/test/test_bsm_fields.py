"""The sim's BSMs carry J2735 part I and part II as the simulated vehicles make them (no ROS)."""
import math

import pytest

from ccc_ros import j2735
from ccc_ros.network import parse_network
from sim_node.world import EARTH_RADIUS_M, ROAD_ORIGIN_LAT_DEG, ROAD_ORIGIN_LON_DEG, World

SCEN = {
    "range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0},
    "vehicles": [{"length": 4.8, "broadcasts": True,
                  "profile": {"kind": "sinusoid", "mean": 20.0, "amplitude": 4.0, "omega": 0.8}},
                 {"length": 4.5, "broadcasts": True, "links": [{"from": 0, "alpha": 0.5, "beta": 0.7, "delay": 0.8}]},
                 {"kind": "truck", "links": [{"from": 1, "alpha": 0.3, "beta": 0.5, "delay": 0.5}]}],
    "duration": 60.0,
}


def _road_position(lon: float) -> float:
    """Inverse of road_to_wgs84 on the straight east-bound road."""
    return math.radians(lon - ROAD_ORIGIN_LON_DEG) * EARTH_RADIUS_M * math.cos(math.radians(ROAD_ORIGIN_LAT_DEG))


def test_truck_brake_status_is_set_exactly_while_its_brake_force_is_positive():
    w = World(parse_network(SCEN))
    truck = w.truck_index
    seen = set()
    for k in range(200):
        brake = [0.0, 4000.0, 1e-3, 0.0][k // 50]          # off, hard, barely, off again
        torque = -150.0 if 100 <= k < 150 else 400.0        # the engine brake while the service brake barely acts
        gear = 1 + k % w.params.n_gears
        w.apply_command(torque, gear, brake)
        w.advance()
        f = w.j2735_fields(truck, w.truck_accel)
        assert f["brake_status"] == (0x0F if brake > 0.0 else 0x00), (k, brake)
        assert f["auxiliary_brakes"] == (j2735.STATUS_ON if torque < 0 else j2735.STATUS_OFF)
        assert f["transmission_state"] == j2735.TRANSMISSION_FORWARD      # every gear of the truck is forward
        assert f["vehicle_class"] == j2735.VEHICLE_CLASS_TRUCK and f["mass"] == pytest.approx(15876.0)
        assert f["accel_vert"] == pytest.approx(9.81 * math.cos(w.grade(w.t)))
        seen.add((f["brake_status"], f["auxiliary_brakes"]))
    assert seen == {(0x00, j2735.STATUS_OFF), (0x0F, j2735.STATUS_OFF), (0x0F, j2735.STATUS_ON)}


def test_sent_bsms_carry_a_path_history_on_the_senders_trajectory():
    """Every path history point is where the sender was time_offset before the BSM (the true trajectory, to the
    float), the points are newest first, at most 15 and 300 m back, and no past position between two points (or
    between the newest point and the BSM) is 1 m or more off their chord."""
    w = World(parse_network(SCEN))
    truth = {(j, 0): float(w.chain.s[j]) for j in (0, 1)}   # (sender, step) -> road position
    got = [d.payload for d in w.sense_initial().bsm_deliveries]
    for _ in range(int(25.0 / w.step)):
        out = w.advance()
        k = int(round(w.t / w.step))
        for j in (0, 1):
            truth[(j, k)] = float(w.chain.s[j])
        got += [d.payload for d in out.bsm_deliveries]
    assert len(got) == 2 * 251                          # 10 Hz from both senders, t = 0 .. 25 s
    longest = 0
    for b in got:
        assert b.path_history_count == len(b.path_history) <= j2735.PH_MAX_POINTS
        assert b.radius_of_curvature == j2735.RADIUS_STRAIGHT_M and b.path_confidence == 100.0
        assert b.vehicle_class == j2735.VEHICLE_CLASS_PASSENGER and b.transmission_state == 7
        assert b.brake_status == (0x0F if b.accel_long < -0.5 else 0)
        offsets = [p.time_offset for p in b.path_history]
        assert offsets == sorted(offsets) and all(o > 0 for o in offsets)
        chain = [b.road_position]
        for p in b.path_history:
            k = int(round((b.generation_time - p.time_offset) / w.step))
            s_point = _road_position(b.longitude + p.longitude_offset)
            assert p.latitude_offset == 0.0 and abs(s_point - truth[(b.sender, k)]) < 1e-6
            chain.append(s_point)
        # on the straight road a chord error is the distance back-and-forth; the travelled path is monotonic
        assert all(a >= c for a, c in zip(chain, chain[1:]))
        assert chain[0] - chain[-1] <= j2735.PH_TOTAL_DISTANCE_M + 1e-6
        assert all(a - c <= j2735.PH_MAX_SPACING_M + 1e-6 for a, c in zip(chain, chain[1:]))
        longest = max(longest, len(b.path_history))
    assert longest == j2735.PH_MAX_POINTS                  # 25 s at ~20 m/s: the 300 m history is full
