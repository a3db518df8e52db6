"""A state the sim resends (it waited longer than lockstep_resend_s for the command) never steps planning or
execution a second time: the plans and commands are the ones of a run without resends, to the bit."""
from __future__ import annotations

import rclpy
from builtin_interfaces.msg import Time
from ccc_msgs.msg import ActuatorCommand, DesiredState, RadarTrack, VehicleState
from std_msgs.msg import Header

from ccc_ros.nodes.execution_node import ExecutionNode
from ccc_ros.nodes.planning_node import PlanningNode


def _time(x: float) -> Time:
    return Time(sec=int(x), nanosec=int(round((x - int(x)) * 1e9)))


def drive(resend: bool) -> tuple[list, dict, int]:
    """60 steps of 20 ms behind a braking vehicle ahead; with ``resend`` every state arrives twice and every
    fifth step an older one arrives once more. Returns the published (topic, stamp, values), the nodes'
    duplicate counts and how often the controller stepped."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["resend", "--ros-args", "-p", "lockstep:=true", "-p", "input_delay_s:=0.02"])
    planning, execution = PlanningNode(context=ctx), ExecutionNode(context=ctx)
    out = []

    def on_plan(msg: DesiredState) -> None:
        out.append(("plan", msg.header.stamp.nanosec, (msg.position, msg.speed, msg.acceleration)))
        execution.on_desired(msg)
    planning.pub.publish = on_plan
    execution.pub.publish = lambda m: out.append(
        ("command", m.header.stamp.nanosec, (m.engine_torque, m.gear, m.brake_force, m.axle_torque_demand)))
    planning.pub_diag.publish = execution.pub_diag.publish = lambda m: None
    steps = []
    level_step = execution.level.step

    def counted(*a, **kw):
        steps.append(a[0])
        return level_step(*a, **kw)
    execution.level.step = counted
    try:
        s, v, gap = 0.0, 20.0, 30.0
        states = []
        for k in range(60):
            t = 0.02 * k
            ahead_v = 20.0 - 2.0 * t
            radar = RadarTrack(header=Header(stamp=_time(t)), range=gap, range_rate=ahead_v - v, valid=True)
            planning.on_radar(radar)
            execution.on_radar(radar)
            state = VehicleState(header=Header(stamp=_time(t)), position=s, speed=v, gear=8)
            states.append(state)
            for st in ([state, state] if resend else [state]) + ([states[-3]] if resend and k % 5 == 4 else []):
                planning.on_state(st)
                execution.on_state(st)
            gap += 0.02 * (ahead_v - v)
            s += 0.02 * v
            v -= 0.02 * 1.0
        dup = {"planning": planning.resent.duplicates, "execution": execution.resent.duplicates}
    finally:
        planning.destroy_node()
        execution.destroy_node()
        rclpy.shutdown(context=ctx)
    return out, dup, len(steps)


def test_a_resent_state_gets_the_same_answer_and_no_second_step():
    once, dup0, steps0 = drive(resend=False)
    twice, dup, steps = drive(resend=True)
    assert dup0 == {"planning": 0, "execution": 0} and steps0 == 60
    # 60 repeats of the newest state and 12 older ones, at each node; the controller still stepped 60 times
    assert dup == {"planning": 72, "execution": 72} and steps == 60
    assert len(twice) == len(once) + 2 * 60          # the repeats are answered again (plan and command)
    first = list(dict.fromkeys(twice))                # each answer once, in order
    assert first == once


def test_a_plan_held_until_execution_matches_is_sent_when_it_does():
    """At start-up planning holds its plan until its subscribers match; then it sends that plan (the state it
    belongs to waits at execution in lockstep), and a resend of that state sends it, not a second step."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["held", "--ros-args", "-p", "min_subscribers:=1", "-p", "input_delay_s:=0.02"])
    planning = PlanningNode(context=ctx)
    sent = []
    publish = planning.pub.publish
    planning.pub.publish = lambda m: (sent.append(m.header.stamp.nanosec), publish(m))
    listener = rclpy.create_node("listener", context=ctx)
    try:
        planning.on_radar(RadarTrack(header=Header(stamp=_time(0.0)), range=30.0, range_rate=0.0, valid=True))
        planning.on_state(VehicleState(header=Header(stamp=_time(0.0)), position=0.0, speed=20.0, gear=8))
        planning._release_held_plan()
        assert sent == [] and planning.hold.held == 1      # nobody hears it yet
        listener.create_subscription(DesiredState, "/planning/desired", lambda m: None, 10)
        planning._release_held_plan()
        assert sent == [0] and planning.hold.released == 1
        steps = planning.planner.own.__len__()
        planning.on_state(VehicleState(header=Header(stamp=_time(0.0)), position=0.0, speed=20.0, gear=8))
        assert sent == [0, 0] and len(planning.planner.own) == steps                  # resent: no second step
    finally:
        listener.destroy_node()
        planning.destroy_node()
        rclpy.shutdown(context=ctx)
