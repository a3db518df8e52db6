"""Benchmark execution controller (4.6): feedback linearisation with fixed parameter estimates.

T_a = theta_hat_1 u + theta_hat_2 sin(phi) + theta_hat_3 cos(phi) + theta_hat_4 (v + v_w_hat)^2,
with u from the planning law (2.12) evaluated on the truck's *real* state (§4.1). When theta_hat = theta
(4.4) and the headwind is the constant v_w_hat, the closed loop (4.2)+(4.6) is v' = u exactly (2.17).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..models.truck import TruckParams, theta_from_physical


@dataclass(frozen=True)
class ParameterEstimate:
    """Physical estimates behind theta_hat (4.5) and the constant headwind estimate v_w_hat [m/s].

    Defaults: the deliberately wrong estimates of §4.2 (m = 30000 kg, k = 7.7 kg/m, r = 0.01, R = 0.6 m;
    J and g as in Appendix B). The paper leaves v_w_hat unstated; 2.0 m/s is the midpoint (4.10) of the
    headwind bounds [0, 4] m/s assumed in :mod:`ccc_ros.execution.asmc`.
    """

    mass: float = 30000.0
    drag: float = 7.7
    rolling_resistance: float = 0.01
    wheel_radius: float = 0.6
    engine_inertia: float = 5.0
    g: float = 9.81
    headwind: float = 2.0

    def __post_init__(self) -> None:
        for name in ("mass", "drag", "rolling_resistance", "wheel_radius", "engine_inertia", "g", "headwind"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"estimate.{name}: {value!r} is not a finite number")
        for name in ("mass", "wheel_radius", "g"):
            if getattr(self, name) <= 0:
                raise ValueError(f"estimate.{name}: {getattr(self, name)!r} must be > 0")

    def theta(self) -> np.ndarray:
        """theta_hat (4.5) = [m_eff R, m g R, r m g R, k R] of these estimates (4.4)."""
        return theta_from_physical(self.mass, self.drag, self.rolling_resistance, self.wheel_radius,
                                   self.engine_inertia, self.g)

    @classmethod
    def exact(cls, p: TruckParams, headwind: float = 0.0) -> "ParameterEstimate":
        """The true parameters of ``p`` (for the exact-cancellation check)."""
        return cls(mass=p.mass, drag=p.drag, rolling_resistance=p.rolling_resistance,
                   wheel_radius=p.wheel_radius, engine_inertia=p.engine_inertia, g=p.g, headwind=headwind)


PAPER_ESTIMATE = ParameterEstimate()
"""The wrong estimates of §4.2."""


def feedforward_torque(theta_hat: np.ndarray, u: float, v: float, grade: float, headwind_hat: float) -> float:
    """Axle torque (4.6): theta_hat . [u, sin(phi), cos(phi), (v + v_w_hat)^2]."""
    th = theta_hat
    return float(th[0] * u + th[1] * math.sin(grade) + th[2] * math.cos(grade) + th[3] * (v + headwind_hat) ** 2)


class BenchmarkController:
    """Benchmark controller (4.6) with fixed estimates (default: the wrong ones of §4.2).

    Args:
        params_hat: a :class:`ParameterEstimate`, or a theta_hat vector (4.5) of length 4 (then the headwind
            estimate is ``headwind_hat``).
        headwind_hat: v_w_hat [m/s] when ``params_hat`` is a vector.
    """

    def __init__(self, params_hat: ParameterEstimate | np.ndarray = PAPER_ESTIMATE,
                 headwind_hat: float | None = None) -> None:
        if isinstance(params_hat, ParameterEstimate):
            self.theta_hat = params_hat.theta()
            self.headwind_hat = params_hat.headwind if headwind_hat is None else float(headwind_hat)
        else:
            th = np.asarray(params_hat, dtype=float)
            if th.shape != (4,) or not np.all(np.isfinite(th)):
                raise ValueError(f"params_hat: {params_hat!r} must be a ParameterEstimate or 4 finite numbers")
            self.theta_hat = th.copy()
            self.headwind_hat = 2.0 if headwind_hat is None else float(headwind_hat)

    def axle_torque(self, u: float, v: float, grade: float) -> float:
        """Axle torque T_a [N m] (4.6) for the planning-law acceleration u [m/s^2] on the real state."""
        return feedforward_torque(self.theta_hat, u, v, grade, self.headwind_hat)
