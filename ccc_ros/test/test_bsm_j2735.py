"""J2735 BSM fields: the path history's chord rule, what the importers keep and mark unavailable, and J2735's
"unavailable" values through a bag and the input gate."""
from __future__ import annotations

import csv
import math
from pathlib import Path

import pytest

from ccc_ros import j2735
from ccc_ros.bag.importers import BSM_TYPE, TOPIC_BSM, import_openacc, import_spmd
from ccc_ros.bag.reader import read_messages
from ccc_ros.bag.writer import BagWriter, qos_dict
from ccc_ros.io.spmd import GENTIME_EPOCH_UNIX

DATA = Path(__file__).resolve().parent / "data"
HDR = DATA / "spmd" / "bsm_header.csv"
OPENACC = DATA / "openacc" / "short4_v1-4_45s.csv"
R_EARTH = 6_378_137.0


def _circle(radius: float, speed: float, seconds: float, lat0=42.28, lon0=-83.74):
    """10 Hz positions of a vehicle driving a circle of ``radius`` m at ``speed`` m/s."""
    out = []
    for k in range(int(seconds * 10) + 1):
        t = 0.1 * k
        phi = speed * t / radius
        east, north = radius * math.sin(phi), radius * (1.0 - math.cos(phi))
        lat = lat0 + math.degrees(north / R_EARTH)
        lon = lon0 + math.degrees(east / (R_EARTH * math.cos(math.radians(lat0))))
        out.append(j2735.PathPoint(t, lat, lon, 0.0, speed, math.degrees(phi) % 360.0))
    return out


@pytest.mark.parametrize("radius", [25.0, 60.0])
def test_path_history_keeps_every_past_position_within_1_m_of_its_chords(radius):
    """On a curve the chord rule sets the points: between two consecutive points (and between the newest point
    and the vehicle) no 10 Hz position is 1 m or more from the chord, and the points are not denser than the rule
    needs (some chord comes close to the 1 m allowed) nor further apart than 20 m."""
    track = _circle(radius, 12.0, 40.0)
    ph = j2735.PathHistory()
    worst_seen = 0.0
    for i, now in enumerate(track):
        ph.update(now)
        pts = ph.points(now)
        if i < 30:
            continue
        assert 1 <= len(pts) <= j2735.PH_MAX_POINTS
        times = [now.t] + [round(now.t - p.time_offset, 6) for p in pts]
        assert times == sorted(times, reverse=True)
        by_t = {round(q.t, 6): q for q in track[:i + 1]}
        nodes = [by_t[round(t, 6)] for t in times]
        for p, q in zip(pts, nodes[1:]):         # every point is a position the vehicle was at, to the float
            assert (p.latitude_offset, p.longitude_offset) == (q.latitude - now.latitude, q.longitude - now.longitude)
        travelled = 0.0
        for a, b in zip(nodes, nodes[1:]):
            between = [q for q in track if b.t < q.t < a.t]
            err = j2735.chord_error(b, a, between)
            assert err < j2735.PH_ALLOWABLE_ERROR_M, (now.t, a.t, b.t, err)
            worst_seen = max(worst_seen, err)
            chord = math.hypot(*j2735.local_xy(a.latitude, a.longitude, b.latitude, b.longitude))
            assert chord <= j2735.PH_MAX_SPACING_M + 1e-9
            travelled += chord
        assert travelled <= j2735.PH_TOTAL_DISTANCE_M
    # a 25 m circle: the rule sets the points (chord ~14 m, sagitta ~1 m); a 60 m one: the 20 m cap does
    assert worst_seen > (0.8 if radius == 25.0 else 0.6)


def test_path_history_rejects_a_bad_setting():
    with pytest.raises(ValueError, match="allowable_error"):
        j2735.PathHistory(allowable_error=0.0)
    with pytest.raises(ValueError, match="max_points"):
        j2735.PathHistory(max_points=0)


def test_spmd_import_keeps_every_column_and_marks_the_rest_unavailable(tmp_path):
    """The fixture with a distinct Ay, Az, PathCount, RadiusOfCurve and Confidence in every row (a curve to the
    left and to the right, a straight path, growing path histories): each message carries its row's values."""
    with open(HDR, newline="") as fh:
        table = list(csv.DictReader(fh))
    for i, row in enumerate(table):
        row.update(Ay=f"{0.15 * i - 1.2:.2f}", Az=f"{9.70 + 0.01 * i:.2f}", PathCount=str(i % 16),
                   RadiusOfCurve="3276.7" if i % 5 == 0 else f"{(-1) ** i * (40.0 + 7.5 * i):.1f}",
                   Confidence=f"{50.0 + 2.5 * i:.1f}")
    varied = tmp_path / "varied.csv"
    with open(varied, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(table[0]))
        w.writeheader()
        w.writerows(table)
    import_spmd([varied], tmp_path / "bag")
    rows = {}
    for row in table:
        ns = (GENTIME_EPOCH_UNIX * 10**6 + int(row["Gentime"])) * 1000
        rows[(int(row["TxDevice"]), ns)] = row
    msgs = [m for _, _, m in read_messages(tmp_path / "bag", [TOPIC_BSM])]
    assert len(msgs) == len(rows) == 20
    distinct = set()
    for m in msgs:
        row = rows[(m.temporary_id, m.generation_time.sec * 10**9 + m.generation_time.nanosec)]
        assert m.accel_lat == float(row["Ay"]) and m.accel_vert == float(row["Az"])
        assert m.yaw_rate == float(row["Yawrate"]) and m.accel_long == float(row["Ax"])
        assert m.path_history_count == int(row["PathCount"]) and len(m.path_history) == 0
        assert m.radius_of_curvature == float(row["RadiusOfCurve"])
        assert m.path_confidence == float(row["Confidence"])
        distinct.add((m.accel_lat, m.path_history_count, m.radius_of_curvature, m.path_confidence))
        # SPMD logs no brakes, accuracy, transmission, steering, vehicle data: J2735 "unavailable"
        assert m.brake_status == j2735.BRAKES_UNAVAILABLE and m.transmission_state == j2735.TRANSMISSION_UNAVAILABLE
        assert (m.traction_control, m.abs_status, m.stability_control, m.brake_boost, m.auxiliary_brakes) == (0,) * 5
        assert all(math.isnan(x) for x in (m.semi_major_accuracy, m.semi_minor_accuracy, m.semi_major_orientation,
                                           m.steering_wheel_angle, m.mass, m.height))
        assert m.vehicle_class == j2735.VEHICLE_CLASS_UNKNOWN
    assert len(distinct) == 20 and (-1.2, 0, 3276.7, 50.0) in distinct and (0.15, 9, -107.5, 72.5) in distinct


def test_openacc_import_fills_what_the_file_has_and_marks_the_rest_unavailable(tmp_path):
    import_openacc(OPENACC, tmp_path / "bag", ego=4)
    msgs = [m for _, _, m in read_messages(tmp_path / "bag", [TOPIC_BSM])]
    assert len(msgs) == 1350
    for m in msgs:
        assert math.isfinite(m.latitude) and math.isfinite(m.speed)         # the file's GNSS and speed
        assert m.vehicle_class == j2735.VEHICLE_CLASS_PASSENGER            # OpenACC: passenger cars
        assert m.brake_status == j2735.BRAKES_UNAVAILABLE and m.transmission_state == 7
        assert m.path_history_count == j2735.PATH_COUNT_UNAVAILABLE and len(m.path_history) == 0
        assert all(math.isnan(x) for x in (m.semi_major_accuracy, m.accel_lat, m.accel_vert, m.radius_of_curvature,
                                           m.path_confidence, m.steering_wheel_angle))


def test_unavailable_values_round_trip_through_a_bag_and_pass_the_gate(tmp_path):
    """A sim BSM whose speed, heading and acceleration are J2735 "unavailable" (NaN) and whose enumerations are
    the unavailable codes: published as rclpy serialises it, written to a bag, read back by rosbags and by rclpy,
    every value is what was sent, and the input gate accepts it (unavailable is not invalid)."""
    from rclpy.serialization import deserialize_message, serialize_message

    from ccc_msgs.msg import BasicSafetyMessage
    from ccc_ros.nodes.input_gate import InputGate
    from sim_node.node import bsm_message
    from sim_node.world import BsmSample
    sample = BsmSample(sender=1, temporary_id=7, msg_count=3, generation_time=10.0, latitude=42.28,
                       longitude=-83.74, elevation=math.nan, speed=math.nan, heading=math.nan,
                       accel_long=math.nan, yaw_rate=math.nan, length=4.8, width=1.8,
                       brake_status=j2735.BRAKES_UNAVAILABLE, road_position=100.0, sec_mark=10000,
                       path_history=[j2735.PathHistoryPoint(0.0, -1e-4, math.nan, 0.5, math.nan, math.nan)],
                       path_history_count=1)
    sent = bsm_message(sample, 10.05)
    writer = BagWriter(tmp_path / "bag")
    writer.add_topic(TOPIC_BSM, BSM_TYPE, [qos_dict("best_effort", depth=200)])
    writer.write(TOPIC_BSM, 10_050_000_000, serialize_message(sent))
    writer.close()
    (_, _, back), = list(read_messages(tmp_path / "bag", [TOPIC_BSM]))
    data = next((tmp_path / "bag").glob("*.mcap"))
    from mcap.reader import make_reader
    with open(data, "rb") as fh:
        (_, _, raw), = list(make_reader(fh).iter_messages())
    again = deserialize_message(raw.data, BasicSafetyMessage)

    def same(a, b):
        return (math.isnan(a) and math.isnan(b)) if isinstance(a, float) and math.isnan(a) else a == b
    for name in ("speed", "heading", "accel_long", "yaw_rate", "elevation", "semi_major_accuracy",
                 "semi_minor_accuracy", "semi_major_orientation", "steering_wheel_angle", "accel_lat", "accel_vert",
                 "radius_of_curvature", "path_confidence", "mass", "height", "brake_status", "transmission_state",
                 "traction_control", "abs_status", "stability_control", "brake_boost", "auxiliary_brakes",
                 "vehicle_class", "path_history_count", "latitude", "road_position"):
        for m in (back, again):
            assert same(getattr(sent, name), getattr(m, name)), name
    assert math.isnan(back.speed) and back.transmission_state == 7 and back.brake_status == 0x10
    assert back.vehicle_class == 0 and back.traction_control == 0
    (p,) = back.path_history
    assert p.longitude_offset == -1e-4 and p.time_offset == 0.5 and math.isnan(p.speed) and math.isnan(p.heading)
    gate = InputGate("")
    assert gate.check(again) is None and gate.rejected() == {}
