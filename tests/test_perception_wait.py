"""Perception mode in lockstep: a planning step waits until the perception reports it needs are there, so the
plans do not depend on how far perception trails the lockstep chain; a silent perception costs one wait, then
planning goes on without waiting (and says so) until a report comes again."""
from __future__ import annotations

import rclpy
from builtin_interfaces.msg import Time
from ccc_msgs.msg import BasicSafetyMessage, PerceptionReport, RadarTrack, SenderLink, VehicleState
from std_msgs.msg import Header

from ccc_ros.nodes.planning_node import PlanningNode

DT = 0.02
STEPS = 100                      # 2 s of 20 ms steps; perception reports every 0.1 s


def _time(x: float) -> Time:
    return Time(sec=int(x), nanosec=int(round((x - int(x)) * 1e9)))


def _report(t: float, causal: bool) -> PerceptionReport:
    """Sender 7 causal and converged at link length 3 (the slot's), or not causal."""
    return PerceptionReport(header=Header(stamp=_time(t), frame_id="truck"),
                            senders=[SenderLink(temporary_id=7, causal=causal, converged=causal, link_length=3,
                                                concentration=0.9)])


def _planning():
    """A context and a PlanningNode in lockstep perception mode: radar, and a V2V slot of link length 3."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["wait", "--ros-args", "-p", "use_perception:=true", "-p", "input_delay_s:=0.02",
                                  "-p", "perception_delay_s:=0.1", "-p", "perception_wait_s:=0.3",
                                  "-p", "link_source:=[-1, 7]", "-p", "link_alpha:=[0.3, 0.0]",
                                  "-p", "link_beta:=[0.5, 0.5]", "-p", "link_delay_s:=[0.5, 0.3]",
                                  "-p", "link_length:=[1, 3]", "-p", "link_length_sum_m:=[0.0, 13.5]"])
    return ctx, PlanningNode(context=ctx)


def drive(trail: int, silent_after: float = float("inf"), slow: float | None = None):
    """Steps 0 … 1.98 s; sender 7 becomes causal in the report stamped 0.5 s and stops being so at 1.2 s.
    Perception's report of a 0.1 s tick arrives ``trail`` steps after its state (0: at once), or sooner when
    planning waits for it: the chain stands still meanwhile (lockstep) and perception works on. None comes
    after ``silent_after``; the one stamped ``slow`` takes longer than the wait (10 steps more, and the ones
    after it wait behind it).
    A wait with no report on its way runs out (its wall clock is put past the wait). Returns the published
    (stamp, slot source, slot active, position), the wait statistics and the late-input counts."""
    ctx, planning = _planning()
    out = []
    planning.pub.publish = lambda m: out.append(
        (round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, 6), m.links[1].source_id, m.links[1].active,
         m.position))
    planning.pub_diag.publish = lambda m: None
    try:
        on_way: list[tuple[int, PerceptionReport]] = []     # (arrival step, report), in stamp order
        s, v = 0.0, 20.0
        for k in range(STEPS):
            t = round(DT * k, 6)
            while on_way and on_way[0][0] <= k:
                planning.on_perception(on_way.pop(0)[1])
            if k % 5 == 0 and t <= silent_after:
                on_way.append((k + trail if t != slow else k + 10 + trail, _report(t, 0.5 <= t < 1.2)))
            planning.on_radar(RadarTrack(header=Header(stamp=_time(t)), range=30.0, range_rate=0.0, valid=True))
            planning.on_bsm(BasicSafetyMessage(header=Header(stamp=_time(t)), temporary_id=7, generation_time=_time(t),
                                               road_position=s + 60.0, speed=v + 1.0, length=4.5),
                            {"received_timestamp": 0, "source_timestamp": 0})
            planning.on_state(VehicleState(header=Header(stamp=_time(t)), position=s, speed=v, gear=8))
            while planning.wait.stamp is not None:
                nxt = on_way[0][1] if on_way else None
                if nxt is None or (slow is not None and abs(nxt.header.stamp.sec + nxt.header.stamp.nanosec * 1e-9
                                                            - slow) < 1e-6 and on_way[0][0] > k):
                    planning.wait.since -= 1.0          # nothing comes within the wait
                    planning._release_held_plan()
                else:
                    planning.on_perception(on_way.pop(0)[1])
            s += DT * v
        stats = planning._latency_stats()
        return out, stats.get("perception_wait"), stats["late_inputs"]
    finally:
        planning.destroy_node()
        rclpy.shutdown(context=ctx)


def test_the_plans_do_not_depend_on_how_far_perception_trails():
    ahead, wait0, late0 = drive(trail=0)
    behind, wait, late = drive(trail=12)               # each report 0.24 s of sim time after its state
    assert len(ahead) == len(behind) == STEPS
    assert ahead == behind and late0 == late == {"radar": 0, "bsm": 0, "perception": 0}
    # the slot holds sender 7 from the step 0.1 s after the report of 0.5 s to the one after 1.2 s
    filled = [t for t, src, active, _ in ahead if src == 7]
    assert filled[0] == 0.6 and filled[-1] == 1.28
    assert wait0["timeouts"] == wait["timeouts"] == 0
    # trailing by 0.24 s, the first step waits for the report of 0 s, and from 0.2 s on one step of each 0.1 s
    # for the report of 0.1 s before it: 1 + 18 (with none trailing, the first step only)
    assert wait0["steps"] == 1 and wait["steps"] == 19


def test_a_silent_perception_costs_one_wait_and_a_report_later_than_the_wait_is_counted():
    out, wait, late = drive(trail=12, silent_after=0.7)
    assert len(out) == STEPS
    assert wait["timeouts"] == 1                       # then no step waits until a report comes again
    assert late["perception"] == 0                     # no report came after it fell silent
    # the slot keeps the last decision (sender 7 from 0.6 s on) until it is 1 s old (perception_timeout_s):
    # the newest report is stamped 0.7 s, so from 1.72 s on the slot is empty (radar only)
    assert [src for t, src, _, _ in out if t >= 0.6] == [7] * 56 + [0] * (STEPS - 30 - 56)
    exact, _, _ = drive(trail=3)
    slow, slow_wait, slow_late = drive(trail=3, slow=0.5)    # the report that fills the slot: too late
    assert slow_wait["timeouts"] == 1 and slow_late["perception"] == 1
    # no step waits until it arrives (at 0.76 s, with the two after it): the slot is filled then, not at 0.6
    filled = [t for t, src, _, _ in slow if src == 7]
    assert filled[0] == 0.76 and [t for t, src, _, _ in exact if src == 7][0] == 0.6
    assert [x for x in slow if x[0] < 0.6] == [x for x in exact if x[0] < 0.6]


def test_a_newer_state_ends_the_wait_of_the_one_before_it():
    """A restarted planning node waits for its first report, but the sim has gone on (execution answered the
    state without a plan): the next state steps the waiting one, counts one timeout, and is itself stepped
    without waiting, as every step is until a report comes."""
    ctx, planning = _planning()
    stamps = []
    planning.pub.publish = lambda m: stamps.append(round(m.header.stamp.sec + m.header.stamp.nanosec * 1e-9, 6))
    planning.pub_diag.publish = lambda m: None
    try:
        for k in range(3):
            t = 60.0 + DT * k
            planning.on_radar(RadarTrack(header=Header(stamp=_time(t)), range=30.0, range_rate=0.0, valid=True))
            planning.on_state(VehicleState(header=Header(stamp=_time(t)), position=20.0 * t, speed=20.0, gear=8))
        assert stamps == [60.0, 60.02, 60.04]
        assert planning._latency_stats()["perception_wait"]["timeouts"] == 1
        planning.on_perception(_report(60.0, True))     # reports again: the next step waits as before
        planning.on_state(VehicleState(header=Header(stamp=_time(60.2)), position=1204.0, speed=20.0, gear=8))
        assert planning.wait.stamp is not None and stamps[-1] == 60.04
    finally:
        planning.destroy_node()
        rclpy.shutdown(context=ctx)
