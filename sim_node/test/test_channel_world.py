"""The V2V channel and the world's sensors (no ROS)."""
import math

import numpy as np
import pytest

from ccc_ros.network import Channel, parse_network
from sim_node.channel import V2VChannel
from sim_node.world import World, road_to_wgs84

SCEN = {
    "range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0},
    "vehicles": [{"length": 4.8, "broadcasts": True, "profile": {"kind": "constant", "speed": 20.0}},
                 {"length": 4.5, "broadcasts": True, "links": [{"from": 0, "alpha": 0.5, "beta": 0.7, "delay": 0.8}]},
                 {"kind": "truck", "links": [{"from": 1, "alpha": 0.3, "beta": 0.5, "delay": 0.5}]}],
    "duration": 30.0,
}


def test_channel_latency_jitter_and_loss_statistics():
    ch = V2VChannel(Channel(latency=0.1, jitter=0.05, loss=0.3, range=300.0), np.random.default_rng(3))
    n = 20000
    for k in range(n):
        ch.send(0.1 * k, 1, k, distance=100.0)
    out = ch.deliver(1e9)
    frac = len(out) / n
    assert abs(frac - 0.7) < 4 * math.sqrt(0.3 * 0.7 / n)
    delays = np.array([d.time - 0.1 * d.payload for d in out])
    assert delays.min() >= 0.1 and delays.max() <= 0.15 + 1e-12
    assert abs(delays.mean() - 0.125) < 0.002              # uniform jitter: mean latency + jitter/2
    assert all(a.time <= b.time for a, b in zip(out, out[1:]))


def test_channel_range_limit_drops_far_senders():
    ch = V2VChannel(Channel(range=300.0), np.random.default_rng(0))
    ch.send(0.0, 1, "near", distance=-299.0)
    ch.send(0.0, 2, "far", distance=301.0)
    assert [d.payload for d in ch.deliver(1.0)] == ["near"] and ch.lost_range == 1


def test_world_sends_10hz_bsms_and_20hz_radar_at_equilibrium():
    net = parse_network(SCEN)
    w = World(net, step=0.02)
    out = [w.sense_initial()]
    gaps = []
    truck = w.truck_index
    for _ in range(250):                                   # 5 s
        # hold the truck at equilibrium speed by commanding the drag + rolling force
        w.apply_command(0.0, w.command.gear, 0.0)
        out.append(w.advance())
        gaps.append(w.chain.gaps()[truck - 1])
    bsm = [d.payload for o in out for d in o.bsm_deliveries]
    radar = [r for o in out for r in o.radar]
    per_sender = {s: [b.generation_time for b in bsm if b.sender == s] for s in (0, 1)}
    assert all(len(v) == 51 for v in per_sender.values())
    assert np.allclose(np.diff(per_sender[0]), 0.1)
    assert len(radar) == 101 and np.allclose(np.diff([r.time for r in radar]), 0.05)
    # the radar range is the truck's bumper-to-bumper gap
    assert radar[-1].range == pytest.approx(gaps[-1])
    # t = 0: the uniform-flow gap of the truck's range policy at the head's 20 m/s (Theorem 1)
    assert radar[0].range == pytest.approx(net.truck.range_policy.gap(20.0), abs=1e-9)
    lat, lon = road_to_wgs84(1000.0)
    assert lat == pytest.approx(42.2808) and (lon - road_to_wgs84(0.0)[1]) * 111320 * math.cos(
        math.radians(lat)) == pytest.approx(1000.0, rel=2e-3)


def test_world_rejects_bad_commands():
    w = World(parse_network(SCEN))
    with pytest.raises(ValueError, match="engine_torque"):
        w.apply_command(float("nan"), 5, 0.0)
    with pytest.raises(ValueError, match="gear"):
        w.apply_command(100.0, 11, 0.0)


def test_gilbert_elliott_loss_has_the_asked_mean_and_burst_length():
    ch = V2VChannel(Channel(loss=0.3, model="gilbert_elliott", burst_length=5.0), np.random.default_rng(11))
    n = 100000
    for k in range(n):
        ch.send(0.1 * k, 1, k, distance=0.0)
    got = {d.payload for d in ch.deliver(1e9)}
    lost = np.array([k not in got for k in range(n)])
    assert abs(lost.mean() - 0.3) < 0.01
    edges = np.diff(np.concatenate([[0], lost.astype(int), [0]]))
    bursts = np.flatnonzero(edges == -1) - np.flatnonzero(edges == 1)
    assert abs(bursts.mean() - 5.0) < 0.2       # geometric bursts with mean 1/r
    # Bernoulli loss of the same mean has bursts of 1/(1 - loss) = 1.43 packets
    ch2 = V2VChannel(Channel(loss=0.3), np.random.default_rng(11))
    for k in range(n):
        ch2.send(0.1 * k, 1, k, distance=0.0)
    got2 = {d.payload for d in ch2.deliver(1e9)}
    lost2 = np.array([k not in got2 for k in range(n)])
    e2 = np.diff(np.concatenate([[0], lost2.astype(int), [0]]))
    assert abs((np.flatnonzero(e2 == -1) - np.flatnonzero(e2 == 1)).mean() - 1 / 0.7) < 0.05


def test_the_trucks_radar_sees_a_cut_in_vehicle_once_it_is_in_the_lane():
    scen = {**SCEN, "vehicles": [SCEN["vehicles"][0],
                                 {**SCEN["vehicles"][1], "cut_in": {"time": 2.0, "speed": 20.0}},
                                 SCEN["vehicles"][2]]}
    w = World(parse_network(scen), step=0.02)
    first = w.sense_initial().radar[0]
    gap0 = w.chain.gaps()[1]                          # truck -> head, vehicle 1 still in the next lane
    assert first.range == pytest.approx(gap0)
    radar = []
    for _ in range(150):                              # 3 s
        w.apply_command(0.0, w.command.gear, 0.0)
        radar += w.advance().radar
    before = [r for r in radar if r.time < 2.0 - 1e-9]
    after = [r for r in radar if r.time > 2.0 + 0.02]
    assert min(r.range for r in before) > 0.9 * gap0
    # in the lane: the radar range is the gap to vehicle 1, half of what is left of the old gap
    assert after[0].range == pytest.approx((before[-1].range - 4.5) / 2, abs=0.5)
    assert after[-1].range == pytest.approx(w.chain.gaps()[1])
