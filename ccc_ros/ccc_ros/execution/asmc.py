"""Adaptive sliding-mode controller (4.15)-(4.19) for the truck's axle torque.

    S   = v - v_d + lambda1 (s - s_d)                                          (4.15)
    T_a = theta_hat . w - delta_bar(v) sat(S / Phi) - lambda2 S                (4.16) with (4.19)
    w   = [a_d - lambda1 (v - v_d), sin(phi), cos(phi), (v + v_w_hat)^2]       (4.17)
    theta_hat' = -S Gamma w                                                    (4.18)
    delta_bar(v) = k_bar R_bar [(v_w_bar - v_w_low)(v + v_w_hat) + ((v_w_bar - v_w_low)/2)^2]   (4.14)

Beyond the paper: adaptation anti-windup. When the commanded torque cannot be realised (engine at its
maximum, or engine brake and service brakes at theirs) the integral action (4.18) keeps integrating an
error the actuator cannot remove and theta_hat drifts away — the truck then overshoots once the
saturation ends. The adaptation is frozen while the actuator saturates in the direction the adaptation
is pushing (conditional integration); it keeps running when it pushes the demand back inside the limits.
Theorem 12's guarantee (L' <= -lambda2 S^2) is for the unsaturated loop; freezing only removes terms.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .benchmark import PAPER_ESTIMATE, ParameterEstimate


@dataclass(frozen=True)
class UncertaintyBounds:
    """Known bounds (4.7): k <= k_bar [kg/m], R <= R_bar [m], v_w_low <= v_w <= v_w_bar [m/s].

    The paper gives no numbers. Defaults (assumptions): k_bar = 8 kg/m and R_bar = 0.6 m cover both the
    true values (3.8448, 0.504) and the wrong estimates (7.7, 0.6); [0, 4] m/s covers the headwind process
    (4.20), whose samples provably lie in [1.05, 3.05] m/s (see :mod:`ccc_ros.models.disturbances`).
    """

    k_bar: float = 8.0
    r_bar: float = 0.6
    v_w_low: float = 0.0
    v_w_bar: float = 4.0

    def __post_init__(self) -> None:
        for name in ("k_bar", "r_bar", "v_w_low", "v_w_bar"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ValueError(f"bounds.{name}: {value!r} is not a finite number")
        if self.k_bar <= 0 or self.r_bar <= 0:
            raise ValueError(f"bounds: k_bar = {self.k_bar!r} and r_bar = {self.r_bar!r} must be > 0")
        if self.v_w_bar < self.v_w_low:
            raise ValueError(f"bounds.v_w_bar: {self.v_w_bar!r} must be >= v_w_low = {self.v_w_low!r}")

    @property
    def headwind_hat(self) -> float:
        """v_w_hat (4.10): midpoint of the headwind bounds."""
        return 0.5 * (self.v_w_low + self.v_w_bar)

    def disturbance_bound(self, v: float) -> float:
        """delta_bar(v) of (4.14) [N m]: bound of |delta| (4.13) for |v_w - v_w_hat| <= half the range (4.11)."""
        width = self.v_w_bar - self.v_w_low
        return self.k_bar * self.r_bar * (width * abs(v + self.headwind_hat) + (0.5 * width) ** 2)


def headwind_disturbance(theta4: float, v: float, headwind: float, headwind_hat: float) -> float:
    """delta(v, v_w_tilde) of (4.13): -theta4 (2 v_w_tilde (v + v_w_hat) + v_w_tilde^2)."""
    vt = headwind - headwind_hat
    return -theta4 * (2.0 * vt * (v + headwind_hat) + vt * vt)


def sat(x: float) -> float:
    """sat of (4.19): x inside [-1, 1], its sign outside."""
    return min(max(x, -1.0), 1.0)


def sliding_variable(s: float, v: float, s_d: float, v_d: float, lambda1: float) -> float:
    """S of (4.15)."""
    return (v - v_d) + lambda1 * (s - s_d)


def regressor(v: float, v_d: float, a_d: float, grade: float, lambda1: float,
              headwind_hat: float) -> tuple[float, float, float, float]:
    """w of (4.17). Plain floats: :meth:`AdaptiveSlidingModeController.update` calls it every control period,
    where numpy on four elements costs more than the arithmetic."""
    vw = v + headwind_hat
    return (a_d - lambda1 * (v - v_d), math.sin(grade), math.cos(grade), vw * vw)


def switching(S: float, boundary_layer: float) -> float:
    """The switching term of (4.16): sat(S/Phi) of (4.19) for Phi > 0, sgn(S) for Phi = 0."""
    if boundary_layer > 0:
        return sat(S / boundary_layer)
    return math.copysign(1.0, S) if S else 0.0


def asmc_torque(theta_hat, w, S: float, delta_bar: float, lambda2: float, boundary_layer: float) -> float:
    """T_a of (4.16) with the switching term of (4.19); ``theta_hat`` and ``w`` are 4 numbers each."""
    return (theta_hat[0] * w[0] + theta_hat[1] * w[1] + theta_hat[2] * w[2] + theta_hat[3] * w[3]
            - delta_bar * switching(S, boundary_layer) - lambda2 * S)


def adaptation_rate(S: float, gamma, w) -> tuple[float, float, float, float]:
    """theta_hat' of (4.18): -S Gamma w (Gamma diagonal, given by its 4 diagonal entries)."""
    return (-S * gamma[0] * w[0], -S * gamma[1] * w[1], -S * gamma[2] * w[2], -S * gamma[3] * w[3])


def lyapunov(theta1: float, S: float, theta_tilde: np.ndarray, gamma: np.ndarray) -> float:
    """L of Theorem 12 (A.52): theta1 S^2 / 2 + theta_tilde' Gamma^-1 theta_tilde / 2."""
    return 0.5 * theta1 * S * S + 0.5 * float(np.sum(theta_tilde ** 2 / gamma))


@dataclass(frozen=True)
class AsmcGains:
    """Gains of (4.15)-(4.19); defaults are the paper's §4.2 values.

    lambda1 [1/s], lambda2 [kg m/s], boundary_layer Phi [m/s], gamma = diag(Gamma) in
    [kg s/m, N, N, kg s^2/m^3] (the paper's units).
    """

    lambda1: float = 1.0
    lambda2: float = 3.0e4
    boundary_layer: float = 0.1
    gamma: tuple[float, float, float, float] = (100.0, 1.0, 500.0, 0.1)

    def __post_init__(self) -> None:
        for name in ("lambda1", "lambda2", "boundary_layer"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value < 0 or (value == 0 and name != "boundary_layer"):
                raise ValueError(f"asmc.{name}: {value!r} must be a finite number > 0"
                                 + (" (or 0 for sgn)" if name == "boundary_layer" else ""))
        g = self.gamma
        if len(g) != 4 or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x)
                              or x <= 0 for x in g):
            raise ValueError(f"asmc.gamma: {g!r} must be 4 positive numbers (diagonal of Gamma)")
        object.__setattr__(self, "gamma", tuple(float(x) for x in g))


TUNED_GAINS = AsmcGains(lambda1=2.0, lambda2=1.0e5, gamma=(3.0e4, 1.0, 500.0, 0.1))
"""Gains tuned on the offline loop (:mod:`ccc_studies.offline_execution`) and the graph, inside the paper's feasible
ranges (§4.2: lambda1 0.1-10, lambda2 1e4-1e5): the remaining tracking error is parameter error
theta_tilde' w / lambda2, so the error falls with lambda2; a larger lambda1 turns a given S into a smaller
position error. Default scenario (offline): RMS gap error 0.126 m (paper gains) -> 0.051 m (lambdas).
Gamma_1 = 3e4 instead of 100: with the paper's 100, theta_hat_1 = m_eff R moved from the wrong 18008 to
only 16987 kg m in 300 s (truth 8011; w_1 = a_d - lambda1 (v - v_d) is small); with 3e4 it is within 2 % of
the truth after 100 s, and the gap error outside the hard-braking episode of the default scenario falls from
0.025 m to 0.006 m in the graph loop (docs/execution.md)."""

# The gain sets a scenario (``execution.gains``) or ``ccc run --gains`` selects: the paper's §4.2 values
# (Gamma_1 = 100) and the tuned ones above (Gamma_1 = 3e4).
GAIN_SETS = {"tuned": TUNED_GAINS, "paper": AsmcGains()}


@dataclass
class AsmcStep:
    """What one update computed (for diagnostics and plots); saturation: +1 upper, -1 lower, 2 unknown, 0 none."""

    S: float = 0.0
    w: tuple = (0.0, 0.0, 0.0, 0.0)
    delta_bar: float = 0.0
    demand: float = 0.0
    command: float = 0.0
    saturation: int = 0
    adapted: bool = True


class AdaptiveSlidingModeController:
    """ASMC (4.15)-(4.19) with adaptation anti-windup; discrete time, one call per control period.

    Args:
        gains: :class:`AsmcGains` (paper values by default).
        bounds: :class:`UncertaintyBounds` (4.7) giving delta_bar (4.14) and v_w_hat (4.10).
        initial_estimate: theta_hat(0); a :class:`ParameterEstimate` (default: the wrong estimates of §4.2)
            or 4 numbers.
        anti_windup: freeze the adaptation while the actuator saturates against it (see module docstring).
    """

    def __init__(self, gains: AsmcGains = AsmcGains(), bounds: UncertaintyBounds = UncertaintyBounds(),
                 initial_estimate: ParameterEstimate | np.ndarray = PAPER_ESTIMATE,
                 anti_windup: bool = True) -> None:
        self.gains = gains
        self.bounds = bounds
        self.anti_windup = bool(anti_windup)
        if isinstance(initial_estimate, ParameterEstimate):
            th0 = initial_estimate.theta()
        else:
            th0 = np.asarray(initial_estimate, dtype=float)
            if th0.shape != (4,) or not np.all(np.isfinite(th0)):
                raise ValueError(f"initial_estimate: {initial_estimate!r} must be 4 finite numbers")
        self._theta0 = [float(x) for x in th0]
        self._theta = list(self._theta0)
        self._gamma_t = tuple(gains.gamma)
        self.last = AsmcStep()

    @property
    def theta_hat(self) -> np.ndarray:
        """Current estimate theta_hat (4.5) (a copy)."""
        return np.array(self._theta)

    @property
    def headwind_hat(self) -> float:
        """v_w_hat (4.10) used in w4."""
        return self.bounds.headwind_hat

    def reset(self, theta_hat: np.ndarray | None = None) -> None:
        """Back to the initial estimate (or to ``theta_hat``)."""
        th = self._theta0 if theta_hat is None else np.asarray(theta_hat, dtype=float)
        if np.shape(th) != (4,) or not np.all(np.isfinite(th)):
            raise ValueError(f"theta_hat: {theta_hat!r} must be 4 finite numbers")
        self._theta = [float(x) for x in th]
        self.last = AsmcStep()

    def state_dict(self) -> dict:
        """Serialisable state (plain floats): the estimate and the initial estimate."""
        return {"theta_hat": [float(x) for x in self._theta], "theta_hat0": [float(x) for x in self._theta0]}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`."""
        th = np.asarray(state["theta_hat"], dtype=float)
        if th.shape != (4,) or not np.all(np.isfinite(th)):
            raise ValueError(f"theta_hat: {state['theta_hat']!r} must be 4 finite numbers")
        self._theta = [float(x) for x in th]
        if "theta_hat0" in state:
            self._theta0 = [float(x) for x in state["theta_hat0"]]

    def update(self, s: float, v: float, s_d: float, v_d: float, a_d: float, grade: float, dt: float,
               saturated: bool | int = False,
               axle_torque_limits: tuple[float, float] | None = None) -> float:
        """One control period: the axle torque T_a [N m] (4.16), then the adaptation step (4.18) over dt.

        Args:
            s, v: truck position [m] and speed [m/s]; s_d, v_d, a_d: desired state and acceleration.
            grade: road angle phi [rad]; dt: period [s] the adaptation integrates over (explicit Euler).
            saturated: the actuator did not realise the last command — True (freeze the adaptation),
                +1 (stuck at the upper limit), -1 (at the lower limit) or False/0. With anti-windup on, a
                signed flag freezes the adaptation only when it would push further into that limit.
            axle_torque_limits: (min, max) axle torque reachable now (e.g. from
                :func:`ccc_ros.models.truck.axle_torque_range`); when given, the command is clipped to it
                and the saturation is detected in this step (overriding ``saturated``).

        Returns:
            The axle torque command (clipped when limits are given).

        Raises:
            ValueError: a non-finite input made the demand non-finite; theta_hat is left untouched.
        """
        g = self.gains
        s, v, s_d, v_d, a_d, grade, dt = float(s), float(v), float(s_d), float(v_d), float(a_d), float(grade), float(dt)
        S = sliding_variable(s, v, s_d, v_d, g.lambda1)                              # (4.15)
        w = regressor(v, v_d, a_d, grade, g.lambda1, self.bounds.headwind_hat)    # (4.17)
        th = self._theta
        dbar = self.bounds.disturbance_bound(v)                                    # (4.14)
        demand = asmc_torque(th, w, S, dbar, g.lambda2, g.boundary_layer)          # (4.16), (4.19)
        command = demand
        sat_dir = 0
        if axle_torque_limits is not None:
            lo, hi = axle_torque_limits
            if demand > hi:
                command, sat_dir = float(hi), +1
            elif demand < lo:
                command, sat_dir = float(lo), -1
        elif isinstance(saturated, (bool, np.bool_)):
            sat_dir = 2 if saturated else 0
        else:
            sat_dir = 1 if saturated > 0 else (-1 if saturated < 0 else 0)
        rate = adaptation_rate(S, self._gamma_t, w)                                # (4.18)
        adapt = True
        if not math.isfinite(demand):
            raise ValueError(f"asmc: non-finite torque demand {demand!r} from s={s!r}, v={v!r}, s_d={s_d!r}, "
                             f"v_d={v_d!r}, a_d={a_d!r}, grade={grade!r}")
        if self.anti_windup and sat_dir != 0:
            if sat_dir == 2:
                adapt = False
            else:
                # the adaptation moves the demand by d(theta_hat . w) = rate . w = -S w' Gamma w
                push = rate[0] * w[0] + rate[1] * w[1] + rate[2] * w[2] + rate[3] * w[3]
                adapt = push * sat_dir < 0.0
        if adapt:
            self._theta = [th[i] + dt * rate[i] for i in range(4)]
        self.last = AsmcStep(S=S, w=w, delta_bar=dbar, demand=demand, command=command,
                             saturation=sat_dir, adapted=adapt)
        return command
