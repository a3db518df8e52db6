"""The lockstep protocol (ccc_ros.lockstep) on float stamps and a hand-driven clock: no rclpy, no sleeping."""
from __future__ import annotations

import math

import pytest

from ccc_ros.execution.safety_guard import SafetyGuard
from ccc_ros.lockstep import (GUARD_RADAR_FRESH_S, NEW, OLDER, REPEAT, WAITING, DeadlineAccount, GuardGate,
                              PerceptionWait, PlanHold, PlanWait, RadarDelayQueue, ResentStateFilter)

DT = 0.02


class FakeClock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def test_a_resent_state_is_a_repeat_an_older_one_gets_nothing_and_the_waiting_one_waits():
    f = ResentStateFilter()
    assert f.classify(0.0) == NEW                   # nothing answered yet
    f.answer(0.0)
    assert f.classify(0.0) == REPEAT                # the sim resent it: same answer again
    f.answer(0.02)
    assert f.classify(0.0) == OLDER                 # an older state: never a step backwards
    assert f.classify(0.04, waiting=0.04) == WAITING    # the state that waits, resent
    assert f.classify(0.04, waiting=0.06) == WAITING    # older than the waiting one
    assert f.classify(0.06, waiting=0.04) == NEW    # newer than the waiting one: it ends that wait
    assert f.duplicates == 4


def test_perception_wait_ends_on_the_report_or_after_its_limit_then_stays_silent_until_a_report():
    clock = FakeClock()
    w = PerceptionWait(0.3, 4.0, clock)
    assert w.should_wait(complete=False) and not w.should_wait(complete=True)
    w.start(0.0, "s0")
    clock.now += 3.9
    assert not w.expired(any_report=False)          # the first wait is the long one: perception may be starting
    assert w.expired(any_report=True)               # once reports came, 0.3 s is the limit
    clock.now += 0.2
    assert w.expired(any_report=False)
    assert w.end(timed_out=True) == ("s0", pytest.approx(4.1))
    assert w.stamp is None and not w.expired(any_report=True)
    # perception fell silent: no state waits (a dead perception node costs one wait, not one per step)
    assert not w.should_wait(complete=False)
    w.report_arrived()
    assert w.should_wait(complete=False)
    w.start(0.1, "s5")
    clock.now += 0.05
    assert w.end(timed_out=False) == ("s5", pytest.approx(0.05))     # its report came
    assert w.should_wait(complete=False)
    assert w.stats.as_dict() == {"steps": 2, "timeouts": 1, "max_ms": pytest.approx(4100.0),
                                 "total_s": pytest.approx(4.15)}
    assert not PerceptionWait(0.0, 4.0, clock).should_wait(complete=False)     # 0: never waits
    with pytest.raises(ValueError, match="perception_wait_s: -1"):
        PerceptionWait(-1.0, 4.0)


def test_a_plan_held_until_the_gate_opens_is_released_once_and_a_resend_sends_it_again():
    h = PlanHold()
    assert h.release(ready=True) is None            # no plan yet
    assert h.new("p0", ready=False) is None and h.held == 1
    assert h.release(ready=False) is None
    assert h.release(ready=True) == "p0" and h.released == 1
    assert h.release(ready=True) is None            # sent once
    assert h.resend(ready=True) == "p0"             # its state resent: the same plan
    assert h.new("p1", ready=True) == "p1" and h.held == 1


def test_execution_answers_a_state_when_its_plan_comes_not_with_a_plan_for_an_older_state():
    clock = FakeClock()
    w = PlanWait(lockstep=True, wait_s=0.5, first_wait_s=5.0, clock=clock)
    assert not w.state_arrived(0.02, "s1")          # no plan of 0.02 yet: wait
    assert not w.plan_arrived(0.0)                  # a plan for the older state does not answer it
    assert not w.due(ready=True)
    assert w.plan_arrived(0.02)                     # its plan: answer now
    assert w.take(ready=True) == ("s1", 100.0) and w.unmatched == 0
    assert w.state_arrived(0.04, "s2") is False
    clock.now += 0.51                               # planning slower than the wait: the newest plan is used
    assert w.due(ready=True)
    assert w.take(ready=True)[0] == "s2" and w.unmatched == 1
    # planning silent longer than the wait: the next state is answered at once (the fallback)
    assert w.state_arrived(0.06, "s3") and w.take(ready=True)[0] == "s3" and w.unmatched == 2


def test_a_sim_that_stood_still_does_not_make_planning_silent():
    """The sim held for 3 s between two states (SIGSTOP, a starved process): planning answered every state it
    was given, so the next state waits for its own plan; only a state that went unplanned starts the fallback."""
    clock = FakeClock()
    w = PlanWait(lockstep=True, wait_s=0.5, first_wait_s=5.0, clock=clock)
    w.state_arrived(0.02, "s1")
    assert w.plan_arrived(0.02) and w.take(ready=True)[0] == "s1"
    clock.now += 3.0                                # no state for 3 s of wall time
    assert not w.state_arrived(0.04, "s2")          # waits for the plan of 0.04
    assert w.plan_arrived(0.04) and w.take(ready=True)[0] == "s2" and w.unmatched == 0
    w.state_arrived(0.06, "s3")
    clock.now += 0.51                               # now planning left a state unanswered
    assert w.due(ready=True) and w.take(ready=True)[0] == "s3" and w.unmatched == 1
    assert w.state_arrived(0.08, "s4")              # silent: at once
    w.take(ready=True)
    w.plan_arrived(0.06)                            # a plan again (late): the next state waits once more
    assert not w.state_arrived(0.10, "s5")


def test_before_the_first_plan_execution_waits_longer_and_a_closed_gate_keeps_the_state_pending():
    clock = FakeClock()
    w = PlanWait(lockstep=True, wait_s=0.5, first_wait_s=5.0, clock=clock)
    w.state_arrived(0.0, "s0")
    clock.now += 4.9
    assert not w.due(ready=True)                    # a starting planner holds its first plan ~1 s
    assert w.plan_arrived(0.0)
    assert w.take(ready=True)[0] == "s0" and w.unmatched == 0
    w.state_arrived(0.02, "s1")
    assert w.plan_arrived(0.02)
    assert w.take(ready=False) is None and w.held   # the sim or the recorder do not hear us yet
    assert w.due(ready=False) is False              # pending, within the wait
    assert w.due(ready=True)                        # the gate opened: the held state is answered
    assert w.take(ready=True)[0] == "s1" and w.unmatched == 0
    outside = PlanWait(lockstep=False, wait_s=0.5, first_wait_s=5.0, clock=clock)
    assert outside.state_arrived(0.0, "s0")         # realtime: every state at once
    assert outside.take(ready=True)[0] == "s0" and outside.unmatched == 0


def test_radar_is_released_one_input_delay_after_its_stamp_in_stamp_order_and_a_late_sample_counts():
    q = RadarDelayQueue(DT)
    q.push(0.02, "b")
    q.push(0.0, "a")                                # delivered out of order
    assert q.release(0.02) == ["a"]
    q.push(0.04, "c")
    assert q.release(0.04) == ["b"]
    assert 0.06 - DT < 0.04 and q.release(0.06) == ["c"]     # due one delay later despite the float rounding
    q.push(0.03, "late")                            # stamped before the cut of the step at 0.06
    assert q.late == 1
    assert q.release(0.08) == ["late"]
    with pytest.raises(ValueError, match="input_delay_s"):
        RadarDelayQueue(-0.02)


def test_the_guard_acts_only_on_a_recent_valid_radar_view():
    gate = GuardGate(SafetyGuard())
    assert gate.decide(0.0, 20.0) is None and gate.accel_limit(0.0, 20.0) == math.inf    # no radar yet
    # 10 m ahead, closing at 8 m/s: d = 7 m, ttc 0.9 s, the guard brakes at a_close = -64 / 14 = -4.57 m/s^2
    gate.observe(1.0, 10.0, -8.0, True, 0.0)
    assert gate.accel_limit(1.0, 20.0) == pytest.approx(-64 / 14)
    assert gate.accel_limit(1.0 + GUARD_RADAR_FRESH_S - 0.01, 20.0) == pytest.approx(-64 / 14)
    assert gate.decide(1.0 + GUARD_RADAR_FRESH_S, 20.0) is None       # too old to act on
    gate.observe(1.05, math.nan, math.nan, False, 0.0)                # target lost
    assert gate.decide(1.05, 20.0) is None
    off = GuardGate(SafetyGuard(), enabled=False)
    off.observe(1.0, 10.0, -8.0, True, 0.0)
    assert off.decide(1.0, 20.0) is None


def test_deadlines_count_dropped_states_pauses_old_plans_and_late_answers():
    acc = DeadlineAccount(step_s=DT, pause_log_s=0.25)
    assert acc.state_read(0.0, 10.0) is None
    assert acc.state_read(0.02, 10.02) is None
    # a 1 s stall: the reader kept only the newest state, 0.10 s on; four went by unanswered
    assert acc.state_read(0.12, 11.02) == {"t": 0.12, "wall_gap_s": pytest.approx(1.0), "dropped_states": 4}
    acc.command(0.12, 0.12, 1e-4, since=11.02, now=11.025)      # own plan, answered within the step
    acc.command(0.14, 0.10, 1e-4, since=11.04, now=11.10)       # a plan two steps old, answered 60 ms late
    out = acc.stats()
    d = out["deadlines"]
    assert d["dropped_states"] == 4 and d["n_pauses"] == 1
    assert d["commands_from_old_plan"] == 1 and d["answered_late"] == 1
    assert d["plan_age_ms"]["max"] == pytest.approx(40.0)
    assert out["timing"]["period_stamp_ms"]["n"] == 1 and out["timing"]["sim_time_s"] == pytest.approx(0.02)
