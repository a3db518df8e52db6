"""perception_node sits outside the lockstep loop: while it is busy (an identifier fit takes 0.2-2 s of wall
time) the sim runs on. Nothing sent to it may be lost, and a late tick uses only what had arrived by its time.
In-process (discovery off): real DDS delivery into the node's queues while its executor does not spin."""
from __future__ import annotations

import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Header

from ccc_msgs.msg import BasicSafetyMessage, PerceptionReport, RadarTrack, VehicleState
from ccc_ros.nodes.common import (QOS_BSM, QOS_SENSOR, TOPIC_BSM, TOPIC_LINKS, TOPIC_RADAR, TOPIC_STATE,
                                  from_time, make_node, to_time)
from ccc_ros.nodes.perception_node import PerceptionNode


DURATION_S, STATE_HZ, BSM_HZ = 30.0, 50, 10      # 1500 states, 1500 radar, 300 BSMs: > every old queue depth


def test_a_busy_perception_node_loses_no_input_and_ticks_every_0_1_s():
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["backlog", "--ros-args", "-p", "input_delay_s:=0.02", "-p", "method:=paper"])
    perception = make_node(PerceptionNode, ctx)
    sim = Node("sim", context=ctx)
    pub_state = sim.create_publisher(VehicleState, TOPIC_STATE, QOS_SENSOR)
    pub_radar = sim.create_publisher(RadarTrack, TOPIC_RADAR, QOS_SENSOR)
    pub_bsm = sim.create_publisher(BasicSafetyMessage, TOPIC_BSM, QOS_BSM)
    reports: list[PerceptionReport] = []
    sim.create_subscription(PerceptionReport, TOPIC_LINKS, reports.append, QOS_SENSOR)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(perception)
    ex.add_node(sim)
    try:
        deadline = time.monotonic() + 10
        while pub_state.get_subscription_count() < 1 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        # the sim's whole run while perception is "busy" (its executor does not spin): 30 s of sim time
        steps = int(DURATION_S * STATE_HZ)
        for k in range(steps):
            t = k / STATE_HZ
            pos = 20.0 * t
            if k % (STATE_HZ // BSM_HZ) == 0 and k > 0:
                # a BSM generated 50 ms ago, received now; 60 m ahead
                n = k // (STATE_HZ // BSM_HZ)
                pub_bsm.publish(BasicSafetyMessage(header=Header(stamp=to_time(t)), generation_time=to_time(t - 0.05),
                                                   temporary_id=7, msg_count=n % 128, speed=20.0,
                                                   road_position=pos + 60.0, length=4.5, width=1.8))
            pub_radar.publish(RadarTrack(header=Header(stamp=to_time(t)), range=25.0, range_rate=0.0, valid=True))
            pub_state.publish(VehicleState(header=Header(stamp=to_time(t)), position=pos, speed=20.0))
        # now it catches up
        deadline = time.monotonic() + 120
        while len(reports) < steps // (STATE_HZ // BSM_HZ) and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        for _ in range(20):
            ex.spin_once(timeout_sec=0.02)
        received = perception.stats.received
        assert received[TOPIC_STATE] == steps
        assert received[TOPIC_RADAR] == steps
        assert received[TOPIC_BSM] == steps // (STATE_HZ // BSM_HZ) - 1
        assert not any(perception.gate.rejected().values()), perception.gate.rejected()
        stamps = [from_time(r.header.stamp) for r in reports]
        assert len(stamps) == DURATION_S * BSM_HZ
        assert max(abs(a - b) for a, b in zip(stamps, [k / BSM_HZ for k in range(len(stamps))])) < 1e-6
        # BSMs arrive from t = 0.1; a tick at t takes those received by t − input_delay: none at 0 and 0.1,
        # sender 7 from 0.2 on
        assert all(not r.senders for r in reports[:2])
        assert all([s.temporary_id for s in r.senders] == [7] for r in reports[2:])
        # the late tick at t used the BSM received by t − 0.02, not the newest in the queue: it is the one
        # received at t − 0.1 (BSMs every 0.1 s; the one received at t waits in the queue)
        used = perception.inputs._latest[7]
        assert abs(used.received - (stamps[-1] - 0.1)) < 1e-6
    finally:
        ex.shutdown()
        perception.destroy_node()
        sim.destroy_node()
        rclpy.shutdown(context=ctx)


def test_the_node_run_by_hand_with_only_a_fixed_penetration_uses_it():
    """``penetration:=0.35`` alone fixes p (the learnt prior is off); nothing set learns p (prior mean 0.1);
    both set is the configuration error naming both."""
    import pytest
    from ccc_ros.perception.link_posterior import LinkPosteriorError
    for args, expect in ((["-p", "penetration:=0.35"], (0.35, 0.0)), ([], (0.0, 0.1)),
                         (["-p", "penetration_prior_mean:=0.2"], (0.0, 0.2))):
        ctx = rclpy.Context()
        rclpy.init(context=ctx, args=["by_hand", "--ros-args", *args])
        try:
            node = make_node(PerceptionNode, ctx)
            post = node.pipeline.config.posterior
            assert (post.penetration, post.prior_mean) == expect
            node.destroy_node()
        finally:
            rclpy.shutdown(context=ctx)
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["by_hand", "--ros-args", "-p", "penetration:=0.35", "-p",
                                  "penetration_prior_mean:=0.1"])
    try:
        with pytest.raises(LinkPosteriorError, match=r"penetration_prior_mean: 0\.1 .* penetration: 0\.35"):
            make_node(PerceptionNode, ctx)
    finally:
        rclpy.shutdown(context=ctx)
