"""Link-length estimator (dissertation 5.24) and weighted estimator (5.26), with H_av and its calibration.

The link length n_i,j = i − j (5.14) counts the vehicles from broadcaster j (exclusive) to vehicle i (the
vehicle right ahead of the observer, inclusive). At equilibrium s_j − s_i = n (l_av + H_av(v*)) (5.17),
so n = (s_j − s_i) / (l_av + H_av(v*)) (5.19); the estimator averages the distance, the speed and the ratio
(5.21)-(5.22) and rounds (5.24). Theorem 13 (5.25): the rounded ratio converges to n if and only if the
assumed spacing l_av + H_av is within a factor 1 ± 1/(2n) of the true average spacing.

H_av (5.20) is the average of the inverse range policies V_k⁻¹(v) (2.9)+(2.11) of 10,000 policies drawn
uniformly from §5.4's ranges (deterministic seed, cached lookup table). Real traffic keeps other gaps (ACC
time-gap settings), which breaks (5.25) for n ≥ 2; :class:`SpacingCalibrator` therefore rescales H_av online
from the radar gap and speed of the vehicle right ahead (an option beyond the dissertation).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property, lru_cache
from typing import Callable

import numpy as np

from ..models.range_policy import range_policy_gap


class LinkLengthError(ValueError):
    """An impossible estimator setting."""


def inverse_range_policy(v, v_max, h_st, h_go):
    """V⁻¹(v) of (2.9) with (2.11) per sampled policy (:func:`ccc_ros.models.range_policy.range_policy_gap`);
    v ≥ v_max maps to h_go."""
    return range_policy_gap(v, v_max, h_st, h_go)


@lru_cache(maxsize=8)
def _h_av_table(samples: int, seed: int, h_st: tuple, h_go: tuple, v_max: tuple,
                v_top: float, dv: float) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    hst = rng.uniform(*h_st, samples)
    hgo = rng.uniform(*h_go, samples)
    vmx = rng.uniform(*v_max, samples)
    grid = np.arange(0.0, v_top + 0.5 * dv, dv)
    table = np.empty_like(grid)
    for k in range(0, len(grid), 64):               # 64 speeds at a time: bounded memory
        g = grid[k:k + 64, None]
        table[k:k + 64] = inverse_range_policy(g, vmx[None, :], hst[None, :], hgo[None, :]).mean(axis=1)
    table.setflags(write=False)
    grid.setflags(write=False)
    return grid, table


def population_spacing(v, l_av_m: float, h_av: Callable | None = None):
    """The equilibrium spacing l_av + H_av(v) [m] of (5.17)/(5.19) at speed ``v`` (scalar or array; §5.4's
    H_av by default): the unit in which (5.26) and the link posterior count vehicles."""
    h = h_av if h_av is not None else EmpiricalRangePolicy()
    out = l_av_m + np.asarray(h(v), float)
    return float(out) if out.ndim == 0 else out


@dataclass(frozen=True)
class EmpiricalRangePolicy:
    """Empirical average range policy H_av(v) (5.20), §5.4: mean of V_k⁻¹(v) over sampled policies.

    Args:
        samples: number of sampled policies (§5.4: 10,000).
        seed: seed of the sampler (deterministic table).
        h_st_m, h_go_m, v_max_mps: uniform sampling ranges (§5.4: [3, 8] m, [35, 45] m, [30, 37] m/s).
        dv_mps: speed step of the lookup table (linear interpolation between entries).

    Above a sampled v_max that policy contributes h_go (its gap at v_max), so H_av is defined up to the
    top of the v_max range; above that the table is held.
    """

    samples: int = 10_000
    seed: int = 5
    h_st_m: tuple[float, float] = (3.0, 8.0)
    h_go_m: tuple[float, float] = (35.0, 45.0)
    v_max_mps: tuple[float, float] = (30.0, 37.0)
    dv_mps: float = 0.05

    def table(self) -> tuple[np.ndarray, np.ndarray]:
        """(speeds [m/s], H_av [m]) lookup table, computed once per setting and cached."""
        return _h_av_table(self.samples, self.seed, tuple(self.h_st_m), tuple(self.h_go_m),
                           tuple(self.v_max_mps), float(self.v_max_mps[1]), self.dv_mps)

    @cached_property
    def _lookup(self) -> tuple[np.ndarray, np.ndarray, float, float, list]:
        grid, table = self.table()
        return grid, table, float(grid[0]), float(grid[1] - grid[0]), table.tolist()

    def __call__(self, v):
        """H_av(v) [m] (5.20) by linear interpolation in the table (held outside it)."""
        grid, table, v0, dv, tab = self._lookup
        if isinstance(v, (float, int)):                 # scalar fast path (the estimator's 10 Hz call)
            x = (v - v0) / dv
            if x <= 0:
                return tab[0]
            k = int(x)
            if k >= len(tab) - 1:
                return tab[-1]
            f = x - k
            return tab[k] + f * (tab[k + 1] - tab[k])
        out = np.interp(v, grid, table)
        return out if np.ndim(out) else float(out)


def theorem13_holds(n: int, true_spacing, assumed_spacing) -> bool:
    """Condition (5.25): 1 − 1/(2n) < (l_av + H_av)/(l̄_av + H̄_av) < 1 + 1/(2n) (true over assumed)."""
    ratio = np.asarray(true_spacing, dtype=float) / np.asarray(assumed_spacing, dtype=float)
    return bool(np.all((1 - 0.5 / n < ratio) & (ratio < 1 + 0.5 / n)))


class SpacingCalibrator:
    """Online calibration of H_av from the radar (beyond the dissertation; motivated by Theorem 13).

    The observer's radar measures the gap h_r and (with its own speed) the speed v_r of the vehicle right
    ahead — one more sample of the traffic's spacing at a known speed. The calibrator keeps the forgetting
    means E[h_r] and E[H_av(v_r)] over quasi-steady samples (|relative speed| ≤ ``max_rel_speed_mps`` and
    v_r ≥ ``min_speed_mps``) and scales the table: H_cal(v) = κ H_av(v), κ = E[h_r]/E[H_av(v_r)], κ clipped
    to ``kappa_range``. A multiplicative factor keeps the shape of H_av (the speed dependence) and follows
    a time-gap ACC, whose gaps are roughly proportional to those of H_av over the mid-speed range.

    Args:
        h_av: the empirical average range policy to rescale.
        forgetting: weight μ_c of old samples per update (0.999 at 10 Hz: memory ≈ 100 s).
    """

    def __init__(self, h_av: Callable, forgetting: float = 0.999, max_rel_speed_mps: float = 1.0,
                 min_speed_mps: float = 2.0, kappa_range: tuple[float, float] = (0.3, 3.0)) -> None:
        self.h_av = h_av
        self.forgetting = forgetting
        self.max_rel_speed = max_rel_speed_mps
        self.min_speed = min_speed_mps
        self.kappa_range = kappa_range
        self.reset()

    def reset(self) -> None:
        """Forget all samples (κ = 1 until the first valid one)."""
        self._w = 0.0
        self._h = 0.0
        self._ref = 0.0

    @property
    def kappa(self) -> float:
        """The current scale κ (1 before any valid sample)."""
        if self._w <= 0 or self._ref <= 0:
            return 1.0
        return float(np.clip(self._h / self._ref, *self.kappa_range))

    @property
    def samples(self) -> float:
        """Effective number of samples behind κ."""
        return self._w

    def update(self, gap_m: float, ahead_speed_mps: float, own_speed_mps: float) -> float:
        """Add one radar sample (gap to the vehicle ahead, its speed, own speed) to the H_av (5.20) scale; returns κ."""
        if (np.isfinite(gap_m) and gap_m > 0 and np.isfinite(ahead_speed_mps) and np.isfinite(own_speed_mps)
                and ahead_speed_mps >= self.min_speed
                and abs(ahead_speed_mps - own_speed_mps) <= self.max_rel_speed):
            f = self.forgetting
            self._w = f * self._w + 1.0
            self._h = f * self._h + float(gap_m)
            self._ref = f * self._ref + float(self.h_av(ahead_speed_mps))
        return self.kappa

    def __call__(self, v):
        """Calibrated H_cal(v) = κ H_av(v) [m], used in place of H_av in (5.26)."""
        h = self.h_av(v)
        return self.kappa * (h if isinstance(h, float) else np.asarray(h))


@dataclass(frozen=True)
class LinkLengthConfig:
    """Settings of (5.24)/(5.26); §5.4 values as defaults.

    Args:
        mu: forgetting factor μ of (5.26) (§5.4: 0.99; μ = 1 gives the plain estimator (5.24)).
        eta: weight η of the broadcaster's speed in ξ2 (5.21) (§5.4: 0.5).
        l_av_m: average vehicle length l_av of (5.20) (§5.4: 4.5 m).
    """

    mu: float = 0.99
    eta: float = 0.5
    l_av_m: float = 4.5

    def __post_init__(self) -> None:
        if not 0 < self.mu <= 1:
            raise LinkLengthError(f"mu: {self.mu} must lie in (0, 1]")
        if not 0 <= self.eta <= 1:
            raise LinkLengthError(f"eta: {self.eta} must lie in [0, 1]")
        if not self.l_av_m > 0:
            raise LinkLengthError(f"l_av_m: {self.l_av_m} must be > 0")


class LinkLengthEstimator:
    """Weighted link-length estimator (5.26); with μ = 1 it is (5.24) (Ω_k = k, gain 1/k).

    Args:
        config: :class:`LinkLengthConfig`.
        h_av: the average range policy H_av(v) [m] (an :class:`EmpiricalRangePolicy`, a
            :class:`SpacingCalibrator`, or any callable).
    """

    def __init__(self, config: LinkLengthConfig | None = None, h_av: Callable | None = None) -> None:
        self.config = config or LinkLengthConfig()
        self.h_av = h_av if h_av is not None else EmpiricalRangePolicy()
        self.reset()

    def reset(self) -> None:
        """ξ1 = ξ2 = ξ3 = 0 and Ω = 0 (initial condition of (5.24))."""
        self.omega = 0.0
        self.xi1 = 0.0
        self.xi2 = 0.0
        self.xi3 = 0.0
        self.k = 0

    @property
    def estimate(self) -> int | None:
        """n̂ = int(ξ3) (5.24), rounded to the nearest integer; None before the first sample."""
        return int(math.floor(self.xi3 + 0.5)) if self.k else None

    def update(self, distance_m: float, v_j: float, v_i: float) -> int | None:
        """One step of (5.26): distance s_j − s_i [m], speeds of broadcaster j and vehicle i [m/s] → n̂.

        Samples with a non-finite value are skipped (state unchanged).
        """
        distance_m, v_j, v_i = float(distance_m), float(v_j), float(v_i)
        if not (math.isfinite(distance_m) and math.isfinite(v_j) and math.isfinite(v_i)):
            return self.estimate
        c = self.config
        self.k += 1
        self.omega = 1.0 + c.mu * self.omega                                    # Ω_k = 1 + μ Ω_{k-1}
        g = 1.0 / self.omega
        self.xi1 += g * (distance_m - self.xi1)                                 # ξ1: mean distance
        self.xi2 += g * (c.eta * v_j + (1.0 - c.eta) * v_i - self.xi2)          # ξ2: mean speed
        self.xi3 += g * (self.xi1 / population_spacing(self.xi2, c.l_av_m, self.h_av) - self.xi3)   # ξ3: mean ratio
        return self.estimate

    def run(self, distance_m, v_j, v_i) -> np.ndarray:
        """Feed whole series through (5.26); returns ξ3 after every sample (round it for n̂)."""
        out = np.empty(len(distance_m))
        for k, (d, a, b) in enumerate(zip(distance_m, v_j, v_i)):
            self.update(d, a, b)
            out[k] = self.xi3
        return out
