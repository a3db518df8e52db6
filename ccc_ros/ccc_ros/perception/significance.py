"""Causality as a significance test against surrogates, with a physically plausible lag (beyond the dissertation).

The dissertation's detector (5.1)-(5.13) flags a link once a lag distribution is concentrated (C > C̄). On
the OpenACC platoons that flags 19 % of pairs taken from different files and misses 38 % of true links (issue
8): concentration says "one lag wins", not "this lag is better than chance". This detector asks the second
question, on accelerations (speed changes carry the information; a steady speed carries none):

1. Every ``eval_every_s`` it takes the last ``window_s`` of v_i (vehicle right ahead) and v_j (broadcaster)
   (all data so far once ``min_window_s`` have arrived: a 20 s window halves the first-detection delay),
   differences them (accelerations), smooths over ``smooth_s`` and normalises them to zero mean and unit
   norm (a_i, a_j). A window in which v_j spans less than ``min_speed_change_mps`` (or v_i less than half
   of it) is *uninformative*: the
   decision is held (a steady leader teaches nothing — neither a link nor its absence).
2. The circular cross-correlation c(s) = Σ_t a_i(t) a_j(t − s mod W) for every shift s (one FFT).
3. Plausible lags: a disturbance travels upstream one vehicle per reaction lag τ while each vehicle keeps a
   spacing s̄, so the lag from j to i is T = n τ with s_j − s_i = n s̄, i.e. T = (s_j − s_i)·τ/s̄. The lag
   band is [lag_per_m[0]·D, lag_per_m[1]·D] ∩ [lag_min_s, lag_max_s] (D = s_j − s_i from the BSM positions);
   on OpenACC τ/s̄ is 0.05-0.09 s/m for every ACC setting (long gaps come with long lags), the default band
   (0.035-0.13 s/m) is wide around that. The band also ends at D/(v + w_min) (v: the vehicle ahead's speed):
   a disturbance that travels upstream at the wave speed w in the road frame reaches a vehicle D behind, driving
   at v, after D/(v + w); congestion waves go upstream (Newell: w = d₀/τ ≥ 0), human reaction delays let them
   drift downstream a little in free flow (w ≈ −3 … 0 m/s at 23 m/s on the road files), so w_min = −2 m/s. On
   the road files this is what separates the true links (T/D ≈ 0.04 s/m at 23 m/s) from unrelated vehicles
   whose best peak lies at 0.07-0.12 s/m. Without a distance (NaN) the band is [lag_min_s, lag_max_s].
4. Statistic: the peak r = max over the band of c; null: the same peak over the band shifted by each
   offset that keeps it ``guard_s`` away from the band and from lag 0 (circularly shifted surrogates of a_j — they keep its spectrum and its events but
   break their timing with a_i). p = (1 + #null ≥ r)/(1 + #null). A test *passes* when p ≤ ``alpha``,
   r ≥ ``min_correlation`` and the speeds agree after the lag: the RMS of v_i(t) − v_j(t − lag) at most
   ``max_speed_mismatch_mps`` and at most ``max_relative_mismatch`` × v_j's standard deviation over the window
   (normalised accelerations carry no amplitude; a nearly steady j cannot explain a swinging i).
5. Decision: causal after ``confirm`` passing tests in a row whose lags agree within ``lag_tolerance_s``;
   not causal again after ``drop_after`` informative tests in a row that fail (a cut-out, a lane change).
   A flagged link is *kept* by a test that supports it more weakly (hysteresis: strong evidence to confirm,
   moderate evidence to keep): p ≤ ``keep_alpha``, r ≥ ``keep_min_correlation``, speed mismatch ≤
   ``keep_max_speed_mismatch_mps`` and a lag within ``keep_lag_tolerance_s`` of the flagged one; such a test
   resets the count of failures. In stop-and-go waves (long, smooth speed swings) the correlation of a true
   link stays at 0.8-0.9 while the surrogate peaks rise with it (p 0.01-0.05), and human followers lag their
   leader's speed by 1.5-3 m/s RMS while a gap opens; both dropped true links that nothing had broken. And
   while a flagged link fails, it fails mostly on r (real traffic: 1604 of 1702 failing tests of flagged road
   links have r < 0.5, OpenACC 556 of 790), often with the peak still significant against its surrogates;
   a lower ``keep_min_correlation`` holds them longer and notices a cut-out later (its trade-off below).
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import Mapping

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view


class SignificanceError(ValueError):
    """An impossible setting of the significance detector."""


@dataclass(frozen=True)
class SignificanceConfig:
    """Settings of :class:`SignificanceDetector` (times in seconds, speeds in m/s).

    Args:
        dt_s: sample time (BSM rate).
        window_s: length of the tested window.
        min_window_s: the first tests run once this much data has arrived (on the shorter window). 20 s
            against 40 s: OpenACC detections within 20 s of the first informative change 15 -> 36 of 62,
            road 1 -> 14 of 44, with min_correlation 0.6 -> 0.5; false positives unchanged (1/62, 3/44).
        eval_every_s: time between tests.
        smooth_s: moving-average length applied to the accelerations.
        min_valid: fraction of samples of both speeds a window needs (lost packets are held).
        min_speed_change_mps: range of v_j within the window below which it is uninformative.
        lag_min_s, lag_max_s: absolute lag bounds.
        lag_per_m: plausible lag per metre of s_j − s_i (τ/s̄ bounds).
        alpha: significance level of one test.
        min_correlation: smallest peak correlation that can pass.
        confirm: passing tests in a row with agreeing lags needed to flag the link.
        lag_tolerance_s: how far two confirming lags may differ.
        drop_after: failing informative tests in a row that clear the flag.
        max_speed_mismatch_mps: largest RMS of v_i(t) − v_j(t − lag) over the window that can pass (vehicles
            of one chain keep the same speed on average: after the lag, i repeats j's speed, not only the
            timing of its changes).
        max_relative_mismatch: that RMS may also be at most this multiple of v_j's own standard deviation over
            the window for a test to pass (∞ switches it off): the correlation of normalised accelerations cannot
            see amplitudes, and a broadcaster whose speed barely moves does not explain a vehicle ahead that
            swings several times as much. The one OpenACC control pair flagged without it (part4, observer 10,
            v_j from part18 at 93 s) passed with v_j's spread 0.26-0.43 m/s against a mismatch of 0.8-1.3 m/s,
            i.e. 2.96-3.16 × (the vehicle ahead's spread 6-8 × v_j's). Over the passing tests of the 106 true
            links (detector alone) the ratio is 0.53 (median), 2.2 (99th percentile) on OpenACC and 0.34, 0.70 on
            the road files. Sweep 2, 2.5, 3 (docs/figures/real_traffic/detector_sweep.py): OpenACC false-positive
            pairs 1 → 0 of 62 for each, nothing else moves.
        guard_s: surrogate shifts keep this far from the tested band and from lag 0 (the accelerations'
            own correlation time is 1-3 s).
        min_distance_m: a sender closer than this to the vehicle ahead (or behind it) has no plausible lag: it
            is that vehicle's own BSM (GNSS and antenna offsets put it a few metres either side) or one beside
            it; the shortest real link is one spacing (≥ 6.5 m at standstill).
        keep_alpha, keep_min_correlation, keep_max_speed_mismatch_mps, keep_lag_tolerance_s: the weaker test
            that keeps a flagged link (step 5; keep_alpha = alpha, keep_min_correlation = min_correlation,
            keep_max_speed_mismatch_mps = max_speed_mismatch_mps and keep_lag_tolerance_s = 0 switch it off).
            Over the 106 real cases (detector alone,
            docs/figures/real_traffic/detector_sweep.py): the fraction of time a true link stays flagged after
            its first flag 0.60 → 0.66 (OpenACC) and 0.33 → 0.56 (road); found, within 20 s and false
            positives unchanged (60/62, 44, 1/62; 42/44, 20, 0/44), false-positive time 0.74 % / 0 % unchanged.
            keep_min_correlation trades holding a true link against noticing a cut-out (stop 17, detector
            sweep with a cut-out spliced into every true link 30 s after its first flag: v_j becomes the
            control's). Time flagged after the first flag (OpenACC / road) and median time to drop the cut-out
            link: 0.5 (default) 0.66 / 0.56, 15 / 10 s; 0.4 0.72 / 0.61, 18 / 16 s; 0.3 0.75 / 0.62, 20 / 18 s;
            0.2 0.77 / 0.63; with keep_lag_tolerance_s 1.0 at 0.3: 0.68 / 0.59, 14 / 16 s. drop_after 20 (at 0.5):
            0.78 / 0.71, 28 / 21 s. Found, within 20 s and false positives unchanged throughout. The default stays
            the confirm threshold: a dropped true link costs attenuation, an unrelated vehicle held 8 s longer on
            the road files costs safety.
        min_wave_speed_mps: slowest wave speed w (upstream positive, road frame) a lag may imply: T ≤ D/(v + w).
            −inf switches the bound off. Sweep over the 106 real cases (−inf, −8, −5, −3, −2, −1, 0): within
            20 s OpenACC 36, 36, 40, 42, 44, 45, 47 of 62, road 14, 20, 20, 20, 20, 20, 20 of 44; road false
            positives 3, 1, 0, 0, 0, 0, 0 of 44; OpenACC 1 of 62 and found 60-61 / 42 throughout.
    """

    dt_s: float = 0.1
    window_s: float = 40.0
    min_window_s: float = 20.0
    eval_every_s: float = 1.0
    smooth_s: float = 1.0
    min_valid: float = 0.8
    min_speed_change_mps: float = 1.0
    lag_min_s: float = 0.3
    lag_max_s: float = 15.0
    lag_per_m: tuple[float, float] = (0.035, 0.13)
    alpha: float = 0.001
    min_correlation: float = 0.5
    confirm: int = 3
    lag_tolerance_s: float = 1.0
    drop_after: int = 10
    guard_s: float = 3.0
    max_speed_mismatch_mps: float = 1.5
    max_relative_mismatch: float = 2.5
    min_wave_speed_mps: float = -2.0
    min_distance_m: float = 3.0
    keep_alpha: float = 0.05
    keep_max_speed_mismatch_mps: float = 3.0
    keep_lag_tolerance_s: float = 3.0
    keep_min_correlation: float = 0.5

    def __post_init__(self) -> None:
        for name in ("dt_s", "window_s", "min_window_s", "eval_every_s", "smooth_s", "lag_max_s", "lag_tolerance_s"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise SignificanceError(f"{name}: {v!r} must be a finite number > 0")
        if not 0 <= self.lag_min_s < self.lag_max_s:
            raise SignificanceError(f"lag_min_s: {self.lag_min_s} must lie in [0, lag_max_s = {self.lag_max_s})")
        if self.lag_max_s + 2 * self.guard_s > 0.75 * self.window_s:
            raise SignificanceError(f"lag_max_s: {self.lag_max_s} leaves too few surrogate shifts in a window of "
                                    f"{self.window_s} s: need lag_max_s + 2 guard_s <= 0.75 window_s")
        lo, hi = self.lag_per_m
        if not 0 <= lo < hi:
            raise SignificanceError(f"lag_per_m: {self.lag_per_m} must be (low, high) with 0 <= low < high")
        if not (math.isfinite(self.min_distance_m) and self.min_distance_m >= 0):
            raise SignificanceError(f"min_distance_m: {self.min_distance_m!r} must be a finite number >= 0")
        if math.isnan(self.min_wave_speed_mps) or self.min_wave_speed_mps == math.inf:
            raise SignificanceError(f"min_wave_speed_mps: {self.min_wave_speed_mps!r} must be a number or -inf")
        if not (isinstance(self.max_relative_mismatch, (int, float)) and self.max_relative_mismatch > 0
                and not math.isnan(self.max_relative_mismatch)):
            raise SignificanceError(f"max_relative_mismatch: {self.max_relative_mismatch!r} must be a number > 0 "
                                    f"(inf switches it off)")
        if not 0 < self.alpha < 1:
            raise SignificanceError(f"alpha: {self.alpha} must lie in (0, 1)")
        if not self.alpha <= self.keep_alpha < 1:
            raise SignificanceError(f"keep_alpha: {self.keep_alpha} must lie in [alpha = {self.alpha}, 1): keeping a "
                                    f"link needs no more evidence than confirming it")
        if not self.keep_max_speed_mismatch_mps >= self.max_speed_mismatch_mps:
            raise SignificanceError(f"keep_max_speed_mismatch_mps: {self.keep_max_speed_mismatch_mps} must be >= "
                                    f"max_speed_mismatch_mps = {self.max_speed_mismatch_mps}")
        if not (math.isfinite(self.keep_lag_tolerance_s) and self.keep_lag_tolerance_s >= 0):
            raise SignificanceError(f"keep_lag_tolerance_s: {self.keep_lag_tolerance_s!r} must be a finite number >= 0")
        if not -1 <= self.keep_min_correlation <= self.min_correlation:
            raise SignificanceError(f"keep_min_correlation: {self.keep_min_correlation!r} must lie in [-1, "
                                    f"min_correlation = {self.min_correlation}]: keeping a link needs no more "
                                    f"evidence than confirming it")
        if not -1 <= self.min_correlation < 1:
            raise SignificanceError(f"min_correlation: {self.min_correlation} must lie in [-1, 1)")
        if not 0 < self.min_valid <= 1:
            raise SignificanceError(f"min_valid: {self.min_valid} must lie in (0, 1]")
        for name in ("confirm", "drop_after"):
            if int(getattr(self, name)) < 1:
                raise SignificanceError(f"{name}: {getattr(self, name)} must be >= 1")

    @property
    def samples(self) -> int:
        """W: samples per window."""
        return int(round(self.window_s / self.dt_s))


@dataclass
class SignificanceState:
    """The detector's output after one sample (same fields as the dissertation's state where they mean the same)."""

    ready: bool = False            # at least one test was made
    indicator: bool = False        # the link is flagged
    informative: bool = False      # the last test window carried a speed change
    lag_s: float = math.nan        # lag of the flagged link (median of the confirming tests) [s]
    correlation: float = math.nan  # peak r of the last test
    p_value: float = math.nan      # p of the last test
    concentration: float = math.nan   # 1 − p (kept for the report's concentration column)
    discrepancy: float = 0.0       # |lag of the last passing test − flagged lag| / (2 lag_tolerance): > 0.5 disagrees
    speed_mismatch: float = math.nan   # RMS of v_i(t) − v_j(t − lag) of the last test [m/s]
    relative_mismatch: float = math.nan   # that RMS / the standard deviation of v_j over the window
    tests: int = 0
    passes: int = 0
    kept: int = 0                  # failing tests that still supported the flagged link (step 5)


def circular_xcorr(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """c(s) = Σ_t a(t) b(t − s mod W) for s = 0..W−1 (FFT)."""
    n = len(a)
    return np.fft.irfft(np.fft.rfft(a) * np.conj(np.fft.rfft(b)), n)


def normalised_acceleration(v: np.ndarray, dt: float, smooth: int) -> np.ndarray | None:
    """Zero-mean, unit-norm smoothed first difference of a speed window; None if it is flat."""
    a = np.diff(v) / dt
    if smooth > 1:
        a = np.convolve(a, np.ones(smooth) / smooth, mode="same")
    a = a - a.mean()
    norm = float(np.linalg.norm(a))
    return a / norm if norm > 1e-9 else None


def lag_band(distance_m: float, cfg: SignificanceConfig, speed_mps: float = math.nan) -> tuple[float, float]:
    """Plausible lags [s] for a broadcaster ``distance_m`` ahead of the vehicle right ahead (step 3).

    A distance below ``min_distance_m`` (including ≤ 0) gives an empty band (lo > hi). With the speed of the
    vehicle ahead, also T ≤ D / (v + w_min): a disturbance that travels upstream at the
    wave speed w (road frame) reaches a vehicle D behind, driving at v, after D / (v + w).
    """
    lo, hi = cfg.lag_min_s, cfg.lag_max_s
    if math.isfinite(distance_m) and distance_m < cfg.min_distance_m:
        return lo, lo - cfg.dt_s                 # the vehicle ahead itself, or beside / behind it: no lag
    if math.isfinite(distance_m):
        lo = max(lo, cfg.lag_per_m[0] * distance_m)
        hi = min(hi, cfg.lag_per_m[1] * distance_m)
        if math.isfinite(speed_mps) and speed_mps + cfg.min_wave_speed_mps > 0:
            hi = min(hi, distance_m / (speed_mps + cfg.min_wave_speed_mps))
    return lo, hi


def surrogate_test(a_i: np.ndarray, a_j: np.ndarray, band: tuple[int, int], guard: int,
                   min_surrogates: int = 20) -> tuple[float, int, float]:
    """(peak r, its lag in samples, p) of steps 2-4 for normalised windows and a lag band in samples.

    The surrogate bands are the tested band shifted so that they start more than ``guard`` samples after
    its end and end more than ``guard`` samples before the window wraps to lag 0; with fewer than
    ``min_surrogates`` of them the test cannot pass (p = 1).
    """
    c = circular_xcorr(a_i, a_j)
    w = len(c)
    lo, hi = band
    width = hi - lo + 1
    peak_lag = lo + int(np.argmax(c[lo:hi + 1]))
    r = float(c[peak_lag])
    starts = np.arange(hi + guard + 1, w - guard - width + 1)
    if len(starts) < min_surrogates:
        return r, peak_lag, 1.0
    null = sliding_window_view(c, width)[starts].max(axis=1)
    # the surrogate peaks overlap (neighbouring shifts share most of their band): too few and too
    # dependent for an empirical tail at 1 %; their mean and spread give a Gaussian tail instead
    sd = float(null.std())
    z = (r - float(null.mean())) / max(sd, 1e-6)
    p = 0.5 * math.erfc(z / math.sqrt(2.0))
    return r, peak_lag, p


class SignificanceDetector:
    """Per (vehicle ahead i, broadcaster j) pair, fed at δt: ``update(v_i, v_j, distance)``.

    ``distance`` is s_j − s_i [m] (NaN when unknown); a NaN speed is a lost sample (held for the test).
    """

    def __init__(self, config: SignificanceConfig | None = None) -> None:
        self.config = config or SignificanceConfig()
        self.reset()

    def reset(self) -> None:
        """Forget everything (a new pair)."""
        w = self.config.samples + 1
        self._vi: deque = deque(maxlen=w)
        self._vj: deque = deque(maxlen=w)
        self._d: deque = deque(maxlen=w)
        self._since_test = 0
        self._lags: deque = deque(maxlen=self.config.confirm)
        self._fails = 0
        self.state = SignificanceState()

    def reset_history(self) -> None:
        """Drop the decision but keep the data (a configuration change)."""
        self._lags.clear()
        self._fails = 0
        self.state = SignificanceState(ready=self.state.ready)

    def update(self, v_i: float, v_j: float, distance_m: float = math.nan) -> SignificanceState:
        cfg = self.config
        self._vi.append(float(v_i))
        self._vj.append(float(v_j))
        self._d.append(float(distance_m))
        self._since_test += 1
        every = max(1, int(round(cfg.eval_every_s / cfg.dt_s)))
        first = int(round(min(cfg.min_window_s, cfg.window_s) / cfg.dt_s)) + 1
        if len(self._vi) >= first and self._since_test >= every:
            self._since_test = 0
            self._test()
        return self.state

    def _test(self) -> None:
        cfg = self.config
        st = self.state
        vi = np.asarray(self._vi, float)
        vj = np.asarray(self._vj, float)
        ok = np.isfinite(vi) & np.isfinite(vj)
        if ok.mean() < cfg.min_valid:
            st.informative = False
            return
        vi, vj = hold_previous(vi), hold_previous(vj)
        # both ends must have moved: j's change, and (half as much) the vehicle ahead's response
        st.informative = (float(np.ptp(vj)) >= cfg.min_speed_change_mps
                          and float(np.ptp(vi)) >= 0.5 * cfg.min_speed_change_mps)
        if not st.informative:
            return
        smooth = max(1, int(round(cfg.smooth_s / cfg.dt_s)))
        a_i = normalised_acceleration(vi, cfg.dt_s, smooth)
        a_j = normalised_acceleration(vj, cfg.dt_s, smooth)
        if a_i is None or a_j is None:
            st.informative = False
            return
        d = np.asarray(self._d, float)
        d = float(np.nanmedian(d)) if np.isfinite(d).any() else math.nan
        lo_s, hi_s = lag_band(d, cfg, float(np.median(vi)))
        lo, hi = int(math.ceil(lo_s / cfg.dt_s - 1e-9)), int(math.floor(hi_s / cfg.dt_s + 1e-9))
        st.ready = True
        st.tests += 1
        if hi < lo:                              # no plausible lag at this distance (too close for any lag)
            r, lag, p = math.nan, 0, 1.0
        else:
            r, lag, p = surrogate_test(a_i, a_j, (lo, hi), int(round(cfg.guard_s / cfg.dt_s)))
        st.correlation, st.p_value, st.concentration = r, p, 1.0 - p
        mismatch = float(np.sqrt(np.mean((vi[lag:] - vj[:len(vj) - lag]) ** 2))) if lag > 0 else math.inf
        st.speed_mismatch = mismatch
        st.relative_mismatch = mismatch / max(float(np.std(vj)), 1e-9)
        passed = (p <= cfg.alpha and r >= cfg.min_correlation and mismatch <= cfg.max_speed_mismatch_mps
                  and st.relative_mismatch <= cfg.max_relative_mismatch)
        lag_s = lag * cfg.dt_s
        if passed:
            st.passes += 1
            self._fails = 0
            if self._lags and abs(lag_s - self._lags[-1]) > cfg.lag_tolerance_s:
                self._lags.clear()
            self._lags.append(lag_s)
            if st.indicator:
                st.discrepancy = 0.5 * abs(lag_s - st.lag_s) / cfg.lag_tolerance_s
            if len(self._lags) >= cfg.confirm and not st.indicator:
                st.indicator = True
                st.lag_s = float(np.median(self._lags))
                st.discrepancy = 0.0
        elif (st.indicator and p <= cfg.keep_alpha and r >= cfg.keep_min_correlation
              and mismatch <= cfg.keep_max_speed_mismatch_mps
              and abs(lag_s - st.lag_s) <= cfg.keep_lag_tolerance_s + 1e-9):
            st.kept += 1                          # weaker, but still the same link: keep it
            self._fails = 0
        else:
            self._fails += 1
            self._lags.clear()
            if st.indicator and self._fails >= cfg.drop_after:
                st.indicator = False
                st.lag_s = math.nan


def hold_previous(x: np.ndarray) -> np.ndarray:
    """Fill NaNs by holding the previous finite value (the first finite value backwards); nothing finite: the
    copy unchanged (all NaN, for the caller's finiteness check)."""
    x = x.copy()
    bad = ~np.isfinite(x)
    if not bad.any() or bad.all():
        return x
    idx = np.where(~bad, np.arange(len(x)), 0)
    np.maximum.accumulate(idx, out=idx)
    x = x[idx]
    first = int(np.flatnonzero(~bad)[0])
    x[:first] = x[first]
    return x


class RelayedCausality:
    """Causality relayed along the broadcasters (beyond the dissertation, issue 8: fuse several broadcasters).

    A broadcaster j is causal for the vehicle right ahead i if it is causal for a broadcaster k between them
    (the same significance test on the two BSM speeds, v_k against v_j, at the distance s_j − s_k their BSMs
    give) and k is causal for i, directly or relayed in turn; the lag is the sum of the two. A speed change
    travels up the chain car by car, and string-unstable traffic reshapes it on the way (the followers' swings
    grow), so the direct test of a far broadcaster fails where every short link of the chain passes: over the
    OpenACC platoons with every car ahead broadcasting, a far broadcaster's direct link stayed flagged 9-30 %
    of the time after its first flag on part4 (n = 5-8) while the links of n = 1-3 stayed 100 % (detector
    alone, docs/perception.md §6).

    Each broadcaster is tested against its ``neighbours`` nearest broadcasters behind it (closer to i; two, so
    that one silent relay does not cut the chain). A pair is dropped when it is no longer one of those (a
    broadcaster appeared in between, or one was forgotten).
    """

    def __init__(self, config: SignificanceConfig | None = None, neighbours: int = 2) -> None:
        if int(neighbours) < 1:
            raise SignificanceError(f"neighbours: {neighbours!r} must be >= 1")
        self.config = config or SignificanceConfig()
        self.neighbours = int(neighbours)
        self.pairs: dict[tuple, SignificanceDetector] = {}    # (far, near) → detector of v_near against v_far
        self._distance: dict = {}                              # latest finite s_j − s_i per broadcaster
        self.order: list = []                                  # broadcasters with a distance, nearest first

    def update(self, samples: Mapping) -> None:
        """One tick: ``samples`` {id: (s_j − s_i [m], v_j [m/s])} for every tracked broadcaster (NaN = lost)."""
        for sid, (d, _) in samples.items():
            if math.isfinite(d):
                self._distance[sid] = float(d)
        self.order = sorted((s for s in samples if s in self._distance), key=self._distance.__getitem__)
        wanted = set()
        for idx, far in enumerate(self.order):
            d_far, v_far = samples[far]
            for near in self._behind(idx):
                d_near, v_near = samples[near]
                det = self.pairs.get((far, near))
                if det is None:
                    det = self.pairs[(far, near)] = SignificanceDetector(self.config)
                det.update(v_near, v_far, d_far - d_near)
                wanted.add((far, near))
        for key in set(self.pairs) - wanted:
            del self.pairs[key]

    def _behind(self, idx: int) -> list:
        """The ``neighbours`` broadcasters nearest behind ``order[idx]`` (closer to i), nearest to i first."""
        return self.order[max(0, idx - self.neighbours):idx]

    def forget(self, sender) -> None:
        """A broadcaster is gone (the pipeline calls this on its timeout): its pairs and its place."""
        self._distance.pop(sender, None)
        self.order = [s for s in self.order if s != sender]
        for key in [k for k in self.pairs if sender in k]:
            del self.pairs[key]

    def resolve(self, direct: Mapping) -> dict:
        """{id: (causal, lag [s], relay id or None)} from the direct decisions ``direct`` {id: (flag, lag)}.

        Nearest first, so a relay's own decision (direct or relayed) is known when the broadcaster behind it
        asks; a broadcaster without a known distance keeps its direct decision.
        """
        out = {sid: (bool(flag), float(lag), None) for sid, (flag, lag) in direct.items()}
        for idx, far in enumerate(self.order):
            if far not in out or out[far][0]:
                continue
            for near in reversed(self._behind(idx)):  # the one closest to j first
                det = self.pairs.get((far, near))
                relay = out.get(near)
                if det is not None and det.state.indicator and relay is not None and relay[0]:
                    out[far] = (True, det.state.lag_s + relay[1], near)
                    break
        return out
