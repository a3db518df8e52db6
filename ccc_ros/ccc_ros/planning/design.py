"""Online design of the truck's CCC gains from the links it has now, certified over a model's uncertainty set.

The network the truck designs for is the one its links define: vehicle 0 is the farthest sender it links to
(link length n_max), vehicles 1..n_max-1 are the unknown vehicles in between, the truck is vehicle n_max with a
radar link to vehicle n_max-1 and one V2V link per other link length. The vehicles in between follow the human
car-following model (2.8) with (alpha, beta, tau) from :class:`HumanPrior`; the truck follows (2.12). The design
chooses (alpha, beta) of every truck link to minimise, over the prior's samples (not at its centre), the string
field max_w (|G_n,0(jw)|^2 - 1) / min(w^2, 1) of the head-to-tail transfer function (2.21), (2.33) — negative iff
|G_n,0(jw)| < 1 for every w > 0 — subject to

- plant stability (Theorem 3, 2.31) of the truck's own characteristic function with every delay increased by
  ``delay_margin`` (the delays the truck measured may grow: a margin beyond them);
- gain bounds (:class:`GainBounds`);
- comfort: the jump of u right after a 1 m/s step of the predecessor's speed is beta_radar m/s^2 (the only
  term of (2.12) that reacts at once), bounded by ``comfort_mps2_per_mps``; the peak of the whole response is
  checked on the final design by :func:`step_response_peak`.

The truck's execution lag is added to every link's delay: the law's u is realised that much later, which for the
linear analysis is the same as older data (the truck's acceleration lags u_d by its execution level's time
constant; a pure delay of the same size is the conservative stand-in the chapter-2 functions can evaluate).

Every transfer function, root and string-field evaluation is a chapter-2 function of :mod:`ccc_ros.analysis`;
this module builds the networks and searches (scipy.optimize.differential_evolution, vectorised over the
population on the gain-grid axis of :class:`~ccc_ros.analysis.linear_network.LinearNetwork`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import product

import numpy as np
from scipy.optimize import differential_evolution

from ..analysis.linear_network import LinearNetwork
from ..analysis.roots import STABILITY_TOL, axis_grid, characteristic_value, rhp_root_count, spectral_roots
from ..analysis.string_stability import W_MIN, bands_above_one, gain, gain_bound_frequency, string_field

# The prior on the unknown vehicles between the truck and a sender: the ranges of the human-driver
# parameters (2.8) the dissertation uses — chapter 2: alpha1 = 0.6, beta1 = 0.7, tau = 0.5 s; section 3.4:
# alpha = 0.3, beta = 0.5, tau = 0.5 s; section 4.2 (the default scenario): (0.5, 0.7, 0.8 s) and (0.3, 0.6,
# 0.6 s); section 5.4: alpha 0.4, beta 0.6. The delay range is chapter 2's tau = 0.5 s +- 0.1 s (§3.4's 0.5 s,
# §4.2's 0.6 s): with tau = 0.8 s and alpha = 0.6, beta = 0.9 a single such vehicle is at the edge of plant
# stability at V' = 1.17 (25 m/s), its |T_h| peaks at 31, and no bounded truck gains attenuate behind it; the
# recorded traffic the truck meets (OpenACC: ACC-driven cars) reacts faster than the 0.8 s driver.
PRIOR_SOURCE = ("dissertation human-driver parameters (2.8): ch. 2 (0.6, 0.7, 0.5 s), §3.4 (0.3, 0.5, 0.5 s), "
                "§4.2 (0.3, 0.6, 0.6 s); tau 0.5 +- 0.1 s")


class DesignError(ValueError):
    """A design problem that cannot be posed (bad link set, no equilibrium)."""


@dataclass(frozen=True)
class DesignLink:
    """One link the truck has now: its length n (1 = radar to the vehicle right ahead), the delay at which the
    law evaluates it [s] (measured from BSM generation or radar stamp to use), and its sender (BSM id)."""

    link_length: int
    delay: float
    radar: bool = False
    sender: int = -1

    def __post_init__(self) -> None:
        if self.link_length < 1:
            raise DesignError(f"link_length: {self.link_length} must be >= 1")
        if not (math.isfinite(self.delay) and self.delay >= 0):
            raise DesignError(f"delay: {self.delay!r} must be a finite number >= 0 s")
        if self.radar != (self.link_length == 1):
            raise DesignError(f"link_length: {self.link_length} with radar={self.radar}: the radar link is the "
                              "one of length 1 and only it")


@dataclass(frozen=True)
class HumanPrior:
    """Ranges of (alpha, beta, tau) of the vehicles in between (see :data:`PRIOR_SOURCE`).

    :meth:`samples` gives the corners and the centre (homogeneous chains: every vehicle in between with the
    same sample); :meth:`mixed_samples` heterogeneous chains (every vehicle its own draw), for certification.
    """

    alpha: tuple[float, float] = (0.3, 0.6)
    beta: tuple[float, float] = (0.5, 0.9)
    tau: tuple[float, float] = (0.4, 0.6)
    source: str = PRIOR_SOURCE

    def __post_init__(self) -> None:
        for name in ("alpha", "beta", "tau"):
            lo, hi = getattr(self, name)
            if not (math.isfinite(lo) and math.isfinite(hi) and 0 <= lo <= hi):
                raise DesignError(f"prior.{name}: {(lo, hi)!r} must be finite with 0 <= lo <= hi")

    @property
    def centre(self) -> tuple[float, float, float]:
        return tuple(0.5 * (lo + hi) for lo, hi in (self.alpha, self.beta, self.tau))

    def samples(self) -> list[tuple[float, float, float]]:
        """The 8 corners and the centre of the box."""
        corners = list(product(self.alpha, self.beta, self.tau))
        return list(dict.fromkeys(corners + [self.centre]))

    def mixed_samples(self, humans: int, count: int, seed: int = 0) -> list[list[tuple[float, float, float]]]:
        """``count`` heterogeneous chains of ``humans`` vehicles, each vehicle a corner of the box."""
        rng = np.random.default_rng(seed)
        corners = list(product(self.alpha, self.beta, self.tau))
        return [[corners[k] for k in rng.integers(0, len(corners), humans)] for _ in range(count)]

    def as_dict(self) -> dict:
        return {"kind": "human_prior", "alpha": list(self.alpha), "beta": list(self.beta), "tau_s": list(self.tau),
                "source": self.source}


@dataclass(frozen=True)
class GainBounds:
    """Bounds of the designed gains [1/s]. V2V alpha is 0 by default: a BSM position's distance to the truck
    needs the lengths of the unheard vehicles in between (guessed as l_av in the planner), so a distance term
    on a V2V link feeds a length error into the law; the V2V beta term needs speeds only."""

    radar_alpha: tuple[float, float] = (0.1, 1.0)
    radar_beta: tuple[float, float] = (0.0, 1.0)
    v2v_alpha: tuple[float, float] = (0.0, 0.0)
    v2v_beta: tuple[float, float] = (0.0, 1.0)


@dataclass(frozen=True)
class DesignProblem:
    """What the truck knows when it designs.

    Args:
        links: the links it has now (exactly one radar link; at most one link per length).
        vprime: V'(h*) [1/s] of the range policy at the equilibrium gap of the current speed.
        exec_lag: the execution level's lag [s], added to every link's delay.
        prior: the model of the vehicles in between.
        delay_margin: [s] the truck's loop must stay plant stable with every delay this much longer.
        comfort_mps2_per_mps: bound of u's jump per m/s step of the predecessor's speed (beta_radar).
        bounds: gain bounds.
    """

    links: tuple[DesignLink, ...]
    vprime: float
    exec_lag: float = 0.1
    prior: HumanPrior = HumanPrior()
    delay_margin: float = 0.1
    comfort_mps2_per_mps: float = 0.8
    bounds: GainBounds = GainBounds()

    def __post_init__(self) -> None:
        lengths = [lk.link_length for lk in self.links]
        if lengths.count(1) != 1:
            raise DesignError(f"links: {len(self.links)} links with lengths {lengths}; exactly one radar link "
                              "(length 1) is needed")
        if len(set(lengths)) != len(lengths):
            raise DesignError(f"links: lengths {lengths} repeat; one link per length")
        if not (math.isfinite(self.vprime) and self.vprime > 0):
            raise DesignError(f"vprime: {self.vprime!r} must be > 0 (V'(h*) = 0: no distance feedback to design)")
        for name in ("exec_lag", "delay_margin", "comfort_mps2_per_mps"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise DesignError(f"{name}: {v!r} must be a finite number >= 0")

    @property
    def ordered(self) -> tuple[DesignLink, ...]:
        """Links by length (radar first): the order of the gain vector."""
        return tuple(sorted(self.links, key=lambda lk: lk.link_length))

    @property
    def n_max(self) -> int:
        return max(lk.link_length for lk in self.links)

    def key(self) -> tuple:
        """What a design depends on (the planner redesigns when it changes beyond tolerance)."""
        return tuple((lk.link_length, round(lk.delay, 3)) for lk in self.ordered)


@dataclass(frozen=True)
class DesignedGains:
    """(alpha, beta) per link length."""

    gains: dict[int, tuple[float, float]]

    def vector(self, problem: DesignProblem) -> np.ndarray:
        return np.array([g for lk in problem.ordered for g in self.gains[lk.link_length]])


# ---- the networks -----------------------------------------------------------------------------------------
def _bounds(problem: DesignProblem) -> list[tuple[float, float]]:
    b = problem.bounds
    out = []
    for lk in problem.ordered:
        out += [b.radar_alpha, (b.radar_beta[0], min(b.radar_beta[1], problem.comfort_mps2_per_mps))] if lk.radar \
            else [b.v2v_alpha, b.v2v_beta]
    return out


def network_for(problem: DesignProblem, humans, x: np.ndarray) -> LinearNetwork:
    """The linearised network (2.18)-(2.20) of the problem: vehicle 0 the farthest sender, ``humans`` the
    (alpha, beta, tau) of vehicles 1..n_max-1, the truck n_max with gains ``x`` (shape (2 m,) or (2 m, G):
    alpha, beta per link in :attr:`DesignProblem.ordered`), its delays plus the execution lag.

    ``humans`` may also be a list of chains with equal delays (a tau per vehicle): the grid axis then holds
    every chain for every column of x (chain-major: column c * G + g)."""
    n = problem.n_max
    chains = humans if humans and isinstance(humans[0], list) else [humans]
    if any(len(c) != n - 1 for c in chains):
        raise DesignError(f"humans: chains of {[len(c) for c in chains]} vehicles for {n - 1} in between")
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    G = x.shape[1]
    first = chains[0]
    rows = [(j, j - 1, a, b, tau) for j, (a, b, tau) in enumerate(first, start=1)]
    rows += [(n, n - lk.link_length, 0.0, 0.0, lk.delay + problem.exec_lag) for lk in problem.ordered]
    lin = LinearNetwork.from_links(rows, problem.vprime, n + 1, ("head",) + ("human",) * (n - 1) + ("truck",))
    A = np.zeros((len(lin.follower), G * len(chains)))
    B = np.zeros_like(A)
    truck = lin.links_of(n)              # nearest source first = radar first = ordered
    for c, chain in enumerate(chains):
        cols = slice(c * G, (c + 1) * G)
        for j, (a, b, _tau) in enumerate(chain, start=1):
            r = lin.links_of(j)
            A[r, cols], B[r, cols] = a, b
        A[truck, cols] = x[0::2]
        B[truck, cols] = x[1::2]
    return LinearNetwork(lin.n_vehicles, lin.follower, lin.source, A, B, lin.delay, lin.vprime, lin.kinds)


def _truck_only(problem: DesignProblem, x: np.ndarray, extra_delay: float = 0.0) -> LinearNetwork:
    """The truck's links alone (its characteristic function d_n, Theorem 3), delays + ``extra_delay``."""
    n = problem.n_max
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    rows = [(n, n - lk.link_length, 0.0, 0.0, lk.delay + problem.exec_lag + extra_delay) for lk in problem.ordered]
    rows += [(j, j - 1, 1.0, 1.0, 0.0) for j in range(1, n)]   # placeholders: only follower n is read
    lin = LinearNetwork.from_links(rows, problem.vprime, n + 1)
    A = np.repeat(lin.alpha, x.shape[1], axis=1)
    B = np.repeat(lin.beta, x.shape[1], axis=1)
    truck = lin.links_of(n)
    A[truck], B[truck] = x[0::2], x[1::2]
    return LinearNetwork(lin.n_vehicles, lin.follower, lin.source, A, B, lin.delay, lin.vprime)


def truck_rhp_roots(problem: DesignProblem, x: np.ndarray, extra_delay: float = 0.0) -> np.ndarray:
    """Right-half-plane roots of the truck's d_n(s) (2.31) for every column of ``x`` (argument principle on the
    imaginary axis, :func:`~ccc_ros.analysis.roots.rhp_root_count`); an unreliable count counts as unstable."""
    lin = _truck_only(problem, x, extra_delay)
    rows = lin.links_of(problem.n_max)
    w = axis_grid(lin, 400)
    d, _ = characteristic_value(1j * w[:, None], lin.kappa[rows].T, lin.phi[rows].T, lin.delay[rows])
    count, reliable = rhp_root_count(d.T)
    return np.where(reliable, count, 1)


def truck_rightmost_root(problem: DesignProblem, x: np.ndarray, extra_delay: float = 0.0) -> complex:
    """Rightmost root of the truck's d_n(s) (pseudospectral collocation, :func:`spectral_roots`)."""
    lin = _truck_only(problem, x, extra_delay)
    rows = lin.links_of(problem.n_max)
    return complex(spectral_roots(lin.kappa[rows, 0], lin.phi[rows, 0], lin.delay[rows], N=24, count=1)[0])


def delay_margin(problem: DesignProblem, x: np.ndarray, limit: float = 2.0, tol: float = 0.005) -> float:
    """Largest uniform increase of every truck delay [s] for which d_n stays stable (bisection; ``limit`` if it
    stays stable up to it, 0 if it is not stable as it is)."""
    def stable(extra):
        return truck_rightmost_root(problem, x, extra).real < -STABILITY_TOL

    if not stable(0.0):
        return 0.0
    if stable(limit):
        return limit
    lo, hi = 0.0, limit
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if stable(mid) else (lo, mid)
    return lo


def human_samples_stable(problem: DesignProblem, samples) -> list:
    """The prior samples whose vehicles in between are plant stable at this V' (a driven chain does not
    diverge: the prior is restricted to its plant-stable part)."""
    out = []
    for s in samples:
        chain = s if isinstance(s, list) else [s] * (problem.n_max - 1)
        ok = all(spectral_roots([a + b], [a * problem.vprime], [tau], N=24, count=1)[0].real < -STABILITY_TOL
                 for a, b, tau in set(chain))
        if ok:
            out.append(chain)
    return out


def prior_chains(problem: DesignProblem) -> tuple[list, int]:
    """The prior's corner and centre chains that are plant stable, and how many samples the prior has
    (radar only: one empty chain, nothing in between)."""
    if problem.n_max == 1:
        return [[]], 1
    samples = problem.prior.samples()
    return human_samples_stable(problem, samples), len(samples)


def omega_grid(problem: DesignProblem, points: int) -> np.ndarray:
    """w in [W_MIN, the frequency beyond which |G| < 1 for the largest gains] (:func:`gain_bound_frequency`)."""
    hi = np.array([b[1] for b in _bounds(problem)])
    chain = [(problem.prior.alpha[1], problem.prior.beta[1], problem.prior.tau[1])] * (problem.n_max - 1)
    return np.geomspace(W_MIN, gain_bound_frequency(network_for(problem, chain, hi)), points)


def group_by_delays(chains) -> list[list]:
    """Chains grouped by their delays (one network per group; gains of a group go on the grid axis)."""
    groups: dict[tuple, list] = {}
    for c in chains:
        groups.setdefault(tuple(t for _, _, t in c), []).append(c)
    return list(groups.values())


def worst_field(problem: DesignProblem, chains, x: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """max over the chains of the string field (2.33) of the head-to-tail transfer function, per column of x."""
    x = np.asarray(x, dtype=float)
    x = x[:, None] if x.ndim == 1 else x
    G = x.shape[1]
    worst = np.full(G, -np.inf)
    for group in group_by_delays(chains):
        f, _ = string_field(network_for(problem, group, x), omega)
        worst = np.maximum(worst, f.reshape(len(group), G).max(axis=0))
    return worst


# ---- the design -------------------------------------------------------------------------------------------
@dataclass
class Design:
    """A designed set of gains and its certificate over the uncertainty set."""

    problem: DesignProblem
    gains: DesignedGains
    certified: bool                 # plant and string stable on every certification sample, margins met
    plant_stable: bool
    string_stable: bool
    peak_gain: float                # max over samples and w > W_MIN of |G_n,0(jw)|
    peak_omega: float
    amplifying_band: tuple[float, float] | None   # the widest band where |G| > 1 (worst sample), None if none
    delay_margin_s: float
    string_field: float             # worst sample; < 0: string stable
    step_peak_mps2: float           # peak |u| for a 1 m/s step of the predecessor's speed
    samples: int
    samples_dropped: int            # prior samples with plant-unstable vehicles in between
    compute_s: float = 0.0
    reasons: list[str] = field(default_factory=list)

    @property
    def margin(self) -> float:
        """String-stability margin 1 - peak |G| over w > W_MIN (negative: amplification)."""
        return 1.0 - self.peak_gain

    def as_dict(self) -> dict:
        return {"certified": self.certified, "plant_stable": self.plant_stable, "string_stable": self.string_stable,
                "gains": {str(n): {"alpha": a, "beta": b} for n, (a, b) in sorted(self.gains.gains.items())},
                "links": [{"link_length": lk.link_length, "delay_s": lk.delay, "sender": lk.sender}
                          for lk in self.problem.ordered],
                "vprime": self.problem.vprime, "exec_lag_s": self.problem.exec_lag,
                "peak_gain": self.peak_gain, "peak_omega": self.peak_omega,
                "amplifying_band": list(self.amplifying_band) if self.amplifying_band else None,
                "delay_margin_s": self.delay_margin_s, "string_field": self.string_field,
                "step_peak_mps2": self.step_peak_mps2, "samples": self.samples,
                "samples_dropped": self.samples_dropped, "compute_s": self.compute_s, "reasons": self.reasons}


def step_response_peak(problem: DesignProblem, x: np.ndarray, duration: float = 15.0, dt: float = 0.02) -> float:
    """Peak |u| [m/s^2] of the linearised truck (2.12) after a 1 m/s step of its predecessor's speed at t = 0,
    every other source at rest (explicit Euler of the delay equation; the comfort bound of the design)."""
    ordered = problem.ordered
    k = int(round(duration / dt))
    lag = [int(round((lk.delay + problem.exec_lag) / dt)) for lk in ordered]
    off = max(lag) + 1                   # index of t = 0; before it everything is at equilibrium
    n = off + k + 1
    s = np.zeros(n)                      # truck position and speed deviations
    v = np.zeros(n)
    t_idx = np.arange(n)
    s_pred = np.maximum(t_idx - off, 0) * dt
    v_pred = (t_idx >= off).astype(float)
    peak = 0.0
    for t in range(off, off + k):
        u = 0.0
        for lk, d, (a, b) in zip(ordered, lag, np.asarray(x, dtype=float).reshape(-1, 2)):
            sj, vj = (s_pred[t - d], v_pred[t - d]) if lk.radar else (0.0, 0.0)
            h = (sj - s[t - d]) / lk.link_length          # average distance deviation (2.15)
            u += a * (problem.vprime * h - v[t - d]) + b * (vj - v[t - d])
        peak = max(peak, abs(u))
        v[t + 1] = v[t] + dt * u
        s[t + 1] = s[t] + dt * v[t]
    return float(peak)


def design_gains(problem: DesignProblem, warm_start: np.ndarray | None = None, seed: int = 0,
                 maxiter: int = 15, popsize: int = 8, omega_points: int = 100,
                 certify_points: int = 1200, mixed: int = 8) -> Design:
    """Design the truck's gains for ``problem`` and certify them over the uncertainty set.

    Search: differential evolution over the gain box (:func:`_bounds`), each generation one vectorised
    evaluation of the worst string field over the prior's corner and centre samples on ``omega_points``
    frequencies; a candidate whose truck loop is not plant stable with ``delay_margin`` added gets a penalty.
    ``warm_start`` (the previous design's vector) seeds the population.

    Certification (the returned verdict): the worst string field and peak |G| over the corners, the centre and
    ``mixed`` heterogeneous chains on ``certify_points`` frequencies up to the gain-bound frequency (beyond it
    |G| < 1 holds for every chain, :func:`gain_bound_frequency`), the delay margin by bisection on the
    rightmost root, and the simulated step response for comfort.
    """
    import time
    t0 = time.perf_counter()
    bounds = _bounds(problem)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    free = hi > lo
    corners, n_all = prior_chains(problem)
    reasons: list[str] = []
    x_best = np.clip(warm_start, lo, hi) if warm_start is not None and len(warm_start) == len(lo) else 0.5 * (lo + hi)
    if not corners:
        reasons.append("every prior sample has plant-unstable vehicles in between at this V'")
    elif not free.any():
        pass
    else:
        omega = omega_grid(problem, omega_points)

        def full(z):
            X = np.repeat(x_best[:, None], z.shape[1], axis=1)
            X[free] = z
            return X

        def objective(z):
            z = np.asarray(z, dtype=float)
            single = z.ndim == 1
            z = z[:, None] if single else z
            X = full(z)
            f = worst_field(problem, corners, X, omega)
            unstable = truck_rhp_roots(problem, X, problem.delay_margin) > 0
            f = np.where(unstable, 1e3 + f.clip(-1e3, 1e3), f)
            return float(f[0]) if single else f

        init = "sobol"
        if warm_start is not None:
            rng = np.random.default_rng(seed)
            pop = lo[free] + rng.random((popsize * free.sum(), free.sum())) * (hi - lo)[free]
            pop[0] = x_best[free]
            init = pop
        res = differential_evolution(objective, list(zip(lo[free], hi[free])), seed=seed, maxiter=maxiter,
                                     popsize=popsize, tol=1e-3, polish=False, init=init, vectorized=True,
                                     updating="deferred")
        x_best = full(res.x[:, None])[:, 0]
    design = certify(problem, x_best, certify_points, mixed, corners, n_all, seed)
    design.reasons = reasons + design.reasons
    design.compute_s = time.perf_counter() - t0
    return design


def certify(problem: DesignProblem, x: np.ndarray, points: int = 1200, mixed: int = 8, corners=None,
            n_all: int | None = None, seed: int = 0) -> Design:
    """The certificate of gains ``x`` for ``problem`` over the uncertainty set (see :func:`design_gains`)."""
    x = np.asarray(x, dtype=float)
    if corners is None:
        corners, n_all = prior_chains(problem)
    chains = list(corners)
    if problem.n_max > 2 and mixed:
        chains += human_samples_stable(problem, problem.prior.mixed_samples(problem.n_max - 1, mixed, seed))
    reasons = []
    gains = DesignedGains({lk.link_length: (float(x[2 * k]), float(x[2 * k + 1]))
                           for k, lk in enumerate(problem.ordered)})
    dm = delay_margin(problem, x)
    plant = dm > 0.0
    if not plant:
        reasons.append("the truck's loop is not plant stable (2.31)")
    elif dm < problem.delay_margin:
        reasons.append(f"delay margin {dm:.3f} s < the required {problem.delay_margin:.3f} s")
    worst_f, peak, peak_w, band = -np.inf, 0.0, 0.0, None
    if chains:
        omega = omega_grid(problem, points)
        for chain in chains:
            lin = network_for(problem, chain, x)
            f, _ = string_field(lin, omega)
            g = gain(lin, omega)[0]
            worst_f = max(worst_f, float(f[0]))
            k = int(np.argmax(g))
            if g[k] > peak:
                peak, peak_w = float(g[k]), float(omega[k])
            for b in bands_above_one(omega, g):
                if band is None or b[1] - b[0] > band[1] - band[0]:
                    band = b
    else:
        reasons.append("no plant-stable sample of the prior")
    string = bool(chains) and plant and worst_f < 0
    if chains and not worst_f < 0:
        reasons.append(f"string field {worst_f:.3g} >= 0: |G_n,0(jw)| reaches 1 (2.33) on a sample")
    step = step_response_peak(problem, x)
    comfort = step <= problem.comfort_mps2_per_mps * 1.25 + 1e-9
    if not comfort:
        reasons.append(f"step response peak {step:.3f} m/s^2 above the comfort bound")
    certified = bool(plant and dm >= problem.delay_margin and string and comfort)
    return Design(problem, gains, certified, plant, string, peak, peak_w, band, dm, worst_f, step,
                  len(chains), (n_all or 0) - len(corners), reasons=reasons)


def vprime_at_speed(v: float, v_max: float, h_st: float, h_go: float) -> float:
    """V'(h*) at the equilibrium gap h* = V^-1(v) of the cosine range policy (2.9), (2.11)."""
    from ..models.range_policy import RangePolicy
    rp = RangePolicy(v_max, h_st, h_go)
    v = min(max(v, 0.02 * v_max), 0.98 * v_max)     # V' = 0 at rest and at v_max: design at the nearest speed
    return float(rp.slope(rp.gap(v)))
