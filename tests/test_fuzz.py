"""Fuzz: 10^5 random and malformed BSM and radar messages into the planning and execution callbacks,
in-process (discovery off). No exception, no NaN or infinity in anything published, every bad one counted."""
from __future__ import annotations

import math

import pytest
import rclpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from builtin_interfaces.msg import Time
from ccc_msgs.msg import BasicSafetyMessage, RadarTrack, VehicleState
from std_msgs.msg import Header

from ccc_ros.nodes.common import make_node
from ccc_ros.nodes.execution_node import ExecutionNode
from ccc_ros.nodes.planning_node import PlanningNode


ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
NEAR_FLOAT = st.one_of(st.floats(-50, 150), st.just(math.nan), st.just(math.inf), st.just(-math.inf))
PER_EXAMPLE = 100
EXAMPLES = 1000          # 10^5 messages


def _time(x: float) -> Time:
    if not math.isfinite(x) or x < 0 or x > 2e9:
        return Time(sec=0, nanosec=0)
    return Time(sec=int(x), nanosec=int((x - int(x)) * 1e9) % 1_000_000_000)


bsm_strategy = st.builds(
    lambda tid, cnt, sm, gen, dt, lat, lon, v, hd, a, ln, w, pos, wild: BasicSafetyMessage(
        header=Header(stamp=_time(gen + dt)), generation_time=_time(gen), temporary_id=tid, msg_count=cnt,
        sec_mark=sm, latitude=lat, longitude=lon, speed=wild if math.isnan(v) else v, heading=hd, accel_long=a,
        length=ln, width=w, road_position=pos, certificate=[1, 2, 3] if tid % 7 == 0 else [],
        signature=[9] * (tid % 5)),
    st.integers(0, 2**32 - 1) | st.sampled_from([1, 2, 3]), st.integers(0, 255), st.integers(0, 65535),
    st.floats(0, 40), st.floats(-2, 2), ANY_FLOAT, ANY_FLOAT, NEAR_FLOAT, ANY_FLOAT, NEAR_FLOAT, ANY_FLOAT,
    ANY_FLOAT, ANY_FLOAT | st.floats(0, 2000), ANY_FLOAT)
radar_strategy = st.builds(lambda t, r, rr, ok: RadarTrack(header=Header(stamp=_time(t)), range=r, range_rate=rr,
                                                           valid=ok),
                           st.floats(0, 40), NEAR_FLOAT | ANY_FLOAT, NEAR_FLOAT | ANY_FLOAT, st.booleans())


def _finite(msg, path="") -> list[str]:
    """Names of non-finite float fields anywhere in a message."""
    bad = []
    for name in msg.get_fields_and_field_types():
        value = getattr(msg, name)
        if isinstance(value, float) and not math.isfinite(value):
            bad.append(path + name)
        elif hasattr(value, "get_fields_and_field_types"):
            bad += _finite(value, f"{path}{name}.")
        elif isinstance(value, list):
            for k, item in enumerate(value):
                if hasattr(item, "get_fields_and_field_types"):
                    bad += _finite(item, f"{path}{name}[{k}].")
    return bad


@pytest.fixture(scope="module")
def nodes():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["fuzz", "--ros-args", "-p", "link_source:=[-1, 2, 1]",
                                  "-p", "link_alpha:=[0.3, 0.0, 0.2]", "-p", "link_beta:=[0.5, 1.0, 0.2]",
                                  "-p", "link_delay_s:=[0.5, 0.2, 0.2]", "-p", "link_length:=[1, 2, 3]",
                                  "-p", "link_length_sum_m:=[0.0, 8.5, 13.3]"])
    planning = make_node(PlanningNode, ctx)
    execution = make_node(ExecutionNode, ctx)
    published = []
    planning.pub.publish = published.append
    execution.pub.publish = published.append
    planning.pub_diag.publish = published.append
    execution.pub_diag.publish = published.append
    yield planning, execution, published
    planning.destroy_node()
    execution.destroy_node()
    rclpy.shutdown(context=ctx)


clock = {"t": 0.0}


@settings(max_examples=EXAMPLES, deadline=None, suppress_health_check=list(HealthCheck), database=None)
@given(st.lists(st.one_of(bsm_strategy, radar_strategy), min_size=PER_EXAMPLE, max_size=PER_EXAMPLE))
def test_random_and_malformed_inputs_never_break_the_truck_software(nodes, messages):
    planning, execution, published = nodes
    for k, msg in enumerate(messages):
        if isinstance(msg, BasicSafetyMessage):
            planning.on_bsm(msg, {"received_timestamp": 2, "source_timestamp": 1})
        else:
            planning.on_radar(msg)
            execution.on_radar(msg)
        if k % 10 == 0:
            clock["t"] += 0.02
            state = VehicleState(header=Header(stamp=_time(clock["t"])), position=20.0 * clock["t"], speed=20.0,
                                 gear=8)
            planning.on_state(state)
            execution.on_state(state)
    for msg in published:
        assert not _finite(msg), (type(msg).__name__, _finite(msg))
    published.clear()


def test_every_bad_message_was_counted(nodes):
    planning, _, _ = nodes
    rejected = sum(planning.gate.rejected().values())
    total = planning.stats.received["/v2x/bsm"] + planning.stats.received["/radar/lead"]
    accepted = planning.gate.bsm.accepted + planning.gate.radar.accepted
    assert total >= 10**5 * 0.9
    assert accepted + rejected == total and rejected > total * 0.5
