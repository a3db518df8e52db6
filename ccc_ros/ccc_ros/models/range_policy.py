"""Range policy V(h): the desired speed as a function of the gap (dissertation eqs. 2.9-2.11)."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def range_policy_speed(h, v_max, h_st, h_go, linear=False):
    """V(h) of (2.9) with (2.11) (or (2.10) where ``linear``), vectorised over h and per-element parameters."""
    x = np.clip((np.asarray(h, dtype=float) - h_st) / (np.asarray(h_go) - h_st), 0.0, 1.0)
    cosine = 0.5 * (1.0 - np.cos(np.pi * x))
    return np.asarray(v_max) * np.where(linear, x, cosine)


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

    def _phase(self, h):
        return np.clip((np.asarray(h, dtype=float) - self.h_st) / (self.h_go - self.h_st), 0.0, 1.0)

    def speed(self, h):
        """V(h) of (2.9): 0 below h_st, v_max above h_go, (2.11) or (2.10) between."""
        out = range_policy_speed(h, self.v_max, self.h_st, self.h_go, self.shape == "linear")
        return out if np.ndim(out) else float(out)

    __call__ = speed

    def slope(self, h):
        """V'(h) = dV/dh of (2.9); zero outside (h_st, h_go)."""
        h = np.asarray(h, dtype=float)
        inside = (h > self.h_st) & (h < self.h_go)
        width = self.h_go - self.h_st
        if self.shape == "linear":
            out = np.where(inside, self.v_max / width, 0.0)
        else:
            out = np.where(inside, 0.5 * self.v_max * np.pi / width * np.sin(np.pi * self._phase(h)), 0.0)
        return out if np.ndim(out) else float(out)

    def gap(self, v):
        """Inverse V^-1(v) on [0, v_max]: the equilibrium gap h* for speed v (Theorem 1)."""
        v = np.asarray(v, dtype=float)
        if np.any((v < 0) | (v > self.v_max)) or not np.all(np.isfinite(v)):
            raise RangePolicyError(f"speed {v} outside [0, v_max={self.v_max}] has no equilibrium gap")
        y = v / self.v_max
        x = y if self.shape == "linear" else np.arccos(1.0 - 2.0 * y) / np.pi
        out = self.h_st + x * (self.h_go - self.h_st)
        return out if np.ndim(out) else float(out)
