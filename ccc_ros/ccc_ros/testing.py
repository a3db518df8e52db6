"""Synthetic speed traces that the tests of perception on traffic share (no rclpy): a leader with smooth speed
steps and a follower that is a delayed first-order lag of it, sampled every ``dt``."""
from __future__ import annotations

import numpy as np

LEADER_EVENTS = ((50, -4.0), (95, 3.0), (140, -3.0))   # (time [s], speed step [m/s])


def stepped_leader(t: np.ndarray, events=LEADER_EVENTS, v0: float = 20.0) -> np.ndarray:
    """A ``v0`` m/s leader with smooth speed steps (tanh, each over about 6 s) at the given times."""
    v = np.full_like(t, v0, dtype=float)
    for t0, dv in events:
        v += dv * 0.5 * (1 + np.tanh((t - t0) / 1.5))
    return v


def lagged_follower(v: np.ndarray, lag_s: float, dt: float, tau: float = 1.0) -> np.ndarray:
    """A car that follows ``v`` ``lag_s`` behind the disturbance through a first-order lag of time constant
    ``tau`` (forward Euler at ``dt``)."""
    shift = int(round(lag_s / dt))
    u = np.concatenate([np.full(shift, v[0]), v[:len(v) - shift]])
    out = np.empty_like(u)
    out[0] = u[0]
    for k in range(1, len(u)):
        out[k] = out[k - 1] + dt / tau * (u[k] - out[k - 1])
    return out
