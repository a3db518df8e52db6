"""The execution level's step function: controller + shift map + split, the stale fallback and the guard."""
import math

import numpy as np
import pytest

from ccc_ros.execution.benchmark import feedforward_torque
from ccc_ros.execution.asmc import TUNED_GAINS, sliding_variable
from ccc_ros.execution.level import Actuator, Desired, ExecutionLevel, desired_at, handback_offset
from ccc_ros.models.range_policy import RangePolicy
from ccc_ros.models.truck import TruckParams, TruckPlant, allocate_axle_torque, axle_torque_range
from ccc_ros.planning.planner import RADAR, CCCPlanner, PlannerLink

P = TruckParams()


def drive(level, t_end, desired_fn, v0=20.0, dt=0.02, limit_fn=lambda t, s, v: math.inf):
    plant = TruckPlant(P, gear=level.shift.initial_gear(v0))
    s, v, t = 0.0, v0, 0.0
    log = []
    while t < t_end:
        cmd = level.step(t, s, v, 0.0, desired_fn(t, s, v), accel_limit=limit_fn(t, s, v))
        a = plant.acceleration(t, v, cmd.engine_torque, cmd.gear, cmd.brake_force, 0.0, 0.0)
        log.append((t, s, v, a, cmd))
        v = max(0.0, v + a * dt)
        s += v * dt
        t = round(t + dt, 10)
    return log


def test_fallback_decelerates_at_the_bounded_rate_despite_the_wrong_mass():
    level = ExecutionLevel("asmc", fallback_decel=2.0)
    log = drive(level, 20.0, lambda t, s, v: Desired(t, 20.0 * t, 20.0, 0.0, 0.0) if t < 0.1 else None)
    fb = [(t, a) for t, s, v, a, c in log if c.fallback and 2.0 < t < 8.0]
    acc = np.array([a for _, a in fb])
    # the floor holds the command at what -2 m/s^2 needs (the truck's own model), so no overshoot at all
    assert acc.size and abs(acc.mean() + 2.0) < 0.15 and acc.min() > -2.0 - 1e-6
    assert log[-1][2] == 0.0 and log[-1][4].brake_force > 0      # stopped and held


def test_guard_limit_caps_the_command_and_freezes_adaptation():
    level = ExecutionLevel("asmc")
    theta0 = level.theta_hat.copy()
    log = drive(level, 5.0, lambda t, s, v: Desired(t, 20.0 * t + 5.0 * t * t, 20.0 + 10 * t, 10.0, 0.0),
                limit_fn=lambda t, s, v: -1.0)
    acc = np.array([a for t, s, v, a, c in log if t > 1.0])
    assert acc.max() < -0.5                       # the controller wanted +10 m/s^2, the guard holds it braking
    assert all(c.controller == "guard" for t, s, v, a, c in log[5:])
    # the estimate is not wound up by a tracking error the guard causes on purpose
    assert np.allclose(level.theta_hat[0], theta0[0], rtol=0.05)


def test_bad_settings_and_state_are_rejected():
    with pytest.raises(ValueError, match="controller"):
        ExecutionLevel("pid")
    with pytest.raises(ValueError, match="fallback_decel"):
        ExecutionLevel(fallback_decel=20.0)
    with pytest.raises(ValueError, match="state v"):
        ExecutionLevel().step(0.0, 0.0, float("nan"), 0.0, None)


def test_a_plan_is_carried_to_the_state_time_at_its_own_acceleration():
    d = Desired(10.0, 100.0, 20.0, -1.0, -1.0)
    at = desired_at(d, 10.3)
    assert at.time == 10.3 and at.speed == pytest.approx(19.7) and at.position == pytest.approx(100 + 6 - 0.045)
    assert desired_at(d, 9.0) is d                              # never carried backwards
    stop = desired_at(Desired(0.0, 0.0, 2.0, -4.0, -4.0), 3.0)  # stops after 0.5 s, 0.5 m on, and stays
    assert (stop.position, stop.speed, stop.acceleration) == (pytest.approx(0.5), 0.0, 0.0)


def cruise_with_late_plans(age_steps: int, t_end: float = 10.0, v0: float = 25.0):
    """A truck at 25 m/s given, at every step, the cruise plan of ``age_steps`` steps before (a planner that
    answers late, as in real time); the plan itself is exact."""
    level = ExecutionLevel("asmc")
    return drive(level, t_end, lambda t, s, v: Desired(max(0.0, round(t - 0.02 * age_steps, 10)),
                                                       v0 * max(0.0, t - 0.02 * age_steps), v0, 0.0, 0.0), v0=v0)


def test_a_plan_one_step_old_tracks_as_well_as_a_current_one():
    # the plan of one step before is 0.5 m behind the truck at 25 m/s; used as if current, lambda2 = 1e5
    # turns that into the full service brake
    now, late = cruise_with_late_plans(0), cruise_with_late_plans(1)
    err = lambda log: max(abs(s - 25.0 * t) for t, s, v, a, c in log if t > 2.0)
    assert err(late) < 0.05 and err(late) < 2 * err(now) + 0.01
    assert max(c.brake_force for *_, c in late) == 0.0


def test_a_frozen_plan_never_brakes_harder_than_the_fallback():
    # planning stalls at 2 s: its last plan (cruise at 25 m/s) ages to stale_after, then the fallback ramps in
    level = ExecutionLevel("asmc", stale_after=0.3, fallback_decel=2.0)
    log = drive(level, 8.0, lambda t, s, v: Desired(min(t, 2.0), 25.0 * min(t, 2.0), 25.0, 0.0, 0.0), v0=25.0)
    after = [(t, a, c) for t, s, v, a, c in log if t >= 2.0]
    assert min(a for _, a, _ in after) > -2.0 - 1e-6
    # the brake force is at most what -2 m/s^2 needs at that speed (the truck's own model, no headwind)
    for t, s, v, a, c in log:
        if t >= 2.0:
            need = -min(0.0, feedforward_torque(P.theta(), -2.0, v, 0.0, 0.0)) / P.wheel_radius
            assert c.brake_force <= need + 1.0
    assert not any(c.fallback for t, a, c in after if t < 2.3 - 1e-9)
    assert all(c.fallback for t, a, c in after if t > 2.32)
    # ramped in at 4 m/s^3, not a step: 0.1 s after the onset its plan asks -0.4 m/s^2 (the ASMC, with its
    # estimate of the mass twice the truth at the start, gives up to twice that)
    assert min(a for t, a, _ in after if t <= 2.3 + 0.1 + 1e-9) > -0.4 * 2 - 0.1


def test_before_the_first_plan_the_truck_holds_its_own_command():
    level = ExecutionLevel("asmc", stale_after=0.3)
    gear = level.shift.initial_gear(25.0)
    axle = feedforward_torque(P.theta(), 0.0, 25.0, 0.0, 0.0)
    te, fb = allocate_axle_torque(P, axle, gear, 25.0)
    held = Actuator(te, gear, fb)
    theta0 = level.theta_hat.copy()
    for k in range(15):               # 0.28 s without a plan
        cmd = level.step(0.02 * k, 25.0 * 0.02 * k, 25.0, 0.0, None, held=held)
        assert (cmd.controller, cmd.engine_torque, cmd.brake_force, cmd.gear) == ("hold", pytest.approx(te), 0.0, gear)
    assert np.array_equal(level.theta_hat, theta0)           # nothing adapted on a plan that does not exist
    cmd = level.step(0.32, 8.0, 25.0, 0.0, None, held=held)  # still none after stale_after: the fallback
    assert cmd.fallback and cmd.controller == "fallback"


def planning_stall(t_stall: float, t_resume: float, t_end: float, v0: float = 22.0, dt: float = 0.02):
    """The truck behind a vehicle at a steady 22 m/s, at the range policy's gap (24.6 m), with its planner
    (:class:`CCCPlanner` on radar, as the cruise's truck in perception mode before any V2V slot is filled) and
    execution level; the planner gets no state from ``t_stall`` to ``t_resume`` (SIGSTOP), then the newest one.
    [(t, s, v, a, command)] and the planner."""
    planner = CCCPlanner([PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0)], RangePolicy(30.0, 5.0, 35.0), input_delay=dt)
    level = ExecutionLevel("asmc", stale_after=0.3, fallback_decel=2.0)
    plant = TruckPlant(P, gear=level.shift.initial_gear(v0))
    s, v, a, k, plan, log = 0.0, v0, 0.0, 0, None, []
    while k * dt < t_end - 1e-9:
        t = round(k * dt, 10)
        if k % 2 == 0:                                       # the radar at 25 Hz
            planner.add_radar(t, 24.6 + v0 * t - s, v0 - v, True)
        planner.add_state(t, s, v, a)
        if not t_stall - 1e-9 <= t < t_resume - 1e-9:
            st = planner.step(t)
            plan = Desired(t, st.position, st.speed, st.acceleration, st.accel_law_actual)
        cmd = level.step(t, s, v, 0.0, plan)
        a = plant.acceleration(t, v, cmd.engine_torque, cmd.gear, cmd.brake_force, 0.0, 0.0)
        log.append((t, s, v, a, cmd))
        v = max(0.0, v + a * dt)
        s += v * dt
        k += 1
    return log, planner


@pytest.mark.parametrize("t_resume", [3.54, 3.86, 5.0])
def test_back_from_the_fallback_the_truck_brakes_no_harder_than_the_plan(t_resume):
    # planning stalls at 3 s, before the ASMC's estimate has adapted (theta_hat_1 still up to twice the truth),
    # and resumes from the truck's own state and deceleration (the fallback's, up to -2 m/s^2): S (4.15) is 0
    # on that plan, and the feedforward alone would brake up to twice as hard as the plan asks
    log, planner = planning_stall(3.0, t_resume, t_resume + 3.0)
    assert planner.resumes == 1
    back = [(t, s, v, a, c) for t, s, v, a, c in log if t >= t_resume - 1e-9]
    assert back[0][4].controller == "asmc" and any(c.fallback for *_, c in log)
    assert min(a for _, _, _, a, _ in back) > -2.0 - 0.05
    for t, s, v, a, c in back:
        need = -min(0.0, feedforward_torque(P.theta(), -2.0, v, 0.0, 0.0)) / P.wheel_radius
        assert c.brake_force <= need + 1.0, (t, c.brake_force, need)
    # and the truck tracks the plan again once the handback's offset has faded out (within 0.1 m and 0.1 m/s,
    # as without the handback: closing the gap the fallback opened, the plan asks up to what the engine gives)
    t, s, v, a, c = back[-1]
    d = planner.desired.at(t).values
    assert abs(s - d[0]) < 0.1 and abs(v - d[1]) < 0.1


def test_the_handback_offset_keeps_the_sliding_variable_of_the_fallback():
    # the truck 0.04 m behind and 0.05 m/s slower than the fallback's desired state; the resumed plan sits on it
    s, v, lam = 100.0, 20.0, TUNED_GAINS.lambda1
    fallback, plan = (100.04, 20.05), Desired(3.0, 100.0, 20.0, -1.9, -1.9)
    off = handback_offset(s, v, fallback, plan, lam)
    on_fallback = sliding_variable(s, v, *fallback, lam)
    assert on_fallback == pytest.approx(-0.05 - 2.0 * 0.04)
    assert sliding_variable(s, v, plan.position + off, plan.speed, lam) == pytest.approx(on_fallback)
    assert sliding_variable(s, v, plan.position, plan.speed, lam) == 0.0    # what the plan alone gives
