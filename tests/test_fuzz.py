"""Fuzz: 10^5 random and malformed BSM and radar messages into the planning and execution callbacks,
in-process (discovery off). No exception, no NaN or infinity in anything published, every bad one counted.

3·10^4 messages come from hypothesis strategies (edge-case biased, shrunk on failure); 7·10^4 more from a seeded
numpy generator of the same field mixture (a failure names its seed and block of 1000). Drawing a message
field by field through hypothesis costs about twice what the callbacks do, which made this file the slowest
test of the suite (137 s for 10^5 hypothesis messages)."""
from __future__ import annotations

import math

import numpy as np
import pytest
import rclpy
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from builtin_interfaces.msg import Time
from ccc_msgs.msg import BasicSafetyMessage, RadarTrack, VehicleState
from std_msgs.msg import Header

from ccc_ros.nodes.execution_node import ExecutionNode
from ccc_ros.nodes.planning_node import PlanningNode


ANY_FLOAT = st.floats(allow_nan=True, allow_infinity=True, width=64)
NEAR_FLOAT = st.one_of(st.floats(-50, 150), st.just(math.nan), st.just(math.inf), st.just(-math.inf))
PER_EXAMPLE = 100
# 10^5 messages in all. Hypothesis draws (and shrinks) edge cases field by field at about ten times the cost
# per message of the seeded numpy mixture, so it gets the smaller share
EXAMPLES = 100           # 10^4 messages through hypothesis
BULK_SEEDS, BULK_PER_SEED = 9, 10_000     # 9·10^4 messages from the seeded generator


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
    planning = PlanningNode(context=ctx)
    execution = ExecutionNode(context=ctx)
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
    _feed(nodes, messages)


def _feed(nodes, messages, where: str = "") -> None:
    """Hand messages to the callbacks (a vehicle state every 10th), then check everything published."""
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
        assert not _finite(msg), (where, type(msg).__name__, _finite(msg))
    published.clear()


def _floats(rng: np.random.Generator, size: int, lo: float, hi: float, clean: np.ndarray) -> np.ndarray:
    """The strategies' float mixture: in [lo, hi] where ``clean``; elsewhere 70 % in [lo, hi], 15 %
    NaN/±inf/±0/huge/subnormal, 15 % any bit pattern."""
    out = rng.uniform(lo, hi, size)
    kind = np.where(clean, 0.5, rng.random(size))
    special = np.array([math.nan, math.inf, -math.inf, 0.0, -0.0, 1e308, -1e308, 5e-324])
    out = np.where(kind < 0.15, special[rng.integers(0, len(special), size)], out)
    raw = rng.integers(0, 2**64, size, dtype=np.uint64).view(np.float64)
    return np.where(kind > 0.85, raw, out)


def bulk_messages(seed: int, count: int, t0: float) -> list:
    """``count`` messages fed from clock time ``t0`` on (a state every 10, 0.02 s apart): a clean stream of
    BSMs from senders 1-3 every 0.1 s and radar every 0.05 s (consistent times, counts and positions, so the
    planner really plans), between random BSMs and radar tracks (3:1) drawn from the seeded mixture of valid,
    edge and garbage fields."""
    rng = np.random.default_rng(seed)
    clean = rng.random(count) < 0.3          # random messages with every field in its plausible range
    f = {name: _floats(rng, count, lo, hi, clean) for name, lo, hi in (
        ("lat", -90, 90), ("lon", -180, 180), ("speed", 0, 40), ("heading", 0, 359), ("accel", -8, 4),
        ("length", 2, 20), ("width", 1, 3), ("pos", 0, 3000), ("dt", 0, 0.1), ("range", 0, 200),
        ("rate", -10, 10))}
    tid = np.where(rng.random(count) < 0.5, rng.integers(1, 4, count), rng.integers(0, 2**32, count))
    gen = t0 + rng.uniform(-5, 1, count)
    out = []
    for k in range(count):
        tk = t0 + 0.02 * (k // 10)
        if k % 50 in (5, 15, 25):            # the clean stream: sender s at 20 m/s, 20 m apart
            sender, g = 1 + (k % 50) // 10, round(tk - 0.04, 2)
            out.append(BasicSafetyMessage(
                header=Header(stamp=_time(tk)), generation_time=_time(g), temporary_id=sender,
                msg_count=int(round(g / 0.1)) % 128, sec_mark=int(g * 1000) % 60000, latitude=math.nan,
                longitude=math.nan, speed=20.0, heading=90.0, accel_long=0.0, length=4.5, width=1.8,
                road_position=20.0 * g + 20.0 * (4 - sender)))
        elif k % 25 == 12:
            out.append(RadarTrack(header=Header(stamp=_time(tk)), range=15.5, range_rate=0.0, valid=True))
        elif rng.random() < 0.75:
            t = int(tid[k])
            out.append(BasicSafetyMessage(
                header=Header(stamp=_time(gen[k] + f["dt"][k])), generation_time=_time(gen[k]), temporary_id=t,
                msg_count=int(rng.integers(0, 128 if clean[k] else 256)),
                sec_mark=int(rng.integers(0, 60000 if clean[k] else 65536)),
                latitude=float(f["lat"][k]), longitude=float(f["lon"][k]), speed=float(f["speed"][k]),
                heading=float(f["heading"][k]), accel_long=float(f["accel"][k]), length=float(f["length"][k]),
                width=float(f["width"][k]), road_position=float(f["pos"][k]),
                certificate=[1, 2, 3] if t % 7 == 0 else [], signature=[9] * (t % 5)))
        else:
            out.append(RadarTrack(header=Header(stamp=_time(gen[k])), range=float(f["range"][k]),
                                  range_rate=float(f["rate"][k]), valid=bool(rng.random() < 0.8)))
    return out


@pytest.mark.parametrize("seed", range(BULK_SEEDS))
def test_bulk_random_inputs_never_break_the_truck_software(nodes, seed):
    for start in range(0, BULK_PER_SEED, 1000):
        _feed(nodes, bulk_messages(seed * 1000 + start // 1000, 1000, clock["t"]), where=f"seed {seed}, block {start}")


def test_every_bad_message_was_counted(nodes):
    planning, _, _ = nodes
    rejected = sum(planning.gate.rejected().values())
    total = planning.stats.received["/v2x/bsm"] + planning.stats.received["/radar/lead"]
    accepted = planning.gate.bsm.accepted + planning.gate.radar.accepted
    assert total >= 10**5 * 0.9
    assert accepted + rejected == total and rejected > total * 0.5
