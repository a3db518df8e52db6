"""Causality detector (dissertation 5.1)-(5.13): is the motion of broadcaster j driving vehicle i?

Vehicle i is the vehicle right ahead of the observer (seen by radar), vehicle j a broadcaster (BSM). Every
δt = 0.1 s one sample (v_i, v_j) arrives. Over the last Δ+1 samples (window, 5.1) the detector compares the
normalised speed window of i with the normalised window of j shifted back by each lag τ_ℓ = ℓ δτ, ℓ = 1..N
(lag set, 5.2), turns the distances into instantaneous weights (5.3)-(5.6), folds them into a history
distribution with a KL-divergence-scaled update (5.7)-(5.10), and reads causality from the concentration of
that history (5.11)-(5.12); the discrepancy (5.13) flags a lag that disagrees with the history (cut-in/out).

Pure numpy; one update costs O(N·Δ) (one strided (N, Δ+1) array), about 0.1 ms for N = 60, Δ = 400.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view


class CausalityError(ValueError):
    """An impossible detector setting."""


@dataclass(frozen=True)
class CausalityConfig:
    """Settings of the detector; §5.4 values where the dissertation gives them.

    Args:
        window: Δ [samples] of (5.1); the window holds Δ+1 samples (§5.4: 400 = 40 s).
        n_lags: N of (5.2); lags τ_ℓ = ℓ·δτ for ℓ = 1..N (Fig. 5.5(d): N = 60, i.e. up to 6 s).
        dt_s: sample time δt [s] (0.1 s, BSM rate).
        dtau_s: lag resolution δτ [s] (5.2), a multiple of dt_s (the dissertation: δτ = δt).
        gamma: update rate γ of (5.8) (not given in the dissertation; see docs/perception.md).
        threshold: confidence threshold C̄ of (5.12) (§5.4: 0.5).
        min_speed_mps: below this ∞-norm a window counts as standing still and normalises to zeros (5.4 is
            0/0 for a window of zeros); both windows then give equal distances, i.e. uniform weights.
    """

    window: int = 400
    n_lags: int = 60
    dt_s: float = 0.1
    dtau_s: float = 0.1
    gamma: float = 1.0
    threshold: float = 0.5
    min_speed_mps: float = 0.1

    def __post_init__(self) -> None:
        if self.window < 2:
            raise CausalityError(f"window: {self.window} must be >= 2 samples")
        if self.n_lags < 2:
            raise CausalityError(f"n_lags: {self.n_lags} must be >= 2")
        step = self.dtau_s / self.dt_s
        if self.dt_s <= 0 or abs(step - round(step)) > 1e-9 or round(step) < 1:
            raise CausalityError(f"dtau_s: {self.dtau_s} must be a positive multiple of dt_s = {self.dt_s}")
        if not self.gamma > 0:
            raise CausalityError(f"gamma: {self.gamma} must be > 0")
        if not 0 < self.threshold < 1:
            raise CausalityError(f"threshold: {self.threshold} must lie in (0, 1)")

    @property
    def lag_step(self) -> int:
        """δτ in samples."""
        return int(round(self.dtau_s / self.dt_s))

    @property
    def lags_s(self) -> np.ndarray:
        """The lag set D_τ of (5.2) [s]."""
        return np.arange(1, self.n_lags + 1) * self.dtau_s


def normalised(windows: np.ndarray, min_speed: float = 0.0) -> np.ndarray:
    """ṽ = v / ‖v‖∞ (5.4)-(5.5) per row; rows whose ∞-norm is below ``min_speed`` become zeros."""
    windows = np.asarray(windows, dtype=float)
    peak = np.max(np.abs(windows), axis=-1, keepdims=True)
    return np.where(peak > min_speed, windows / np.where(peak > 0, peak, 1.0), 0.0)


def lag_weights(v_i: np.ndarray, v_j_lagged: np.ndarray, min_speed: float = 0.0) -> np.ndarray:
    """Normalised weights w̃(τ_ℓ) of (5.3)-(5.6) from the window of v_i and the N lagged windows of v_j.

    w(τ_ℓ) = 1 / ‖ṽ_i − ṽ_j(· − τ_ℓ)‖₂ and w̃ = w / Σ w. Where distances vanish (an exact copy) the
    weight is split evenly among the vanishing lags, which is the limit of (5.3)/(5.6). The squared
    distance is expanded as Σṽ_i² − 2 ṽ_i·ṽ_j/(A B) + Σṽ_j² (one matrix-vector product), and recomputed
    directly for rows where the expansion is at rounding level.
    """
    v_i = np.asarray(v_i, dtype=float)
    v_j_lagged = np.asarray(v_j_lagged, dtype=float)
    a = np.max(np.abs(v_i))
    inv_a = 1.0 / a if a > min_speed and a > 0 else 0.0
    b = np.max(np.abs(v_j_lagged), axis=1)
    inv_b = np.where((b > min_speed) & (b > 0), 1.0 / np.where(b > 0, b, 1.0), 0.0)
    sii = float(v_i @ v_i) * inv_a * inv_a
    sjj = np.einsum("ij,ij->i", v_j_lagged, v_j_lagged) * inv_b * inv_b
    sij = (v_j_lagged @ v_i) * inv_a * inv_b
    d2 = sii - 2.0 * sij + sjj
    tiny = d2 <= 1e-9 * max(sii, 1.0)
    if tiny.any():
        vi_n = v_i * inv_a
        d2[tiny] = np.sum((v_j_lagged[tiny] * inv_b[tiny, None] - vi_n[None, :]) ** 2, axis=1)
    dist = np.sqrt(np.maximum(d2, 0.0))
    exact = dist <= 1e-12 * max(np.sqrt(v_i.size), 1.0)
    if exact.any():
        return exact / exact.sum()
    w = 1.0 / dist
    return w / w.sum()


def kl_divergence(p: np.ndarray, q: np.ndarray, floor: float = 1e-300) -> float:
    """λ = Σ_m p(τ_m) log(p(τ_m) / q(τ_m)) of (5.9); zero terms of p contribute 0, q is floored."""
    p = np.asarray(p, dtype=float)
    q = np.maximum(np.asarray(q, dtype=float), floor)
    mask = p > 0
    return float(np.sum(p[mask] * np.log(p[mask] / q[mask])))


def concentration(p: np.ndarray) -> float:
    """C = 1 − min_ℓ P(τ_ℓ) / max_ℓ P(τ_ℓ) (5.11)."""
    return float(1.0 - np.min(p) / np.max(p))


def discrepancy(p_prev: np.ndarray, lag_index: int) -> float:
    """S = −log( P_{k−1}(τ̂_k) / max_ℓ P_{k−1}(τ_ℓ) ) (5.13); τ̂_k given as its index."""
    return float(-np.log(max(p_prev[lag_index], 1e-300) / np.max(p_prev)))


@dataclass(frozen=True)
class CausalityState:
    """The detector's output after one sample, (5.11)-(5.13) (all times in seconds).

    ready is False until Δ+1+N·δτ/δt samples have arrived (until then nothing below is updated).
    """

    ready: bool
    indicator: bool          # R_i,j of (5.12)
    concentration: float     # C of (5.11)
    discrepancy: float       # S of (5.13)
    lag_s: float             # argmax_ℓ P_k(τ_ℓ): the lag phase the history supports (smallest on ties)
    lag_instant_s: float     # τ̂_k = argmax_ℓ w̃_k(τ_ℓ) (5.13), smallest on ties
    weight_max: float        # max_ℓ w̃_k(τ_ℓ), Fig. 5.1's quantity
    kl: float                # λ_k of (5.9)


class CausalityDetector:
    """Causality detector (5.1)-(5.13) for one (vehicle ahead i, broadcaster j) pair, fed at δt.

    Args:
        config: :class:`CausalityConfig`.

    ``update(v_i, v_j)`` takes one sample of each; a missing broadcaster sample (NaN, a lost packet) is
    filled by holding the last value and the distributions are not updated on that tick.
    """

    def __init__(self, config: CausalityConfig | None = None) -> None:
        self.config = config or CausalityConfig()
        c = self.config
        self._span = c.window + 1                      # samples in one window (5.1)
        self._max_lag = c.n_lags * c.lag_step          # samples of j's history needed beyond the window
        self._need = self._span + self._max_lag
        self._cap = 4 * self._need
        self._vi = np.zeros(self._cap)
        self._vj = np.zeros(self._cap)
        self._lag_samples = np.arange(1, c.n_lags + 1) * c.lag_step
        self.reset()

    def reset(self) -> None:
        """Forget all samples and return to the uniform distributions (5.10)."""
        n = self.config.n_lags
        self._len = 0
        self._count = 0
        self._last_vj = np.nan
        self.Q = np.full(n, 1.0 / n)
        self.P = np.full(n, 1.0 / n)
        self.weights = np.full(n, 1.0 / n)
        self.state = CausalityState(False, False, 0.0, 0.0, float("nan"), float("nan"), 1.0 / n, 0.0)

    def reset_history(self) -> None:
        """Return P and Q to (5.10) but keep the buffered samples (used after a configuration change)."""
        n = self.config.n_lags
        self.Q = np.full(n, 1.0 / n)
        self.P = np.full(n, 1.0 / n)

    @property
    def samples(self) -> int:
        """Samples received since the last reset."""
        return self._count

    def _push(self, vi: float, vj: float) -> None:
        if self._len == self._cap:
            keep = self._need
            self._vi[:keep] = self._vi[self._cap - keep:]
            self._vj[:keep] = self._vj[self._cap - keep:]
            self._len = keep
        self._vi[self._len] = vi
        self._vj[self._len] = vj
        self._len += 1
        self._count += 1

    def windows(self) -> tuple[np.ndarray, np.ndarray]:
        """v_i(t_k) of (5.1) and the N windows v_j(t_k − τ_ℓ), shape (N, Δ+1), row ℓ−1 for lag τ_ℓ."""
        end = self._len
        vi = self._vi[end - self._span:end]
        seg = self._vj[end - self._span - self._max_lag:end]     # length Δ+1+maxlag
        allw = sliding_window_view(seg, self._span)               # row r starts r samples into seg
        rows = self._max_lag - self._lag_samples                  # lag L ends L samples before t_k
        return vi, allw[rows]

    def update(self, v_i: float, v_j: float) -> CausalityState:
        """Add one sample and update (5.3)-(5.13); returns the new :class:`CausalityState`."""
        c = self.config
        missing = not np.isfinite(v_j)
        if missing:
            v_j = self._last_vj if np.isfinite(self._last_vj) else 0.0
        else:
            self._last_vj = float(v_j)
        if not np.isfinite(v_i):
            v_i = self._vi[self._len - 1] if self._len else 0.0
        self._push(float(v_i), float(v_j))
        if self._count < self._need or missing:
            return self.state
        vi, vj = self.windows()
        w = lag_weights(vi, vj, c.min_speed_mps)                  # (5.3)-(5.6)
        lag_idx = int(np.argmax(w))                               # τ̂_k, smallest index on ties
        s = discrepancy(self.P, lag_idx)                          # (5.13) with P_{k-1}
        lam = kl_divergence(self.P, w)                            # (5.9) with P_{k-1}
        self.Q = self.Q + c.gamma * lam * w                       # (5.8)
        self.P = self.Q / self.Q.sum()                            # (5.7)
        conc = concentration(self.P)                              # (5.11)
        self.weights = w
        lags = c.lags_s
        self.state = CausalityState(
            ready=True, indicator=bool(conc > c.threshold), concentration=conc, discrepancy=s,
            lag_s=float(lags[int(np.argmax(self.P))]), lag_instant_s=float(lags[lag_idx]),
            weight_max=float(w[lag_idx]), kl=lam)
        return self.state

    def run(self, v_i: np.ndarray, v_j: np.ndarray) -> dict[str, np.ndarray]:
        """Feed whole series through (5.1)-(5.13) (offline use); returns per-sample arrays of every :class:`CausalityState` field."""
        out = {k: [] for k in CausalityState.__dataclass_fields__}
        for a, b in zip(np.asarray(v_i, float), np.asarray(v_j, float)):
            st = self.update(a, b)
            for k in out:
                out[k].append(getattr(st, k))
        return {k: np.asarray(v) for k, v in out.items()}
