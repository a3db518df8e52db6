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

Every link transfer function, characteristic function, root count and string field is a chapter-2 function of
:mod:`ccc_ros.analysis`; this module builds the networks and searches (scipy.optimize.differential_evolution,
vectorised over the population). The truck's row of the recursion (2.21) is linear in its gains
(:class:`TruckResponse`): the vehicles in between are evaluated once per problem, and a population of candidate
gains over every chain and frequency is one contraction (the speed the planner needs: tens of ms per design).
The search runs on a coarse grid and the prior's corners; the certificate (:func:`certify`) on a fine grid over
the whole certification set (:func:`certification_chains`), never at the prior's centre alone.

With a ``reference`` (the configured gains) the design asks for a target margin and, beyond it, stays near the
reference: a design over the human prior alone drives the radar gains to ~0.1 and lands on different optima at
neighbouring speeds (docs/studies/virtual_truck_designed).
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from functools import lru_cache
from itertools import product

import numpy as np
from scipy.optimize import brentq, differential_evolution

from ..analysis.linear_network import LinearNetwork
from ..analysis.roots import STABILITY_TOL, axis_grid, characteristic_value, rhp_root_count, spectral_roots
from ..analysis.string_stability import W_MIN, bands_above_one, field_of_gain, gain_bound_frequency
from ..analysis.transfer import (characteristic_functions, link_numerators, link_transfer_functions,
                                low_frequency_curvature)

# The prior on the unknown vehicles between the truck and a sender: the ranges of the human-driver
# parameters (2.8) the dissertation uses — chapter 2: alpha1 = 0.6, beta1 = 0.7, tau = 0.5 s; section 3.4:
# alpha = 0.3, beta = 0.5, tau = 0.5 s; section 4.2 (the default scenario): (0.5, 0.7, 0.8 s) and (0.3, 0.6,
# 0.6 s); section 5.4: alpha 0.4, beta 0.6. The delay range is chapter 2's tau = 0.5 s +- 0.1 s (§3.4's 0.5 s,
# §4.2's 0.6 s): with tau = 0.8 s and alpha = 0.6, beta = 0.9 a single such vehicle is at the edge of plant
# stability at V' = 1.17 (25 m/s), its |T_h| peaks at 31, and no bounded truck gains attenuate behind it; the
# recorded traffic the truck meets (OpenACC: ACC-driven cars) reacts faster than the 0.8 s driver.
PRIOR_SOURCE = ("dissertation human-driver parameters (2.8): ch. 2 (0.6, 0.7, 0.5 s), §3.4 (0.3, 0.5, 0.5 s), "
                "§4.2 (0.3, 0.6, 0.6 s); tau 0.5 +- 0.1 s")


# [field units per (1/s)^2] how much string field (2.33) a unit squared distance from the reference gains is
# worth once the target margin is met (only the ranking among designs that meet it depends on it).
REFERENCE_WEIGHT = 0.5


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
        reference: a gain vector (alpha, beta per link in :attr:`ordered`; e.g. the configured gains) the
            design stays near once the string field is below ``target_field``: beyond that margin over the
            prior the search trades no more gap feedback for margin, and designs for neighbouring speeds stay
            close (each redesign blends gains). None: the margin alone.
        target_field: the string field (2.33) the design needs; below it only the distance to ``reference``
            counts.
    """

    links: tuple[DesignLink, ...]
    vprime: float
    exec_lag: float = 0.1
    prior: HumanPrior = HumanPrior()
    delay_margin: float = 0.1
    comfort_mps2_per_mps: float = 0.8
    bounds: GainBounds = GainBounds()
    reference: tuple[float, ...] | None = None
    target_field: float = -0.2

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
    imaginary axis, :func:`rhp_count`); an unreliable count counts as unstable."""
    w = axis_grid(_truck_only(problem, x, extra_delay), 400)
    return rhp_count(TruckResponse.build(problem, None, w, extra_delay), x)


def truck_rightmost_root(problem: DesignProblem, x: np.ndarray, extra_delay: float = 0.0) -> complex:
    """Rightmost root of the truck's d_n(s) (pseudospectral collocation, :func:`spectral_roots`)."""
    lin = _truck_only(problem, x, extra_delay)
    rows = lin.links_of(problem.n_max)
    return complex(spectral_roots(lin.kappa[rows, 0], lin.phi[rows, 0], lin.delay[rows], N=24, count=1)[0])


def delay_margin(problem: DesignProblem, x: np.ndarray, limit: float = 2.0, points: int = 2000) -> float:
    """Largest uniform increase of every truck delay [s] for which d_n stays stable (0 if it is not stable as
    it is, ``limit`` if no root reaches the imaginary axis below it).

    With every delay longer by delta, d_n(s) = s^2 + e^{-s delta} Q(s), Q(s) = sum_k (kappa_k s + phi_k)
    e^{-s xi_k} (2.31). A root crosses the imaginary axis at s = j w only where |Q(j w)| = w^2, and then at
    delta = (arg Q(j w) mod 2 pi) / w (+ multiples of 2 pi / w): the D-subdivision of the delay axis. Roots
    move continuously with delta, so the loop stable at delta = 0 stays stable up to the smallest such delta.
    Crossing frequencies are bracketed on ``points`` samples of [0, W] (beyond :func:`axis_grid`'s W,
    w^2 > 2 |Q(j w)|: no crossing) and refined by Brent's method.
    """
    if truck_rhp_roots(problem, x)[0] > 0:
        return 0.0
    lin = _truck_only(problem, x)
    rows = lin.links_of(problem.n_max)
    kappa, phi, delay = lin.kappa[rows, 0], lin.phi[rows, 0], lin.delay[rows]

    def q(w):
        d, _ = characteristic_value(1j * np.asarray(w, dtype=float), kappa, phi, delay)
        return d + np.asarray(w, dtype=float) ** 2

    def excess(w):
        return float(np.abs(q(w)) - w * w)

    w = axis_grid(lin, points)[1:]
    f = np.abs(q(w)) - w ** 2
    best = limit
    for k in np.flatnonzero(np.sign(f[:-1]) != np.sign(f[1:])):
        wc = brentq(excess, w[k], w[k + 1], xtol=1e-12)
        delta = float(np.mod(np.angle(q(wc)), 2 * np.pi) / wc)
        best = min(best, delta)
    return float(best)


@lru_cache(maxsize=256)
def _stable_samples(samples: tuple, vprime: float) -> tuple[bool, ...]:
    """Whether a human vehicle (2.8) with each (alpha, beta, tau) is plant stable (2.31) at V': the argument
    principle on the imaginary axis for all at once, the spectral method where that count is unreliable."""
    arr = np.array(samples, dtype=float).reshape(-1, 3)
    kappa, phi, tau = arr[:, 0] + arr[:, 1], arr[:, 0] * vprime, arr[:, 2]
    W = 2.0 * (kappa.max() + np.sqrt(kappa.max() ** 2 + 2 * phi.max())) + 1.0
    w = np.linspace(0.0, W, 800)
    d, _ = characteristic_value(1j * w[None, :], kappa[:, None, None], phi[:, None, None],
                                tau[:, None, None])
    count, reliable = rhp_root_count(d)
    out = []
    for k, (a, b, t) in enumerate(samples):
        if reliable[k]:
            out.append(bool(count[k] == 0))
        else:
            out.append(bool(spectral_roots([a + b], [a * vprime], [t], N=24, count=1)[0].real < -STABILITY_TOL))
    return tuple(out)


def human_samples_stable(problem: DesignProblem, samples) -> list:
    """The prior samples whose vehicles in between are plant stable at this V' (a driven chain does not
    diverge: the prior is restricted to its plant-stable part)."""
    chains = [s if isinstance(s, list) else [s] * (problem.n_max - 1) for s in samples]
    unique = tuple(sorted({tuple(map(float, v)) for c in chains for v in c}))
    if not unique:
        return chains
    ok = dict(zip(unique, _stable_samples(unique, float(problem.vprime))))
    return [c for c in chains if all(ok[tuple(map(float, v))] for v in c)]


def prior_chains(problem: DesignProblem) -> tuple[list, int]:
    """The prior's corner and centre chains that are plant stable, and how many samples the prior has
    (radar only: one empty chain, nothing in between)."""
    if problem.n_max == 1:
        return [[]], 1
    samples = problem.prior.samples()
    return human_samples_stable(problem, samples), len(samples)


def certification_chains(problem: DesignProblem, mixed: int = 8, seed: int = 0) -> tuple[list, int]:
    """The chains the certificate is computed over, and how many the uncertainty set gave before the
    plant-unstable ones were dropped: homogeneous chains on the box's 3-level grid (corners, edge and face
    centres, centre), and heterogeneous chains (every vehicle its own corner or the centre): all of them for
    up to two vehicles in between, else ``mixed`` random draws of corners."""
    n = problem.n_max
    if n == 1:
        return [[]], 1
    pr = problem.prior
    levels = [sorted({lo, 0.5 * (lo + hi), hi}) for lo, hi in (pr.alpha, pr.beta, pr.tau)]
    grid = list(product(*levels))
    chains = [[g] * (n - 1) for g in grid]
    if n - 1 == 2:
        chains += [[p, q] for p, q in product(pr.samples(), repeat=2) if p != q]
    elif n - 1 > 2 and mixed:
        chains += pr.mixed_samples(n - 1, mixed, seed)
    return human_samples_stable(problem, chains), len(chains)


def omega_grid(problem: DesignProblem, points: int) -> np.ndarray:
    """w in [W_MIN, the frequency beyond which |G| < 1 for the largest gains] (:func:`gain_bound_frequency`)."""
    hi = np.array([b[1] for b in _bounds(problem)])
    chain = [(problem.prior.alpha[1], problem.prior.beta[1], problem.prior.tau[1])] * (problem.n_max - 1)
    return np.geomspace(W_MIN, gain_bound_frequency(network_for(problem, chain, hi)), points)


def group_by_delays(chains) -> list[list[int]]:
    """Indices of the chains grouped by their delays (one network per group; a group's chains go on the grid
    axis)."""
    groups: dict[tuple, list[int]] = {}
    for k, c in enumerate(chains):
        groups.setdefault(tuple(t for _, _, t in c), []).append(k)
    return list(groups.values())


def chain_responses(problem: DesignProblem, chains, s: np.ndarray) -> np.ndarray:
    """G_j,0(s) (2.21) of vehicles j = 0..n_max-1 for every chain of vehicles in between: the part of the
    recursion that does not depend on the truck's gains, shape (C, n_max, S).

    A vehicle in between has the one link to its predecessor, so (2.21) is G_j,0 = T_j G_j-1,0: the product
    of the link transfer functions (2.23), each distinct (alpha, beta, tau) evaluated once
    (:func:`~ccc_ros.analysis.transfer.link_transfer_functions`)."""
    n = problem.n_max
    out = np.ones((len(chains), n, len(s)), dtype=complex)
    if n == 1:
        return out
    unique = sorted({v for c in chains for v in c})
    lin = LinearNetwork.from_links([(k + 1, k, a, b, tau) for k, (a, b, tau) in enumerate(unique)],
                                   problem.vprime, len(unique) + 1)
    T = link_transfer_functions(lin, s)[:, 0]                 # (K, S), row k = unique[k] (one link each)
    where = {v: k for k, v in enumerate(unique)}
    idx = np.array([[where[v] for v in c] for c in chains])   # (C, n - 1)
    out[:, 1:] = np.cumprod(T[idx], axis=1)
    return out


def _combine(x: np.ndarray, basis: np.ndarray) -> np.ndarray:
    """sum_g x[g, p] basis[g, ...] per column p, shape (P, ...): a real contraction over the complex basis
    viewed as pairs of floats (einsum, not BLAS: a threaded zgemm on these small shapes costs tens of ms on a
    loaded machine)."""
    flat = np.ascontiguousarray(basis).reshape(basis.shape[0], -1).view(float)
    return np.einsum("gp,gk->pk", x, flat).view(complex).reshape((x.shape[1],) + basis.shape[1:])


@dataclass(frozen=True)
class TruckResponse:
    """The truck's row of the recursion (2.21) on a frequency grid, linear in its gains.

    G_n,0 = N(s) / d_n(s) with N = sum_k (beta_k s + phi_k) e^{-s xi_k} G_{n-k},0 and d_n = s^2 + sum_k
    (kappa_k s + phi_k) e^{-s xi_k} (2.22)-(2.23); phi_k = alpha_k V' / k and kappa_k = alpha_k + beta_k are
    linear in the gain vector x, so N = x . ``num`` and d_n = s^2 + x . ``den``, the bases being the
    chapter-2 link numerators and characteristic functions (:mod:`ccc_ros.analysis.transfer`) at unit gains
    times the chains' G_j,0 (:func:`chain_responses`). Evaluating a population of candidates over every chain
    and frequency is then one matrix product. Without chains only d_n is built (the plant check on the axis).
    """

    omega: np.ndarray     # (W,)
    num: np.ndarray       # (2m, C, W)
    den: np.ndarray       # (2m, W)

    @classmethod
    def build(cls, problem: DesignProblem, chains, omega: np.ndarray, extra_delay: float = 0.0,
              gains: np.ndarray | None = None) -> "TruckResponse":
        """The bases on ``omega`` for ``chains`` (None: d_n only). With ``gains`` the basis is the one column
        of those gains (evaluate with x = [1]): a certificate of one design needs no unit-gain basis."""
        omega = np.asarray(omega, dtype=float)
        s = 1j * omega
        n, m = problem.n_max, len(problem.links)
        unit = np.eye(2 * m) if gains is None else np.asarray(gains, dtype=float)[:, None]
        lin = _truck_only(problem, unit, extra_delay)
        den = characteristic_functions(lin, s)[n] - s ** 2      # (G, W): column g = unit gain g
        if chains is None:
            return cls(omega, np.zeros((unit.shape[1], 0, len(s)), dtype=complex), den)
        rows = lin.links_of(n)
        N = link_numerators(lin, s)[rows]                       # (m, G, W)
        H = chain_responses(problem, chains, s)[:, lin.source[rows]]   # (C, m, W)
        num = np.zeros((unit.shape[1], len(chains), len(s)), dtype=complex)
        for r in range(len(rows)):
            num += N[r][:, None, :] * H[None, :, r, :]
        return cls(omega, num, den)

    def characteristic(self, x: np.ndarray) -> np.ndarray:
        """d_n(j w) for every column of x (2m, P), shape (P, W)."""
        x = np.asarray(x, dtype=float)
        x = x[:, None] if x.ndim == 1 else x
        return _combine(x, self.den) - self.omega ** 2

    def gain2(self, x: np.ndarray) -> np.ndarray:
        """|G_n,0(j w)|^2 for every column of x (2m, P), shape (P, C, W)."""
        x = np.asarray(x, dtype=float)
        x = x[:, None] if x.ndim == 1 else x
        d = self.characteristic(x)
        num = _combine(x, self.num)
        return (num.real ** 2 + num.imag ** 2) / (d.real ** 2 + d.imag ** 2)[:, None, :]

    def field(self, x: np.ndarray) -> np.ndarray:
        """The string field (2.33) on the grid, worst chain, per column of x (:func:`field_of_gain`)."""
        return field_of_gain(self.gain2(x).max(axis=1), self.omega)[0]


def truck_loop_axis(problem: DesignProblem, extra_delay: float = 0.0, points: int = 400) -> TruckResponse:
    """d_n(j w) of the truck's loop, delays + ``extra_delay``, on the imaginary axis up to :func:`axis_grid`'s
    W for the largest gains (the argument of d_n(j w) has settled beyond it for every gain in the bounds)."""
    hi = np.array([b[1] for b in _bounds(problem)])
    w = axis_grid(_truck_only(problem, hi, extra_delay), points)
    return TruckResponse.build(problem, None, w, extra_delay)


def rhp_count(loop: TruckResponse, x: np.ndarray) -> np.ndarray:
    """Right-half-plane roots of d_n (2.31) per column of x from ``loop`` (:func:`truck_loop_axis`) by the
    argument principle; an unreliable count counts as unstable."""
    count, reliable = rhp_root_count(loop.characteristic(x))
    return np.where(reliable, count, 1)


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
    gains = [(float(a), float(b)) for a, b in np.asarray(x, dtype=float).reshape(-1, 2)]
    vp = float(problem.vprime)
    # per link: (delay in steps, alpha V' / n, alpha + beta, beta if radar else 0, alpha V' / n if radar else 0)
    terms = [(d, a * vp / lk.link_length, a + b, b if lk.radar else 0.0, a * vp / lk.link_length if lk.radar
              else 0.0) for lk, d, (a, b) in zip(ordered, lag, gains)]
    s = [0.0] * (off + k + 1)            # truck position and speed deviations
    v = [0.0] * (off + k + 1)
    peak = 0.0
    for t in range(off, off + k):
        u = 0.0
        for d, phi, kappa, b_pred, phi_pred in terms:
            td = t - d
            if td >= off:                # the predecessor: v = 1, s = (t - t0) dt after the step
                u += phi_pred * (td - off) * dt + b_pred
            u -= phi * s[td] + kappa * v[td]
        peak = max(peak, abs(u))
        v[t + 1] = v[t] + dt * u
        s[t + 1] = s[t] + dt * v[t]
    return float(peak)


def preload_search() -> None:
    """Import what the search imports on its first call: differential evolution draws its initial population
    with scipy.stats.qmc (Sobol), which scipy imports lazily, the whole of scipy.stats with it (0.5 s of CPU,
    seconds of wall time on a loaded machine, against 0.04 s for a design). A planning node with designed
    gains calls this before its first step, so that a real-time step that designs costs a design's time and
    not an import's; the search itself is unchanged."""
    import scipy.stats.qmc  # noqa: F401


def design_gains(problem: DesignProblem, warm_start: np.ndarray | None = None, seed: int = 0,
                 maxiter: int = 15, popsize: int = 8, omega_points: int = 100,
                 certify_points: int = 400, mixed: int = 8) -> Design:
    """Design the truck's gains for ``problem`` and certify them over the uncertainty set.

    Search: differential evolution over the gain box (:func:`_bounds`), each generation one evaluation of the
    worst string field (2.33) over the prior's corner and centre chains on ``omega_points`` frequencies
    (:class:`TruckResponse`: the chains' part of (2.21) is computed once, a candidate costs one contraction);
    a candidate whose truck loop is not plant stable with ``delay_margin`` added gets a penalty.
    ``warm_start`` (the previous design's vector) seeds the population.

    Certification (the returned verdict, :func:`certify`): over the whole certification set on
    ``certify_points`` frequencies, never the search's coarse grid.
    """
    t0 = time.perf_counter()
    bounds = _bounds(problem)
    lo = np.array([b[0] for b in bounds])
    hi = np.array([b[1] for b in bounds])
    free = hi > lo
    corners, _ = prior_chains(problem)
    reasons: list[str] = []
    x_best = np.clip(warm_start, lo, hi) if warm_start is not None and len(warm_start) == len(lo) else 0.5 * (lo + hi)
    if not corners:
        reasons.append("every prior sample has plant-unstable vehicles in between at this V'")
    elif free.any():
        ref = None
        if problem.reference is not None:
            ref = np.asarray(problem.reference, dtype=float)
            if ref.shape != lo.shape:
                raise DesignError(f"reference: {len(ref)} gains for {len(problem.links)} links (alpha, beta each)")
            ref = np.clip(ref, lo, hi)
            x_best = ref if warm_start is None else x_best
        response = TruckResponse.build(problem, corners, omega_grid(problem, omega_points))
        loop = truck_loop_axis(problem, problem.delay_margin)

        def search(ref, start):
            def full(z):
                X = np.repeat(start[:, None], z.shape[1], axis=1)
                X[free] = z
                return X

            def objective(z):
                z = np.asarray(z, dtype=float)
                single = z.ndim == 1
                z = z[:, None] if single else z
                X = full(z)
                f = response.field(X)
                if ref is not None:
                    f = np.maximum(f, problem.target_field) + REFERENCE_WEIGHT * ((X - ref[:, None]) ** 2).sum(axis=0)
                unstable = rhp_count(loop, X) > 0
                f = np.where(unstable, 1e3 + f.clip(-1e3, 1e3), f)
                return float(f[0]) if single else f

            init = "sobol"
            if warm_start is not None:
                rng = np.random.default_rng(seed)
                pop = lo[free] + rng.random((popsize * free.sum(), free.sum())) * (hi - lo)[free]
                pop[0] = start[free]
                init = pop
            res = differential_evolution(objective, list(zip(lo[free], hi[free])), seed=seed, maxiter=maxiter,
                                         popsize=popsize, tol=1e-3, polish=False, init=init, vectorized=True,
                                         updating="deferred")
            return full(res.x[:, None])[:, 0]

        x_near = search(ref, x_best)
        design = certify(problem, x_near, certify_points, mixed, seed=seed)
        if ref is not None and not design.certified:
            # gains near the configured ones that do not certify (the distance term outweighed the string
            # field on the search's coarse set): the largest margin instead
            reasons.append("no certified gains near the configured ones: designed for the largest margin")
            design = certify(problem, search(None, x_best), certify_points, mixed, seed=seed)
        design.reasons = reasons + design.reasons
        design.compute_s = time.perf_counter() - t0
        return design
    design = certify(problem, x_best, certify_points, mixed, seed=seed)
    design.reasons = reasons + design.reasons
    design.compute_s = time.perf_counter() - t0
    return design


def certify(problem: DesignProblem, x: np.ndarray, points: int = 400, mixed: int = 8, corners=None,
            n_all: int | None = None, seed: int = 0) -> Design:
    """The certificate of gains ``x`` for ``problem`` over the uncertainty set.

    The string verdict is over every chain of :func:`certification_chains` (or the given ``corners``): the
    field (2.33) and peak |G| on ``points`` frequencies up to the gain-bound frequency (beyond it |G| < 1 holds
    for every chain, :func:`gain_bound_frequency`) with the limit w -> 0 from the curvature (2.37); the delay
    margin from the axis crossings (:func:`delay_margin`); comfort from the simulated step response.
    """
    x = np.asarray(x, dtype=float)
    if corners is None:
        chains, n_all = certification_chains(problem, mixed, seed)
    else:
        chains, n_all = list(corners), n_all if n_all is not None else len(corners)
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
        g2 = TruckResponse.build(problem, chains, omega, gains=x).gain2(np.ones(1))[0]   # (C, W)
        # the limit w -> 0: the curvature (2.37) exactly for the chains of one delay (three networks); for
        # the others the grid's lowest point W_MIN, where the field is c2 + O(W_MIN^2)
        c2 = np.full(len(chains), -np.inf)
        for idx in group_by_delays(chains):
            if len({t for _, _, t in chains[idx[0]]}) <= 1:
                c2[idx] = low_frequency_curvature(network_for(problem, [chains[c] for c in idx], x))
        worst_f = float(max(field_of_gain(g2, omega)[0].max(), c2.max()))
        envelope = np.sqrt(g2.max(axis=0))
        k = int(np.argmax(envelope))
        peak, peak_w = float(envelope[k]), float(omega[k])
        if 0 < k < len(omega) - 1:       # the peak between its grid neighbours, on the chain that holds it
            c = int(np.argmax(g2[:, k]))
            fine = np.linspace(omega[k - 1], omega[k + 1], 41)
            gf = np.sqrt(TruckResponse.build(problem, [chains[c]], fine, gains=x).gain2(np.ones(1))[0, 0])
            j = int(np.argmax(gf))
            if gf[j] > peak:
                peak, peak_w = float(gf[j]), float(fine[j])
                worst_f = max(worst_f, float((gf[j] ** 2 - 1) / min(fine[j] ** 2, 1.0)))
        bands = bands_above_one(omega, envelope)
        band = max(bands, key=lambda b: b[1] - b[0]) if bands else None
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
                  len(chains), (n_all or 0) - len(chains), reasons=reasons)


# ---- the identifier's model against the prior (5.27)-(5.35) ------------------------------------------------
# The band where the recorded traffic's speed perturbations hold their energy (OpenACC: periods of 6 s to
# 2 min; the certificate check measures amplification where the predecessor's spectrum is above 10 % of its
# peak, which lies inside it).
VALIDATION_BAND = (0.05, 1.0)
# The prediction error a chain inside the prior can have: the prior's delay half-width (0.1 s) times the
# largest acceleration of ordinary traffic (2 m/s^2) — the speed a model with a delay that much off mispredicts
# — plus the speed noise of the data (0.1 m/s, GNSS/radar speed).
A_TRAFFIC_MPS2 = 2.0
SPEED_NOISE_MPS = 0.1


def model_error_limit(prior: HumanPrior) -> float:
    """[m/s] the largest identifier prediction RMS of a chain inside ``prior`` (see A_TRAFFIC_MPS2)."""
    return 0.5 * (prior.tau[1] - prior.tau[0]) * A_TRAFFIC_MPS2 + SPEED_NOISE_MPS


@dataclass(frozen=True)
class FittedModel:
    """The identifier's model (5.27) of one sender: v_(truck-1) from the sender's speed v_p, ARX a_1..a_N,
    b_1..b_N at sample time ``dt`` [s], the sender ``link_length`` links ahead of the truck, and the RMS of its
    predictions since it was fitted [m/s]."""

    sender: int
    link_length: int
    a: tuple
    b: tuple
    dt: float = 0.1
    prediction_rms: float = math.nan

    def response(self, omega: np.ndarray) -> np.ndarray:
        """H(e^{j w dt}) = sum_q b_q z^-q / (1 + sum_q a_q z^-q) (5.27)."""
        z = np.exp(-1j * np.asarray(omega, dtype=float) * self.dt)
        q = np.arange(1, len(self.a) + 1)
        zq = z[:, None] ** q[None, :]
        return (zq @ np.asarray(self.b, dtype=float)) / (1.0 + zq @ np.asarray(self.a, dtype=float))


@dataclass(frozen=True)
class ModelCheck:
    """Whether a fitted model is consistent with the prior on the data (see :func:`validate_model`)."""

    sender: int
    validated: bool
    prediction_rms: float
    rms_limit: float
    worst_ratio: float          # max over the band of |H| / the prior's envelope (outside: < lo or > hi)
    reasons: tuple = ()

    def as_dict(self) -> dict:
        return {"sender": self.sender, "validated": self.validated, "prediction_rms_mps": self.prediction_rms,
                "rms_limit_mps": self.rms_limit, "worst_envelope_ratio": self.worst_ratio,
                "reasons": list(self.reasons)}


def prior_envelope(prior: HumanPrior, vprime: float, humans: int, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """min and max over the prior of |G| of a chain of ``humans`` vehicles (2.8) on ``omega``: the chain's
    transfer is the product of its link transfer functions (2.21), each vehicle's own draw, so the envelope is
    the per-vehicle envelope over the box's 3-level grid (plant-stable samples) to the power ``humans``."""
    levels = [sorted({lo, 0.5 * (lo + hi), hi}) for lo, hi in (prior.alpha, prior.beta, prior.tau)]
    samples = tuple(product(*levels))
    stable = [smp for smp, ok in zip(samples, _stable_samples(samples, float(vprime))) if ok]
    if not stable:
        raise DesignError(f"prior: no plant-stable sample at vprime {vprime:.3f}")
    lin = LinearNetwork.from_links([(k + 1, k, a, b, t) for k, (a, b, t) in enumerate(stable)], vprime,
                                   len(stable) + 1)
    T = np.abs(link_transfer_functions(lin, 1j * np.asarray(omega, dtype=float))[:, 0])
    return T.min(axis=0) ** humans, T.max(axis=0) ** humans


def validate_model(model: FittedModel, prior: HumanPrior, vprime: float, tolerance: float = 0.1,
                   band: tuple[float, float] = VALIDATION_BAND, points: int = 60,
                   rms_limit: float | None = None) -> ModelCheck:
    """Is the identifier's model of a sender (5.27) consistent with the prior the design was certified over?

    Validated iff (1) its prediction RMS since the fit is at most ``rms_limit`` (default
    :func:`model_error_limit`) and (2) its gain
    |H(j w)| from the sender to the truck's predecessor lies, on ``band``, inside the prior's envelope for the
    link_length - 1 vehicles between them (:func:`prior_envelope`), widened by ``tolerance``. Then the data
    behave like a chain the certificate covered; otherwise the certificate holds for the prior only."""
    reasons = []
    limit = model_error_limit(prior) if rms_limit is None else float(rms_limit)
    rms = float(model.prediction_rms)
    if not model.a or not model.b:
        return ModelCheck(model.sender, False, rms, limit, math.nan, ("no fitted model",))
    if not (math.isfinite(rms) and rms <= limit):
        reasons.append(f"prediction RMS {rms:.3g} m/s above {limit:.3g} m/s")
    omega = np.geomspace(band[0], band[1], points)
    lo, hi = prior_envelope(prior, vprime, model.link_length - 1, omega)
    g = np.abs(model.response(omega))
    ratio = np.maximum(g / (hi * (1 + tolerance)), (lo * (1 - tolerance)) / np.maximum(g, 1e-12))
    worst = float(ratio.max())
    if worst > 1.0:
        k = int(np.argmax(ratio))
        reasons.append(f"|H| {g[k]:.3f} at {omega[k]:.3f} rad/s outside the prior's [{lo[k]:.3f}, {hi[k]:.3f}] "
                       f"(+-{tolerance:.0%})")
    return ModelCheck(model.sender, not reasons, rms, limit, worst, tuple(reasons))


def fitted_peak(problem: DesignProblem, x: np.ndarray, model: FittedModel, points: int = 400) -> tuple[float, float]:
    """Peak of |G_n,0(j w)| and its frequency with the vehicle in between replaced by the identifier's model
    of the farthest sender (2.21): for n_max = 2, G_1,0 = H, the fitted transfer from the sender to the
    truck's predecessor, and G_2,0 = (N_1 H + N_2) / d_2 (the model alone fixes the chain only then)."""
    if problem.n_max != 2 or model.link_length != 2:
        raise DesignError(f"link_length: the fitted chain needs n_max = 2 and the model of the sender 2 ahead "
                          f"(n_max {problem.n_max}, model link_length {model.link_length})")
    omega = omega_grid(problem, points)
    s = 1j * omega
    lin = _truck_only(problem, np.asarray(x, dtype=float))
    rows = lin.links_of(2)
    N = link_numerators(lin, s)[rows, 0]                  # (2, W): radar (source 1) first, then source 0
    d = characteristic_functions(lin, s)[2, 0]
    g = np.abs((N[0] * model.response(omega) + N[1]) / d)
    k = int(np.argmax(g))
    return float(g[k]), float(omega[k])


def vprime_at_speed(v: float, v_max: float, h_st: float, h_go: float) -> float:
    """V'(h*) at the equilibrium gap h* = V^-1(v) of the cosine range policy (2.9), (2.11)."""
    from ..models.range_policy import RangePolicy
    rp = RangePolicy(v_max, h_st, h_go)
    v = min(max(v, 0.02 * v_max), 0.98 * v_max)     # V' = 0 at rest and at v_max: design at the nearest speed
    return float(rp.slope(rp.gap(v)))
