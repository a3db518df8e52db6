"""The vehicle's longitudinal kinematics (2.2), x' = [v, u], as the truck's planner and execution level step it."""
from __future__ import annotations


def desired_state_step(s: float, v: float, u: float, dt: float) -> tuple[float, float]:
    """(s, v) of (2.2) after ``dt`` [s] with the acceleration ``u`` [m/s^2] held over the step.

    The speed stops at 0 (a plan never reverses); the position advances by the trapezoid of the speed, which is
    exact for a held u as long as the speed does not reach 0 inside the step. Used for the planner's x_d and the
    execution level's fallback plan (the same integration, so both plans move alike).
    """
    v_new = max(0.0, v + dt * u)
    return s + 0.5 * dt * (v + v_new), v_new
