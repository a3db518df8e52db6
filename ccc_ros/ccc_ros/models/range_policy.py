"""Range policy V(h): the desired speed as a function of the gap (dissertation eqs. 2.9-2.11)."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

_SCALAR = (float, int)


def range_policy_speed(h, v_max, h_st, h_go, linear=False, out=None):
    """V(h) of (2.9) with (2.11) (or (2.10) where ``linear``), vectorised over h and per-element parameters.

    Plain numbers in, a float out (:func:`range_policy_speed_float`): the per-vehicle callers (the planner, one
    link of one truck per call) run it every step, where numpy's per-call overhead on one element would
    cost more than the arithmetic. ``out`` (an array of h's shape, may be h itself): the result is written
    there with no temporaries (the chain simulator's per-step call on every link)."""
    if (type(h) in _SCALAR or isinstance(h, _SCALAR)) and isinstance(v_max, _SCALAR) \
            and isinstance(h_st, _SCALAR) and isinstance(h_go, _SCALAR) and isinstance(linear, (bool, np.bool_)):
        return range_policy_speed_float(h, v_max, h_st, h_go, linear)
    if out is not None and linear is False:
        x = np.subtract(h, h_st, out=out)
        x /= h_go - h_st if isinstance(h_go, _SCALAR) and isinstance(h_st, _SCALAR) else np.subtract(h_go, h_st)
        np.maximum(x, 0.0, out=x)
        np.minimum(x, 1.0, out=x)
        x *= np.pi
        np.cos(x, out=x)
        np.subtract(1.0, x, out=x)
        x *= 0.5
        x *= v_max
        return x
    x = np.minimum(np.maximum((np.asarray(h, dtype=float) - h_st) / (np.asarray(h_go) - h_st), 0.0), 1.0)
    if linear is False:
        res = np.asarray(v_max) * (0.5 * (1.0 - np.cos(np.pi * x)))
    else:
        cosine = 0.5 * (1.0 - np.cos(np.pi * x))
        res = np.asarray(v_max) * np.where(linear, x, cosine)
    if out is not None:
        out[...] = res
        return out
    return res


def range_policy_speed_float(h: float, v_max: float, h_st: float, h_go: float, linear: bool = False) -> float:
    """V(h) of (2.9) with (2.11) (or (2.10) if ``linear``) for one gap, on floats with :mod:`math`."""
    # min(max(x, 0), 1) written out: the per-step callers ask for it at every link (NaN passes as it does there)
    x = (h - h_st) / (h_go - h_st)
    x = 0.0 if 0.0 > x else x
    x = 1.0 if 1.0 < x else x
    return float(v_max * (x if linear else 0.5 * (1.0 - math.cos(math.pi * x))))


def range_policy_gap(v, v_max, h_st, h_go, linear=False):
    """V^-1(v) of (2.9) with (2.11) (or (2.10) where ``linear``): the gap whose policy speed is v, the equilibrium
    gap h* of Theorem 1; vectorised over v and per-element parameters. v is clipped to [0, v_max]: v >= v_max
    maps to h_go and v <= 0 to h_st, the ends of the interval where V is invertible.

    Cosine: h_st + (h_go - h_st) arccos(1 - 2 v/v_max)/pi; linear: h_st + (h_go - h_st) v/v_max.
    """
    y = np.clip(np.asarray(v, dtype=float) / np.asarray(v_max, dtype=float), 0.0, 1.0)
    width = np.asarray(h_go) - np.asarray(h_st)
    return np.asarray(h_st) + np.where(linear, width * y, width * np.arccos(1.0 - 2.0 * y) / np.pi)


class RangePolicyError(ValueError):
    """An impossible range-policy parameter."""


@dataclass(frozen=True)
class RangePolicy:
    """Range policy (2.9) with the cosine middle part (2.11) or the linear one (2.10).

    Args:
        v_max: speed for large gaps [m/s], > 0.
        h_st: stopping gap [m], >= 0.
        h_go: free-flow gap [m], > h_st.
        shape: "cosine" (2.11, the dissertation's choice) or "linear" (2.10).
    """

    v_max: float = 30.0
    h_st: float = 5.0
    h_go: float = 35.0
    shape: str = "cosine"

    def __post_init__(self) -> None:
        for name in ("v_max", "h_st", "h_go"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not np.isfinite(value):
                raise RangePolicyError(f"range_policy.{name}: {value!r} is not a finite number")
        if self.v_max <= 0:
            raise RangePolicyError(f"range_policy.v_max: {self.v_max} must be > 0")
        if self.h_st < 0:
            raise RangePolicyError(f"range_policy.h_st: {self.h_st} must be >= 0")
        if self.h_go <= self.h_st:
            raise RangePolicyError(f"range_policy.h_go: {self.h_go} must be > h_st = {self.h_st}")
        if self.shape not in ("cosine", "linear"):
            raise RangePolicyError(f"range_policy.shape: {self.shape!r} must be 'cosine' or 'linear'")

    def speed(self, h):
        """V(h) of (2.9): 0 below h_st, v_max above h_go, (2.11) or (2.10) between."""
        out = range_policy_speed(h, self.v_max, self.h_st, self.h_go, self.shape == "linear")
        return out if np.ndim(out) else float(out)

    __call__ = speed

    def middle_derivative(self, h, order: int = 1):
        """d^k V/dh^k (k = ``order`` >= 1) of the middle part of (2.9), (2.11) or (2.10), for h inside
        (h_st, h_go); outside it the formula is continued, not zeroed (:meth:`slope` is the piecewise V').

        Cosine V = (v_max/2)(1 - cos(c (h - h_st))), c = pi/(h_go - h_st): V' = (v_max/2) c sin, V'' =
        (v_max/2) c^2 cos, V^(3) = -(v_max/2) c^3 sin, V^(4) = -(v_max/2) c^4 cos, then again with period 4.
        Linear: V' = v_max/(h_go - h_st), the higher derivatives 0.
        """
        _check_order(order)
        h = np.asarray(h, dtype=float)
        width = self.h_go - self.h_st
        if self.shape == "linear":
            return np.full_like(h, self.v_max / width) if order == 1 else np.zeros_like(h)
        c = np.pi / width
        x = c * (h - self.h_st)
        amp = 0.5 * self.v_max
        lead = amp if order % 4 in (1, 2) else -amp
        return lead * c ** order * (np.sin(x) if order % 2 else np.cos(x))

    def derivative_sup(self, order: int = 1) -> float:
        """sup over (h_st, h_go) of |d^k V/dh^k| (k = ``order`` >= 1): (v_max/2) (pi/(h_go - h_st))^k for the
        cosine (2.11); v_max/(h_go - h_st) for k = 1 and 0 above for the linear (2.10)."""
        _check_order(order)
        width = self.h_go - self.h_st
        if self.shape == "linear":
            return self.v_max / width if order == 1 else 0.0
        return 0.5 * self.v_max * (np.pi / width) ** order

    def slope(self, h):
        """V'(h) = dV/dh of (2.9); zero outside (h_st, h_go)."""
        h = np.asarray(h, dtype=float)
        inside = (h > self.h_st) & (h < self.h_go)
        out = np.where(inside, self.middle_derivative(h, 1), 0.0)
        return out if np.ndim(out) else float(out)

    def gap(self, v):
        """Inverse V^-1(v) on [0, v_max] (:func:`range_policy_gap`): the equilibrium gap h* for speed v
        (Theorem 1)."""
        v = np.asarray(v, dtype=float)
        if np.any((v < 0) | (v > self.v_max)) or not np.all(np.isfinite(v)):
            raise RangePolicyError(f"speed {v} outside [0, v_max={self.v_max}] has no equilibrium gap")
        out = range_policy_gap(v, self.v_max, self.h_st, self.h_go, self.shape == "linear")
        return out if np.ndim(out) else float(out)


def _check_order(order) -> None:
    if isinstance(order, bool) or not isinstance(order, int) or order < 1:
        raise RangePolicyError(f"order: {order!r} must be an integer >= 1")
