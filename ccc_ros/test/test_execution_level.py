"""The execution level's step function: controller + shift map + split, the stale fallback and the guard."""
import math

import numpy as np
import pytest

from ccc_ros.execution.level import Desired, ExecutionLevel
from ccc_ros.models.truck import TruckParams, TruckPlant, axle_torque_range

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
    log = drive(level, 20.0, lambda t, s, v: Desired(0.0, 20.0 * t, 20.0, 0.0, 0.0) if t < 0.1 else None)
    fb = [(t, a) for t, s, v, a, c in log if c.fallback and 2.0 < t < 8.0]
    acc = np.array([a for _, a in fb])
    assert acc.size and abs(acc.mean() + 2.0) < 0.15 and acc.min() > -2.6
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
