"""The safety guard alone: a truck that the controller would not brake still stops behind a -6 m/s^2 stop."""
import math

import pytest

from ccc_ros.execution.safety_guard import SafetyGuard


def simulate(guard, gap0=28.0, v0=25.0, decel_lead=6.0, dt=0.02, t_brake=2.0, truck_limit=5.5, lag=0.3):
    """Lead brakes from v0 to 0; the truck's 'controller' asks for 0 m/s^2; brakes act with a first-order lag."""
    s_l, v_l, s, v, a = gap0, v0, 0.0, v0, 0.0
    min_gap, t = math.inf, 0.0
    while t < 20.0:
        a_l = -decel_lead if t >= t_brake and v_l > 0 else 0.0
        rng, rate = s_l - s, v_l - v
        guard.observe_radar(t, rate, a)
        limit = guard.decide(v, rng, rate).accel_limit
        a_cmd = max(min(0.0, limit), -truck_limit)
        a += dt / lag * (a_cmd - a)
        v_l = max(0.0, v_l + a_l * dt)
        s_l += v_l * dt
        v = max(0.0, v + a * dt)
        s += v * dt
        min_gap = min(min_gap, s_l - s)
        t += dt
    return min_gap, v


def test_guard_stops_the_truck_behind_a_hard_braking_lead():
    min_gap, v_end = simulate(SafetyGuard(min_gap_m=3.0))
    assert v_end == 0.0
    assert min_gap > 1.0             # no collision, close to the 3 m it aims for
    # without a guard the same truck (controller asking 0) would hit the stopped lead
    with pytest.raises(AssertionError):
        assert simulate(SafetyGuard(ttc_min_s=1e-6, engage_decel_mps2=1e6, min_gap_m=1e-6))[0] > 0


def test_guard_is_inactive_when_following_steadily_or_opening():
    g = SafetyGuard()
    assert not g.decide(20.0, 25.0, 0.0).active
    assert not g.decide(20.0, 25.0, +2.0).active
    d = g.decide(20.0, 25.0, -5.0)            # closing 5 m/s at 22 m: ttc 4.4 s, needs 0.57 m/s^2
    assert not d.active and d.ttc == pytest.approx(22.0 / 5.0)
    d = g.decide(20.0, 10.0, -5.0)            # ttc 1.4 s: engage with a_req = -25/14
    assert d.active and d.accel_limit == pytest.approx(-25.0 / 14.0)
    assert math.isinf(g.decide(20.0, float("nan"), float("nan")).accel_limit)


def test_bad_thresholds_are_rejected():
    with pytest.raises(ValueError, match="min_gap_m"):
        SafetyGuard(min_gap_m=-1.0)
