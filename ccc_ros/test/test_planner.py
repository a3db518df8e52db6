"""The truck's planner: (2.12) evaluated at t - xi on time-stamped data, integrated into x_d (2.2)."""
import math

import pytest

from ccc_ros.models.range_policy import RangePolicy
from ccc_ros.planning.history import SampleHistory
from ccc_ros.planning.planner import NO_SOURCE, RADAR, CCCPlanner, PlannerLink

RP = RangePolicy(30.0, 5.0, 35.0)


def test_history_interpolates_and_reports_excess():
    h = SampleHistory(horizon=5.0)
    h.add(0.0, 0.0, 10.0)
    h.add(0.2, 2.0, 12.0)
    h.add(0.1, 1.0, 11.0)       # out of order: inserted in place
    assert h.at(0.05).values == pytest.approx((0.5, 10.5))
    late = h.at(0.5)
    assert late.values == (2.0, 12.0) and late.excess == pytest.approx(0.3)
    for k in range(100):
        h.add(0.3 + 0.1 * k, 0.0, 0.0)
    assert h.oldest >= h.newest - 5.0 - 0.1


def test_equilibrium_input_gives_zero_acceleration_and_constant_speed():
    links = [PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0), PlannerLink(1, 0.2, 0.2, 0.2, 3, 13.0)]
    p = CCCPlanner(links, RP)
    v = 15.0   # V(20) = 15
    for k in range(200):
        t = 0.02 * k
        s = v * t
        p.add_state(t, s, v)
        if k % 5 == 0:
            p.add_radar(t, 20.0, 0.0, True)
        if k % 5 == 0:
            # vehicle j three ahead: s_j = s + 3 * 20 + sum of lengths 13
            p.add_bsm(1, t, s + 60.0 + 13.0, v)
        out = p.step(t)
    assert out.acceleration == pytest.approx(0.0, abs=1e-9)
    assert out.speed == pytest.approx(v) and out.position == pytest.approx(v * 0.02 * 199)
    assert out.desired_gap == pytest.approx(20.0)
    assert all(st.active and st.delay_excess == 0.0 for st in out.links)


def test_link_is_evaluated_at_t_minus_xi():
    """A speed step of the sender at t = 1 s (10 -> 11 m/s) reaches the law exactly xi = 0.4 s later."""
    link = PlannerLink(7, 0.0, 1.0, 0.4, 2, 0.0)
    p = CCCPlanner([PlannerLink(RADAR, 0.0, 0.0, 0.0, 1, 0.0), link], RP)
    accels = {}
    for k in range(0, 150):
        t = round(0.01 * k, 10)
        p.add_state(t, 10.0 * t, 10.0)
        p.add_radar(t, 30.0, 0.0, True)
        p.add_bsm(7, t, 100.0 + 10 * t, 10.0 if t < 1.0 else 11.0)
        accels[t] = p.step(t).acceleration
    # beta (v_j(t - xi) - v_d(t - xi)): v_d stays 10 until the step is felt
    assert accels[1.39] == pytest.approx(0.0, abs=1e-9)
    assert accels[1.41] == pytest.approx(1.0, abs=0.05)


def test_missing_data_drops_the_link_and_late_data_reports_excess():
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0), PlannerLink(1, 0.2, 0.2, 0.2, 3, 13.0)], RP)
    p.add_state(0.0, 0.0, 15.0)
    p.add_radar(0.0, 20.0, 0.0, True)
    out = p.step(0.0)
    assert [st.active for st in out.links] == [True, False]
    p.add_bsm(1, 0.6, 73.0 + 9.0, 15.0)
    for t in (0.5, 1.0):
        p.add_state(t, 15.0 * t, 15.0)
        p.add_radar(t, 20.0, 0.0, True)
    out = p.step(1.0)
    # age 0.4 s <= delay 0.2 + timeout 0.3: used, with the freshest sample standing in for t - 0.2 = 0.8
    assert out.links[1].active and out.links[1].delay_excess == pytest.approx(0.8 - 0.6)


def test_impossible_link_parameters_are_rejected():
    with pytest.raises(ValueError, match="delay"):
        PlannerLink(RADAR, 0.3, 0.5, -0.1, 1, 0.0)
    with pytest.raises(ValueError, match="alpha"):
        PlannerLink(RADAR, math.nan, 0.5, 0.1, 1, 0.0)
    with pytest.raises(ValueError, match="links"):
        CCCPlanner([], RP)


def test_input_delay_holds_back_data_until_a_later_step():
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0)], RP, input_delay=0.02)
    p.add_state(0.0, 0.0, 15.0)
    p.add_radar(0.0, 20.0, 0.0, True)
    assert not p.step(0.0).links[0].active          # stamped 0.0 > 0.0 - 0.02: not yet
    p.add_state(0.02, 0.3, 15.0)
    p.add_radar(0.02, 20.0, 0.0, True)
    out = p.step(0.02)
    assert out.links[0].active and out.links[0].data_age == pytest.approx(0.02)


def test_inputs_that_arrive_after_their_step_are_counted_late():
    """Lockstep exactness: a sample stamped at or before a step's cut that arrives after that step was used
    by a later step than in an exact run (counted per kind); one stamped after the cut is on time."""
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0), PlannerLink(2, 0.0, 0.5, 0.3, 2, 0.0)], RP,
                   input_delay=0.02)
    for k in range(3):
        t = 0.02 * k
        p.add_state(t, 15.0 * t, 15.0)
        p.add_radar(t, 20.0, 0.0, True)              # on time: stamped t, used from t + 0.02
        p.step(t)
    assert p.late_inputs == {"radar": 0, "bsm": 0}
    p.add_radar(0.02, 20.0, 0.0, True)               # step 0.04 used data up to 0.02: this one is late
    p.add_bsm(2, 0.0, 60.0, 15.0, received=0.01)
    p.add_bsm(2, 0.03, 60.5, 15.0, received=0.03)    # after the cut of 0.02: on time for step 0.06
    assert p.late_inputs == {"radar": 1, "bsm": 1}


def test_perception_assignments_apply_by_stamp_not_by_arrival():
    """Perception mode in lockstep: a report stamped t_r fills its slot at the first step at or after
    t_r + delay, whether it arrived long before that step or just before it; one that arrives after that step
    is applied at the next step and counted late unless it repeats the report before it; reports apply in
    stamp order, the newest last."""
    def planner():
        return CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0), PlannerLink(NO_SOURCE, 0.0, 0.5, 0.3, 3, 0.0)],
                          RP, input_delay=0.02)

    def run(p, reports_at):
        """Steps 0, 0.02, ... 0.3 s; reports_at {step index: [(stamp, source)]} arrive just before that step."""
        sources = []
        for k in range(16):
            t = round(0.02 * k, 10)
            for stamp, source in reports_at.get(k, []):
                p.hold_assignment(stamp, {1: (source, 9.0)}, delay=0.1)
            p.add_state(t, 15.0 * t, 15.0)
            p.step(t)
            sources.append(p.links[1].source)
        return sources

    early, just_in_time = planner(), planner()
    a = run(early, {1: [(0.0, 7)], 2: [(0.1, NO_SOURCE)]})        # both long before their steps
    b = run(just_in_time, {5: [(0.0, 7)], 10: [(0.1, NO_SOURCE)]})  # each just before step 0.1 / 0.2
    assert a == b == [NO_SOURCE] * 5 + [7] * 5 + [NO_SOURCE] * 6
    assert early.late_inputs["perception"] == just_in_time.late_inputs["perception"] == 0
    assert [(ts, src) for ts, _, src in early.assignment_events] == [(0.0, 7), (0.1, NO_SOURCE)]
    late = planner()
    c = run(late, {7: [(0.0, 7)]})                                 # due at step 0.1 (index 5), arrives at 0.14
    assert c == [NO_SOURCE] * 7 + [7] * 9 and late.late_inputs["perception"] == 1
    ordered = planner()
    d = run(ordered, {1: [(0.04, 5), (0.0, 7)]})                   # out of order: 7 at 0.1, then 5 at 0.14
    assert d[5:7] == [7, 7] and d[7] == 5
    repeat = planner()                                             # perception re-sends its decision at 10 Hz:
    e = run(repeat, {1: [(0.0, 7)], 12: [(0.1, 7)]})               # a late repeat changed no step, it is no
    assert e == [NO_SOURCE] * 5 + [7] * 11                         # reason to call the run inexact
    assert repeat.late_inputs["perception"] == 0 and repeat.late_reports_without_effect == 1
    first = planner()                                              # a late first report that empties the
    assert run(first, {8: [(0.0, NO_SOURCE)]}) == [NO_SOURCE] * 16  # empty slot: no effect either
    assert first.late_inputs["perception"] == 0 and first.late_reports_without_effect == 1
    with pytest.raises(ValueError, match="delay: -0.1 must be >= 0 s"):
        ordered.hold_assignment(0.0, {1: (7, 9.0)}, delay=-0.1)


def test_the_lockstep_wait_knows_when_every_report_a_step_needs_has_arrived():
    """Reports every 0.1 s, applied 0.1 s after their stamp: the step at 0.3 s needs the report stamped 0.2 s
    (and none later); until it is there the step must wait, once it is there (or any newer one) it need not."""
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0), PlannerLink(NO_SOURCE, 0.0, 0.5, 0.3, 3, 0.0)],
                   RP, input_delay=0.02)
    assert not p.reports_complete(0.0, 0.1, 0.1)                 # nothing heard yet
    p.hold_assignment(0.1, {1: (7, 9.0)}, delay=0.1)
    assert p.reports_complete(0.2, 0.1, 0.1) and p.reports_complete(0.28, 0.1, 0.1)
    assert not p.reports_complete(0.3, 0.1, 0.1)                 # the report stamped 0.2 applies at 0.3
    p.hold_assignment(0.2, {1: (7, 9.0)}, delay=0.1)
    assert p.reports_complete(0.3, 0.1, 0.1) and not p.reports_complete(0.4, 0.1, 0.1)
    # stamps on the sim's 20 ms grid carry rounding: 0.1 * 3 is 0.30000000000000004
    p.hold_assignment(0.1 * 3, {1: (7, 9.0)}, delay=0.1)
    assert p.reports_complete(0.4, 0.1, 0.1) and not p.reports_complete(0.5, 0.1, 0.1)
    with pytest.raises(ValueError, match="period: 0.0 must be > 0 s"):
        p.reports_complete(0.5, 0.1, 0.0)


def test_stale_link_drops_within_the_timeout_and_rejoins_after_the_hysteresis():
    """BSMs of vehicle 1 stop at t = 2 s and resume at t = 4 s (radar all along)."""
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0), PlannerLink(1, 0.2, 0.2, 0.2, 3, 13.0)], RP)
    used = {}
    for k in range(400):
        t = round(0.02 * k, 10)
        p.add_state(t, 15.0 * t, 15.0)
        p.add_radar(t, 20.0, 0.0, True)
        if k % 5 == 0 and not 2.0 <= t < 4.0:
            p.add_bsm(1, t, 15.0 * t + 73.0, 15.0)
        used[t] = p.step(t).links[1].active
    events = p.supervisor.take_events()
    assert [(e.source, e.active) for e in events] == [(1, False), (1, True)]
    drop, rejoin = events[0].time, events[1].time
    # newest BSM generated at 1.9 s: dropped once older than delay + timeout = 0.5 s, i.e. within 0.3 s of
    # the 3rd missing BSM; back 1.0 s after the first fresh one at 4.0 s
    assert 2.4 < drop <= 2.42 and used[2.38] and not used[2.44]
    assert rejoin == pytest.approx(5.0, abs=0.021) and not used[4.9] and used[5.02]


def test_radar_loss_makes_the_law_decelerate_gently():
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0)], RP, radar_lost_decel=1.5)
    for k in range(100):
        t = round(0.02 * k, 10)
        p.add_state(t, 15.0 * t, 15.0)
        if t < 0.5:
            p.add_radar(t, 20.0, 0.0, True)
        out = p.step(t)
    assert out.acceleration == pytest.approx(-1.5) and not out.links[0].active


def test_desired_acceleration_is_bounded_and_reanchored_when_the_truck_cannot_follow():
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.0, 1, 0.0)], RP, accel_limits=(-6.0, 1.5), reanchor_m=3.0)
    for k in range(500):
        t = round(0.02 * k, 10)
        p.add_state(t, 5.0 * t, 5.0)               # the truck stays at 5 m/s whatever the plan says
        p.add_radar(t, 200.0, 10.0, True)           # a free road ahead: the law wants v_max
        out = p.step(t)
        assert out.acceleration <= 1.5
    assert p.reanchors >= 1 and abs(out.position - 5.0 * 0.02 * 499) <= 3.0 + 1e-9


def test_radar_without_a_target_means_an_open_road_not_a_sensor_failure():
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0)], RP)
    for k in range(100):
        t = round(0.02 * k, 10)
        p.add_state(t, 10.0 * t, 10.0)
        p.add_radar(t, float("nan"), float("nan"), False)
        out = p.step(t)
    # alpha (v_max - v): accelerate towards v_max (bounded by the truck's 1.5 m/s^2), not brake
    assert out.acceleration == pytest.approx(min(0.3 * (30.0 - out.speed), 1.5), abs=1e-6)
    assert out.links[0].active


def test_a_perception_that_falls_silent_leaves_no_decision_in_use_after_the_timeout():
    """Reports every 0.1 s fill the slot with sender 7 until 1.0 s, then stop (perception died): 1 s after the
    newest the slot is emptied (radar only); a late copy of an old report does not refill it; the first
    report of a restarted perception fills it again."""
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0), PlannerLink(NO_SOURCE, 0.0, 0.5, 0.3, 3, 0.0)],
                   RP, input_delay=0.02, perception_timeout=1.0)
    sources = {}
    for k in range(200):
        t = round(0.02 * k, 10)
        if k % 5 == 0 and (t <= 1.0 or t >= 3.0):
            p.hold_assignment(t, {1: (7, 9.0)}, delay=0.1)
        if k == 120:                                   # 2.4 s: a report of 0.9 s, delivered very late
            p.hold_assignment(0.9, {1: (7, 9.0)}, delay=0.1)
        p.add_state(t, 15.0 * t, 15.0)
        p.step(t)
        sources[t] = p.links[1].source
    assert sources[0.1] == 7 and sources[2.0] == 7             # the newest report (1.0 s) is 1.0 s old
    assert sources[2.02] == NO_SOURCE and sources[2.4] == NO_SOURCE and sources[3.08] == NO_SOURCE
    assert sources[3.1] == 7 and p.perception_timeouts == 1
    assert [(round(ts, 2), src) for ts, _, src in p.assignment_events] == [(0.0, 7), (2.02, NO_SOURCE), (3.0, 7)]
    with pytest.raises(ValueError, match="perception_timeout: 0.0 must be > 0 s"):
        CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0)], RP, perception_timeout=0.0)


def test_after_a_pause_the_plan_resumes_from_the_truck_without_a_step():
    """Planning silent for 1 s while execution's fallback braked the truck at 2 m/s^2 from 20 m/s: the next
    step puts x_d on the measured state and starts u_d at the truck's -2 m/s^2, moving to the law's value at
    4 m/s^3; before, x_d had run on alone at 20 m/s (1 m ahead, 2 m/s faster) for the ASMC to chase."""
    p = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0)], RP)
    v, s = 20.0, 0.0
    rng = 25.0       # V(25) = 22.5 > 20: the law asks to accelerate
    for k in range(100):
        t = 0.02 * k
        p.add_state(t, v * t, v, 0.0)
        p.add_radar(t, rng, 0.0, True)
        p.step(t)
    t_stop = 0.02 * 99
    # 1 s without a planning step; the truck brakes at 2 m/s^2 (radar still arrives)
    s0 = v * t_stop
    for k in range(1, 51):
        t = t_stop + 0.02 * k
        p.add_radar(t, rng + 0.5 * 2.0 * (0.02 * k) ** 2, 2.0 * 0.02 * k, True)
    t = t_stop + 1.0
    s_now, v_now = s0 + v * 1.0 - 0.5 * 2.0 * 1.0, v - 2.0
    p.add_state(t, s_now, v_now, -2.0)
    first = p.step(t)
    assert p.resumes == 1
    assert (first.position, first.speed) == (pytest.approx(s_now), pytest.approx(v_now))
    assert first.acceleration == pytest.approx(-2.0)
    u = [first.acceleration]
    for k in range(1, 60):
        tk = t + 0.02 * k
        p.add_state(tk, s_now + v_now * 0.02 * k, v_now, 0.0)
        p.add_radar(tk, rng + 1.0, 0.0, True)
        u.append(p.step(tk).acceleration)
    du = [b - a for a, b in zip(u, u[1:])]
    assert max(abs(x) for x in du) <= 4.0 * 0.02 + 1e-9      # the jerk limit, no step
    assert u[-1] > 0.0                                       # and then the law's own (accelerating) value
