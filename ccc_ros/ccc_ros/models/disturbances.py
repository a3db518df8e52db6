"""Headwind and road-grade processes (4.20): an ARMA(1,1) sampled every 20 s, interpolated at 0.1 s.

x(t_k) + c1 x(t_k-1) = rho + eps(t_k) + e1 eps(t_k-1),  t_k - t_k-1 = period,  eps ~ U[0, 1] i.i.d.

Moments of the stationary process (derived; the tests check them on long runs). Write x = mu + y with
mu (1 + c1) = rho + E[eps] (1 + e1), i.e.

    mean  mu     = (rho + (1 + e1) / 2) / (1 + c1),
    var   sigma2 = (1/12) (1 - 2 c1 e1 + e1^2) / (1 - c1^2)          (ARMA(1,1), AR coefficient -c1),
    lag-1 autocorrelation r1 = (1 - c1 e1) (e1 - c1) / (1 - 2 c1 e1 + e1^2).

Headwind (c1 = 0.9, rho = 3 m/s, e1 = 0.8 m/s): mu = 2.053 m/s, sigma = 0.296 m/s, r1 = -0.14; the
impulse response is eps_k + (e1 - c1) sum_j (-c1)^(j-1) eps_k-j, so every sample lies in
[rho/(1+c1) - |e1-c1|/(1-c1^2), rho/(1+c1) + 1 + |e1-c1| c1/(1-c1^2)] = [1.053, 3.053] m/s.
Grade (c1 = 0.3, rho = 0, e1 = -0.6 deg): mu = 0.154 deg, sigma = 0.397 deg, r1 = -0.62, bounds [-0.99, 1.30] deg.
eps is taken dimensionless and rho, e1 carry the unit of x (the paper gives e1 a unit).
"""
from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ArmaSpec:
    """Coefficients of (4.20) in the unit of x."""

    c1: float
    rho: float
    e1: float
    period: float = 20.0

    @property
    def mean(self) -> float:
        """Stationary mean (rho + (1 + e1)/2) / (1 + c1)."""
        return (self.rho + 0.5 * (1.0 + self.e1)) / (1.0 + self.c1)

    @property
    def variance(self) -> float:
        """Stationary variance (1/12)(1 - 2 c1 e1 + e1^2)/(1 - c1^2)."""
        return (1.0 - 2.0 * self.c1 * self.e1 + self.e1 ** 2) / (12.0 * (1.0 - self.c1 ** 2))

    @property
    def lag1_autocorrelation(self) -> float:
        """Correlation of consecutive 20-s samples."""
        c1, e1 = self.c1, self.e1
        return (1.0 - c1 * e1) * (e1 - c1) / (1.0 - 2.0 * c1 * e1 + e1 ** 2)

    @property
    def bounds(self) -> tuple[float, float]:
        """Hard bounds of every stationary sample (|c1| < 1), from the impulse response of (4.20)."""
        base = self.rho / (1.0 + self.c1)
        # x_k - base = eps_k + sum_{j>=1} h_j eps_{k-j},  h_j = (e1 - c1) (-c1)^(j-1)
        a, c = self.e1 - self.c1, -self.c1
        pos = neg = 0.0
        # sums over odd and even j-1 of h_j
        even = a / (1.0 - c * c)          # j-1 = 0, 2, 4, ...
        odd = a * c / (1.0 - c * c)       # j-1 = 1, 3, ...
        for part in (even, odd):
            if part > 0:
                pos += part
            else:
                neg += part
        return base + neg, base + 1.0 + pos


HEADWIND = ArmaSpec(c1=0.9, rho=3.0, e1=0.8)
"""Headwind preset of §4.2 [m/s]."""

GRADE_DEG = ArmaSpec(c1=0.3, rho=0.0, e1=-0.6)
"""Road-grade preset of §4.2 in degrees (use :func:`grade_process` for radians)."""


def arma_knots(c1: float, rho: float, e1: float, n: int, rng: np.random.Generator,
               burn_in: int = 100) -> np.ndarray:
    """n consecutive samples x(t_k) of (4.20), after ``burn_in`` samples started at the stationary mean."""
    if not abs(c1) < 1.0:
        raise ValueError(f"c1: {c1!r} must satisfy |c1| < 1 (stationary process)")
    total = n + burn_in
    eps = rng.uniform(0.0, 1.0, size=total + 1)
    x = np.empty(total)
    prev = (rho + 0.5 * (1.0 + e1)) / (1.0 + c1)
    for k in range(total):
        prev = rho + eps[k + 1] + e1 * eps[k] - c1 * prev
        x[k] = prev
    return x[burn_in:]


def arma_process(c1: float, rho: float, e1: float, period: float = 20.0, duration: float = 300.0,
                 dt: float = 0.1, rng: np.random.Generator | None = None,
                 burn_in: int = 100) -> tuple[np.ndarray, np.ndarray]:
    """The process (4.20): knots every ``period`` s, linearly interpolated at ``dt`` over [0, duration].

    Deterministic for a given Generator state. Returns (t, x) with t = 0, dt, ..., >= duration.

    Raises:
        ValueError: non-positive period, dt or duration, or |c1| >= 1.
    """
    for name, value in (("period", period), ("duration", duration), ("dt", dt)):
        if not np.isfinite(value) or value <= 0:
            raise ValueError(f"{name}: {value!r} must be > 0")
    rng = np.random.default_rng() if rng is None else rng
    n_knots = int(np.ceil(duration / period)) + 1
    knots = arma_knots(c1, rho, e1, n_knots, rng, burn_in)
    t_knots = np.arange(n_knots) * period
    t = np.arange(int(np.ceil(duration / dt - 1e-9)) + 1) * dt
    return t, np.interp(t, t_knots, knots)


class SampledSignal:
    """A disturbance given by samples: value(t) by linear interpolation, held outside the samples."""

    def __init__(self, t: np.ndarray, x: np.ndarray, name: str = "") -> None:
        self.t = np.asarray(t, dtype=float)
        self.x = np.asarray(x, dtype=float)
        self.name = name
        self._t_list, self._x_list = self.t.tolist(), self.x.tolist()
        self._last_t = self._last_x = math.nan  # (instant, value) of the last call at one instant
        self._j = 0

    def __call__(self, t):
        # one instant: np.interp's arithmetic on Python floats; the last instant is kept, since the plant asks
        # at the corrector of one step and again at the predictor of the next (the same t), the world once more
        if type(t) is float and t == self._last_t:
            return self._last_x
        if isinstance(t, (float, int)) and len(self._t_list) > 1 and t == t:
            ts, xs = self._t_list, self._x_list
            if t >= ts[-1]:
                x = xs[-1]
            elif t <= ts[0]:
                x = xs[0]
            else:
                j = self._j          # the sample interval of the last call: time moves on by steps
                if not ts[j] <= t < ts[j + 1]:
                    j = self._j = bisect.bisect_right(ts, t) - 1
                x = xs[j] if ts[j] == t else (xs[j + 1] - xs[j]) / (ts[j + 1] - ts[j]) * (t - ts[j]) + xs[j]
            self._last_t, self._last_x = t, x
            return x
        out = np.interp(t, self.t, self.x)
        return out if np.ndim(out) else float(out)

    value = __call__


class ConstantSignal:
    """A disturbance that does not change (e.g. no wind, flat road)."""

    def __init__(self, value: float = 0.0, name: str = "") -> None:
        self.x0 = float(value)
        self.name = name

    def __call__(self, t):
        return np.full(np.shape(t), self.x0) if np.ndim(t) else self.x0

    value = __call__


def headwind_process(duration: float, rng: np.random.Generator, dt: float = 0.1,
                     spec: ArmaSpec = HEADWIND) -> SampledSignal:
    """Headwind v_w(t) [m/s] of §4.2 (4.20)."""
    t, x = arma_process(spec.c1, spec.rho, spec.e1, spec.period, duration, dt, rng)
    return SampledSignal(t, x, "headwind_mps")


def grade_process(duration: float, rng: np.random.Generator, dt: float = 0.1,
                  spec: ArmaSpec = GRADE_DEG) -> SampledSignal:
    """Road grade phi(t) [rad] of §4.2 (4.20), generated in degrees as in the paper and converted."""
    t, x = arma_process(spec.c1, spec.rho, spec.e1, spec.period, duration, dt, rng)
    return SampledSignal(t, np.deg2rad(x), "grade_rad")


def disturbances(duration: float, seed: int, dt: float = 0.1) -> tuple[SampledSignal, SampledSignal]:
    """(headwind [m/s], grade [rad]) for a run, both from one seeded Generator (headwind drawn first)."""
    rng = np.random.default_rng(seed)
    wind = headwind_process(duration, rng, dt)
    grade = grade_process(duration, rng, dt)
    return wind, grade
