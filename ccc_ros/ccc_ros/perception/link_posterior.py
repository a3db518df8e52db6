"""Link length as a posterior over integers, with a platoon spacing learned from radar and BSMs (beyond the paper).

(5.26) divides the distance s_j − s_i by an assumed spacing l_av + H_av(v) and rounds. Theorem 13 says why
that fails on real traffic: the ratio must be within 1 ± 1/(2n) of the true average spacing, and real
platoons keep spacings 0.9-1.6 × H_av (the ACC time-gap setting; issue 8). Calibrating to the observer's own
radar gap helps when the observer drives like the others, and hurts when it does not. This estimator makes
the uncertainty explicit (a hierarchical model):

* every vehicle m of the traffic around keeps a spacing  κ_p e^{ε_m} (l_av + H_av(v))  at speed v, with a
  traffic-wide scale log κ_p ~ N(μ_κ, σ_between²) (the population is H_av, §5.4) and a per-vehicle
  deviation ε_m ~ N(0, σ_within²);
* the observer's radar spacing (gap + length of the vehicle ahead) is one such vehicle: its forgetting mean
  of log(spacing/(l_av + H_av)) over quasi-steady samples, m_0, has likelihood N(m_0; log κ_p, σ_within² + σ_obs²);
* a broadcaster j at distance D_j = s_j − s_i has n_j vehicles' spacings in between: the forgetting mean of
  log(D_j/(l_av + H_av(v̄))), L_j, has likelihood N(L_j; log n_j + log κ_p, σ_within²/n_j + σ_obs²);
* several broadcasters fuse: sorted by distance, the segments between consecutive ones hold m_k ≥ 1
  vehicles each, every segment's length is an independent sum of m_k spacings and n of the k-th broadcaster
  is m_1 + … + m_k. κ_p is shared by the observer and every segment, so two broadcasters one car apart pin
  κ_p whatever the observer's own gap;
* a segment holds m vehicles with prior probability p (1 − p)^(m−1) if every vehicle broadcasts with
  probability p (geometric, truncated at n_max; p = 0 is uniform on 1..n_max). κ and the m_k trade off (κ/2
  with twice the cars explains every segment), and a sum of m spacings spreads only σ_within/√m: with the
  uniform prior each segment of a long chain favours more cars by that narrower likelihood (×1.35 per
  segment at m = 1 → 2), so with many broadcasters the fusion drifts to many silent cars (the virtual truck
  behind long_setting_dynamic_part18, 9 broadcasters one car apart: none of 20 convergences right). A fixed
  p = 0.35 fixes that but pulls a single broadcaster's n down (106 real cases, truck view, road: 31 → 20 of
  44 right). So p is learnt (``penetration_prior_mean``, default 0.1): a Beta(1, 9) prior on p = 0, 0.1, …,
  0.9, summed out jointly with κ. One broadcaster is one segment and teaches nothing about p (the answer is
  the uniform prior's); a chain of broadcasters one car apart is evidence of a high p;
* the segment between two broadcasters is its own time average over the ticks where both are heard and
  quasi-steady (:meth:`PlatoonSpacing.observe_senders`), not the difference of their two averages, which
  cover different moments (docs/perception.md §6).

The posterior p(n_j | everything) = Σ_{p,κ} p(p, κ | all) p(n_j | p, κ, all) on a grid of (p, log κ). ``n_hat`` is its argmax and ``probability`` its mass. Link-length convention as in (5.14): n = i − j.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .link_length import EmpiricalRangePolicy, population_spacing


class LinkPosteriorError(ValueError):
    """An impossible setting of the link-length posterior."""


@dataclass(frozen=True)
class LinkPosteriorConfig:
    """Settings (log-scale spreads are natural-log standard deviations).

    Args:
        n_max: largest link length considered.
        l_av_m: vehicle length in the spacing l_av + H_av(v).
        mu_kappa, sigma_between: prior of the traffic's log spacing scale around H_av. σ_between 0.2 (was
            0.35, stop 17): the ten real files' traffic scales (median over every radar pair of a file) lie at
            log κ −0.21 … +0.20, RMS 0.151 about H_av. At 0.35 a chain of broadcasters one car apart could halve
            κ and double every segment's count (the √m-narrower likelihood of more cars, below) at little prior
            cost: the CCC truck behind long_setting_dynamic_part18 counted 2 of 8 broadcasters right, 8 of 8 at
            0.2. Report regenerated both ways (0.35 → 0.2): chains, truck view (learnt prior), OpenACC 15 → 21
            of 21, road 19 → 20 of 32; one broadcaster, final n right OpenACC / road: 42 → 43 / 23 → 23, with
            j + 1 heard 49 → 46 / 27 → 29, truck view 34 → 34 / 29 → 29. A split normal (0.35 above H_av,
            0.2 below) fixed the chains too but cost the truck view 34 → 30 / 29 → 24: most real traffic sits
            below H_av, and a prior skewed upwards pulls κ the wrong way when the broadcasters alone set it.
        sigma_within: spread of one vehicle's spacing around the traffic's.
        sigma_obs: spread of the time-averaged observations (speed changes, sensor noise).
        memory_s: time constant of the forgetting means [s].
        refresh_s: the chain posterior is recomputed at most this often while the same broadcasters make it
            up in the same order (a new one, a lost one, a new order or the observer's own sample appearing
            recompute at once). The means move on the 100 s memory, and with every car of a platoon causal
            the learnt posterior costs ≈ 10-18 ms per computation (benchmark ``posterior_chain_cost``); 0
            recomputes on every change.
        dt_s: sample time [s].
        min_speed_mps: samples below this speed are not used (standstill spacings follow other rules).
        max_rel_speed_mps: samples with a larger speed difference between the two ends are not used
            (the spacing is in transit).
        grid: number of log κ grid points over μ_κ ± 5 σ_between.
        own_gap_is_traffic: the observer's radar spacing is one sample of the traffic (a human or ACC
            follower, as in the real-traffic files). False for an observer whose gap follows its own range
            policy — the CCC truck — which then learns the spacing scale from its broadcasters alone.
        penetration: a fixed prior probability p that a vehicle broadcasts (the segment prior above; 0 for the
            uniform prior on 1..n_max), used when :attr:`prior_mean` is 0.
        penetration_prior_mean: > 0 makes p unknown: a Beta(1, 1/mean − 1) prior on the grid
            ``penetration_grid`` (p = 0 is the uniform prior), learnt jointly with κ from the broadcasters heard;
            0 keeps p fixed at ``penetration``. None (the default) is resolved by :attr:`prior_mean`, the one
            place that does: ``DEFAULT_PENETRATION_PRIOR_MEAN`` (0.1) unless ``penetration`` is fixed > 0, then
            0. Both > 0 is an error.
    """

    DEFAULT_PENETRATION_PRIOR_MEAN = 0.1

    n_max: int = 8
    l_av_m: float = 4.5
    mu_kappa: float = 0.0
    sigma_between: float = 0.2
    sigma_within: float = 0.15
    sigma_obs: float = 0.05
    memory_s: float = 100.0
    dt_s: float = 0.1
    min_speed_mps: float = 2.0
    max_rel_speed_mps: float = 1.0
    grid: int = 401
    refresh_s: float = 1.0
    own_gap_is_traffic: bool = True
    penetration: float = 0.0
    penetration_prior_mean: float | None = None

    def __post_init__(self) -> None:
        if int(self.n_max) < 1:
            raise LinkPosteriorError(f"n_max: {self.n_max} must be >= 1")
        for name in ("l_av_m", "sigma_between", "sigma_within", "sigma_obs", "memory_s", "dt_s"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise LinkPosteriorError(f"{name}: {v!r} must be a finite number > 0")
        if not math.isfinite(self.mu_kappa):
            raise LinkPosteriorError(f"mu_kappa: {self.mu_kappa!r} must be finite")
        if not (isinstance(self.refresh_s, (int, float)) and math.isfinite(self.refresh_s) and self.refresh_s >= 0):
            raise LinkPosteriorError(f"refresh_s: {self.refresh_s!r} must be a finite number >= 0")
        if self.grid < 11:
            raise LinkPosteriorError(f"grid: {self.grid} must be >= 11")
        if not (isinstance(self.penetration, (int, float)) and 0 <= self.penetration < 1):
            raise LinkPosteriorError(f"penetration: {self.penetration!r} must lie in [0, 1)")
        pm = self.penetration_prior_mean
        if pm is not None and (isinstance(pm, bool) or not (isinstance(pm, (int, float)) and 0 <= pm < 1)):
            raise LinkPosteriorError(f"penetration_prior_mean: {pm!r} must lie in [0, 1)")
        if pm is not None and pm > 0 and self.penetration > 0:
            raise LinkPosteriorError(f"penetration_prior_mean: {pm!r} (p learnt) and penetration: "
                                     f"{self.penetration!r} (p fixed) exclude each other; set one of them")

    @property
    def prior_mean(self) -> float:
        """The penetration prior mean in use: ``penetration_prior_mean`` as given, or, when it is None, the
        default (``DEFAULT_PENETRATION_PRIOR_MEAN``) unless ``penetration`` fixes p (then 0). Resolved here and
        not stored in the field, so that ``dataclasses.replace(config, penetration=0.35)`` of a default config
        fixes p instead of failing on a prior mean the user never set."""
        if self.penetration_prior_mean is not None:
            return float(self.penetration_prior_mean)
        return 0.0 if self.penetration > 0 else self.DEFAULT_PENETRATION_PRIOR_MEAN

    @property
    def penetration_grid(self) -> np.ndarray:
        """The values of p the segment prior is evaluated at: the fixed ``penetration``, or 0, 0.1, …, 0.9
        when p is learnt (every point multiplies the cost of the chain)."""
        if self.prior_mean > 0:
            return np.round(np.arange(0.0, 0.9 + 1e-9, 0.1), 2)
        return np.array([float(self.penetration)])

    @property
    def penetration_log_prior(self) -> np.ndarray:
        """log prior of each p of :attr:`penetration_grid` (normalised): Beta(1, b) with b = 1/mean − 1, i.e.
        ∝ (1 − p)^(b − 1); a single 0 for a fixed p."""
        if self.prior_mean > 0:
            b = 1.0 / self.prior_mean - 1.0
            from scipy.special import logsumexp   # here: the planner imports this module only for its config
            lw = (b - 1.0) * np.log1p(-self.penetration_grid)
            return lw - logsumexp(lw)
        return np.zeros(1)

    @property
    def segment_prior(self) -> np.ndarray:
        """p(m) for m = 1..n_max vehicles in one segment given p, one row per p of :attr:`penetration_grid`:
        geometric p (1 − p)^(m − 1) truncated at n_max (uniform for p = 0)."""
        q = 1.0 - self.penetration_grid[:, None]
        p = np.power(q, np.arange(int(self.n_max))[None, :])
        return p / p.sum(axis=1, keepdims=True)

    @property
    def refresh_ticks(self) -> int:
        return int(round(self.refresh_s / self.dt_s))

    @property
    def forgetting(self) -> float:
        return math.exp(-self.dt_s / self.memory_s)

    def quasi_steady(self, v_a, v_b):
        """Whether a spacing between two vehicles at speeds ``v_a`` and ``v_b`` is a steady sample (scalars or
        arrays): both finite, both at least ``min_speed_mps``, at most ``max_rel_speed_mps`` apart."""
        if isinstance(v_a, float) and isinstance(v_b, float):      # the per-sample path: no array overhead
            return (math.isfinite(v_a) and math.isfinite(v_b) and min(v_a, v_b) >= self.min_speed_mps
                    and abs(v_a - v_b) <= self.max_rel_speed_mps)
        a, b = np.asarray(v_a, float), np.asarray(v_b, float)
        with np.errstate(invalid="ignore"):
            ok = (np.isfinite(a) & np.isfinite(b) & (np.minimum(a, b) >= self.min_speed_mps)
                  & (np.abs(a - b) <= self.max_rel_speed_mps))
        return bool(ok) if ok.ndim == 0 else ok


class _ForgettingMean:
    """Exponentially forgetting mean of one log-ratio series."""

    def __init__(self, forgetting: float) -> None:
        self.f = forgetting
        self.w = 0.0
        self.s = 0.0

    def add(self, x: float) -> None:
        self.w = self.f * self.w + 1.0
        self.s = self.f * self.s + x

    @property
    def mean(self) -> float:
        return self.s / self.w if self.w > 0 else math.nan


class PlatoonSpacing:
    """The shared spacing model: the observer's radar spacing and every broadcaster's distance ratio.

    Args:
        config: :class:`LinkPosteriorConfig`.
        h_av: the population's average range policy (§5.4's H_av by default).

    A segment between two broadcasters without an average over common ticks (a new pair, or never both
    quasi-steady) is the difference of their own averages with ``FALLBACK_SCALE`` × σ_obs, and no information
    below ``FALLBACK_MIN_RATIO`` spacings: OpenACC part4 with every car broadcasting, a broadcaster reset by a
    discrepancy came back with a one-sample average below the one ahead of it, the segment of ~0 spacings
    pulled κ to 0.17 and every n̂ to n_max at the last second of the file.
    """

    FALLBACK_SCALE = 3.0
    FALLBACK_MIN_RATIO = 0.5

    def __init__(self, config: LinkPosteriorConfig | None = None, h_av: Callable | None = None) -> None:
        self.config = config or LinkPosteriorConfig()
        self.h_av = h_av if h_av is not None else EmpiricalRangePolicy()
        c = self.config
        self.log_kappa = c.mu_kappa + np.linspace(-5, 5, c.grid) * c.sigma_between
        self.log_prior = -0.5 * ((self.log_kappa - c.mu_kappa) / c.sigma_between) ** 2
        self.n = np.arange(1, int(c.n_max) + 1)
        self._m_prior = c.segment_prior                      # (p grid) × (m = 1..n_max)
        self._p_log_prior = c.penetration_log_prior[:, None]  # (p grid) × 1
        self._own = _ForgettingMean(c.forgetting)
        self._senders: dict[object, _ForgettingMean] = {}
        self._pairs: dict[tuple, _ForgettingMean] = {}    # (nearer, farther) → the segment between them
        self._last_d: dict[object, float] = {}              # each sender's latest distance (the road order)
        self.active: set | None = None     # None: every sender takes part; else only these (and the one asked)
        self._cache: tuple | None = None   # (inputs, tick, result) of the last _chain
        self._ticks = 0                    # observe_senders calls (the pipeline's ticks)

    def spacing(self, v: float) -> float:
        """Population spacing l_av + H_av(v) [m]."""
        return population_spacing(v, self.config.l_av_m, self.h_av)

    def observe_own(self, gap_m: float, ahead_length_m: float, ahead_speed: float, own_speed: float) -> None:
        """One radar sample: gap to the vehicle ahead, its length, its speed and the observer's speed (ignored
        unless ``own_gap_is_traffic``)."""
        if (self.config.own_gap_is_traffic and math.isfinite(gap_m) and gap_m > 0
                and self.config.quasi_steady(ahead_speed, own_speed)):
            self._own.add(math.log((gap_m + ahead_length_m) / self.spacing(ahead_speed)))

    def observe_sender(self, sender, distance_m: float, v_j: float, v_i: float) -> None:
        """One broadcaster sample: D = s_j − s_i [m] and the speeds at both ends."""
        self.observe_senders({sender: (distance_m, v_j)}, v_i)

    def observe_senders(self, samples, v_i: float) -> None:
        """One tick of broadcaster samples {sender: (D = s_j − s_i [m], v_j)} and the speed v_i of the vehicle
        ahead: each sender's ratio D/(l_av + H_av(v̄)), and for every two senders heard at the same tick the
        ratio of the segment between them, (D_b − D_a)/(l_av + H_av((v_a + v_b)/2)), averaged over the ticks
        where both ends of that segment are quasi-steady. A segment taken as the difference of two averages
        mixes different times — in a string-unstable platoon the far broadcasters' speeds match v_i at other
        moments than the near ones' — and the chain's order and segments go wrong (OpenACC part4: a
        broadcaster's mean ratio passed the one ahead of it)."""
        self._ticks += 1
        heard = {}
        for sid, (d, vj) in samples.items():
            d, vj = float(d), float(vj)
            if math.isfinite(d) and d > 0 and math.isfinite(vj):
                heard[sid] = (d, vj)
                self._last_d[sid] = d
                self._add(self._senders, sid, d, vj, v_i)
        order = sorted(heard, key=lambda sid: heard[sid][0])
        for k, a in enumerate(order):
            for b in order[k + 1:]:
                if (b, a) in self._pairs:             # the two swapped places: that segment starts again
                    del self._pairs[(b, a)]
                self._add(self._pairs, (a, b), heard[b][0] - heard[a][0], heard[b][1], heard[a][1])

    def _add(self, store: dict, key, distance_m: float, v_far: float, v_near: float) -> None:
        """One quasi-steady sample of log(distance/(l_av + H_av(v̄))) into ``store[key]``."""
        if distance_m > 0 and self.config.quasi_steady(v_far, v_near):
            m = store.get(key)
            if m is None:
                m = store[key] = _ForgettingMean(self.config.forgetting)
            m.add(math.log(distance_m / self.spacing(0.5 * (v_far + v_near))))

    def forget(self, sender) -> None:
        """Drop a broadcaster (it left, or its link was reset)."""
        self._senders.pop(sender, None)
        self._last_d.pop(sender, None)
        for key in [k for k in self._pairs if sender in k]:
            del self._pairs[key]
        if self.active is not None:
            self.active.discard(sender)

    def has(self, sender) -> bool:
        return sender in self._senders

    def _segment_loglik(self, ratio: float, scale: float) -> np.ndarray:
        """log N(log ratio; log m + log κ, σ_w²/m + σ) on the (κ grid) × (m = 1..n_max) table; ``scale`` (≥ 1)
        inflates the observation spread of a difference of two distances."""
        c = self.config
        var = c.sigma_within ** 2 / self.n + (c.sigma_obs * scale) ** 2
        r = math.log(ratio) - np.log(self.n)[None, :] - self.log_kappa[:, None]
        return -0.5 * r ** 2 / var[None, :] - 0.5 * np.log(var)[None, :]

    def _chain(self, include=None) -> tuple[list, np.ndarray, np.ndarray, list[np.ndarray]]:
        """Broadcasters sorted by distance, log (p, κ) posterior ((p grid) × (κ grid)), the flat indices of the
        (p, κ) pairs that carry weight, and per broadcaster p(n | p, κ) at those pairs (pairs × n_max).

        The distance to the nearest broadcaster spans m_1 spacings, the next one m_1 + m_2, …: the segments
        between consecutive broadcasters are independent sums of m_k ≥ 1 vehicles' spacings given p and κ, so
        n of the k-th broadcaster is m_1 + … + m_k (a convolution) and every segment informs κ and p.
        Two passes: the evidence of every segment first (a matrix product per segment), then the convolution
        only where the joint posterior is within e^-25 of its peak. The result is kept until an input changes
        (the pipeline asks once per broadcaster and tick, and 40 s of replay at a link's activation).
        """
        c = self.config
        m0 = self._own.mean
        used = [(self._last_d.get(sid, math.exp(m.mean)), math.exp(m.mean), sid) for sid, m in self._senders.items()
                if math.isfinite(m.mean) and (self.active is None or sid in self.active or sid == include)]
        used.sort(key=lambda x: x[0])                 # in road order (the latest distances)
        segs, prev, prev_ratio = [], None, 0.0        # (ratio, observation-spread scale); None: no information
        for _, ratio, sid in used:                    # the first segment from the car ahead, then between
            pair = self._pairs.get((prev, sid)) if prev is not None else None      # consecutive broadcasters
            if prev is None:
                segs.append((ratio, 1.0))
            elif pair is not None and math.isfinite(pair.mean):
                segs.append((math.exp(pair.mean), 1.0))
            elif ratio - prev_ratio >= self.FALLBACK_MIN_RATIO:
                # never both quasi-steady at once (or the pair is new): the two averages, which cover different
                # moments — a wider spread
                segs.append((ratio - prev_ratio, self.FALLBACK_SCALE))
            else:                                     # a fresh average beside an old one can even come out
                segs.append(None)                     # below the one ahead: no information on κ or m
            prev, prev_ratio = sid, ratio
        key = (m0 if math.isfinite(m0) else None, tuple(sid for *_, sid in used), tuple(segs))
        if self._cache is not None:
            (old_m0, old_order, _), old_tick, old_out = self._cache
            same_chain = old_order == key[1] and (old_m0 is None) == (key[0] is None)
            if self._cache[0] == key or (same_chain and self._ticks - old_tick < self.config.refresh_ticks):
                return old_out
        lp = self.log_prior[None, :] + self._p_log_prior
        if math.isfinite(m0):
            lp = lp - 0.5 * (m0 - self.log_kappa[None, :]) ** 2 / (c.sigma_within ** 2 + c.sigma_obs ** 2)
        likes = []
        ratio = 0.0
        for item in segs:
            if item is None:                          # p(segment | m, κ) flat: the segment prior alone
                likes.append(np.ones((len(self.log_kappa), len(self.n))))
                continue
            seg, scale = item
            ratio += max(seg, 0.0)
            if seg <= 1e-6 * ratio:                   # two broadcasters at one distance: the same vehicle's
                seg = 1e-6 * max(ratio, 1e-6)         # place; the segment model cannot hold them apart
            # the time variation of the spacings is common to the whole chain (a speed change stretches all
            # of them), so it cancels in the difference of two distances: the same σ_obs for every segment
            # averaged over the same ticks
            ll = self._segment_loglik(seg, scale)
            top = ll.max(axis=1, keepdims=True)
            e = np.exp(np.maximum(ll - top, -60.0))   # p(segment | m, κ) up to a per-κ factor exp(top),
            #                                           floored at e^-60: products of tiny values are subnormal and slow
            lp = lp + top[:, 0][None, :] + np.log(e @ self._m_prior.T).T   # Σ_m p(m | p) p(segment | m, κ)
            likes.append(e)
        keep = np.flatnonzero(lp.ravel() > lp.max() - 25.0)
        pi, gi = np.divmod(keep, lp.shape[1])
        nmax = len(self.n)
        dists, cum = [], None
        for e in likes:
            like = e[gi] * self._m_prior[pi]          # pairs × m
            seg_p = like / like.sum(axis=1, keepdims=True)   # p(m | segment, p, κ), m = 1..n_max
            if cum is None:
                cum = seg_p
            else:                                      # n_k = n_{k−1} + m_k (truncated at n_max)
                nxt = np.zeros_like(cum)
                for m in range(nmax - 1):
                    nxt[:, m + 1:] += cum[:, :nmax - m - 1] * seg_p[:, m:m + 1]
                s = nxt.sum(axis=1, keepdims=True)
                cum = np.where(s > 0, nxt / np.maximum(s, 1e-300), cum)
            dists.append(cum)
        out = ([sid for *_, sid in used], lp, keep, dists)
        self._cache = (key, self._ticks, out)
        return out

    def log_kappa_posterior(self) -> np.ndarray:
        """Unnormalised log p(log κ | observer, every broadcaster) on the grid (p summed out)."""
        from scipy.special import logsumexp
        return logsumexp(self._chain()[1], axis=0)

    def posterior(self, sender) -> np.ndarray | None:
        """p(n = 1..n_max | everything) for one broadcaster; None before its first usable sample."""
        if sender not in self._senders or not math.isfinite(self._senders[sender].mean):
            return None
        order, lp, keep, dists = self._chain(include=sender)
        w = lp.ravel()[keep]
        p = np.exp(w - w.max()) @ dists[order.index(sender)]
        return p / p.sum()

    @property
    def penetration(self) -> float:
        """Posterior mean of the penetration p (the fixed value when it is not learnt)."""
        lp = self._chain()[1]
        w = np.exp(lp - lp.max()).sum(axis=1)
        return float(np.sum(w * self.config.penetration_grid) / w.sum())

    @property
    def kappa(self) -> float:
        """Posterior mean of the traffic's spacing scale κ_p (1 = H_av)."""
        lp = self.log_kappa_posterior()
        w = np.exp(lp - lp.max())
        return float(np.sum(w * np.exp(self.log_kappa)) / w.sum())


class LinkPosteriorEstimator:
    """One broadcaster's link length from a shared :class:`PlatoonSpacing` (same interface as (5.26)'s).

    With ``observe=False`` the caller feeds the spacing model itself (the pipeline does, from a sender's
    first message on, so a link that is found again keeps what was learnt) and ``update`` only reads.
    """

    def __init__(self, spacing: PlatoonSpacing, sender, observe: bool = True) -> None:
        self.spacing = spacing
        self.sender = sender
        self.observe = observe
        self.probability = math.nan

    def reset(self) -> None:
        self.spacing.forget(self.sender)
        self.probability = math.nan

    @property
    def estimate(self) -> int | None:
        p = self.spacing.posterior(self.sender)
        if p is None:
            return None
        k = int(np.argmax(p))
        self.probability = float(p[k])
        return k + 1

    def update(self, distance_m: float, v_j: float, v_i: float) -> int | None:
        """Add one sample (D = s_j − s_i, v_j, v_i) → the MAP link length (None before a usable sample)."""
        if self.observe:
            self.spacing.observe_sender(self.sender, float(distance_m), float(v_j), float(v_i))
        return self.estimate
