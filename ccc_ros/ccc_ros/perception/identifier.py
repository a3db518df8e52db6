"""Network-dynamics identifier (dissertation 5.27)-(5.35): a stable ARX model from v_p to v_{i−1}.

Model (5.27)-(5.28): v̂(t_k) = Σ_{q=1}^{N} ( −a_q v̂(t_{k−q}) + b_q v_p(t_{k−q}) ), N = 2 n̂ (output error: the
a-part runs on the model's own past outputs). Cost (5.29): J = ‖v − v̂‖₂/(Δ+1) + c1 ‖v − v̂‖∞ + c2 ‖θ_b‖₂
over the window (5.1). Stability constraint (5.30) is met by construction: the denominators come from a pool
of M sampled root sets inside the unit circle (conjugate pairs, 5.31) turned into coefficients (5.32),
clustered by k-means to K representatives; then L alternating steps of (5.33) (best representative for the
current θ_b) and (5.34)-(5.35) (a gradient step on θ_b whose step size ρ is halved until J does not increase).

Choices the dissertation leaves open (docs/perception.md gives the reasons and the measured effect):
- roots: magnitude uniform in [0.80, 0.995] and real part uniform in [0, 1) (the paper's "magnitude and real
  part" sampling). At δt = 0.1 s, car-following time constants of 0.5–20 s put the discrete poles at
  exp(−δt/T) ∈ [0.82, 0.995]; uniform magnitudes in [0, 1) would give almost only sub-second modes, and a
  negative real part is a mode at the Nyquist frequency, which no car-following chain has.
- the k-means centroids of stable polynomials need not be stable (the set is not convex for N ≥ 3), so each
  representative is the pool member nearest to its centroid.
- M = 4000, K = 40, L = 60, c1 = 0.02, c2 = 1e-3; ρ starts at 1, is halved until (5.35) holds (at most 40
  halvings) and doubled after each accepted step; θ_b^(0) by least squares per representative (the paper's
  random start is kept as ``init="random"``).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np


class IdentifierError(ValueError):
    """An impossible identifier setting or too little data."""


def coefficients_from_roots(lam: np.ndarray) -> np.ndarray:
    """a_q = Σ_{q-subsets} λ_{i1}···λ_{iq} (5.32): char. polynomial Π(z + λ_i) = z^N + Σ a_q z^{N−q} (5.31).

    Returns the real coefficients a_1..a_N (the imaginary parts cancel for conjugate pairs).
    """
    lam = np.asarray(lam, dtype=complex)
    a = np.array([sum(np.prod(c) for c in combinations(lam, q)) for q in range(1, len(lam) + 1)])
    return a.real


def sample_denominators(order: int, count: int, rng: np.random.Generator,
                        magnitude: tuple[float, float] = (0.80, 0.995)) -> np.ndarray:
    """Candidate pool of (5.31)-(5.32): ``count`` rows of a_1..a_N, every root of z^N + Σ a_q z^{N−q} in |z| < 1.

    Half the roots are drawn as (magnitude r, real part x); x ≥ r gives a real root x and an independent
    real partner, otherwise the pair x ± i sqrt(r² − x²). Poles z = −λ, so λ = −z enters (5.32).
    """
    if order < 2 or order % 2:
        raise IdentifierError(f"order: {order} must be an even number >= 2 (N = 2 n̂)")
    half = order // 2
    r = rng.uniform(*magnitude, (count, half))
    x = rng.uniform(0.0, 1.0, (count, half))
    real = x >= r
    partner = rng.uniform(magnitude[0], magnitude[1], (count, half))
    imag = np.sqrt(np.maximum(r * r - x * x, 0.0))
    z1 = np.where(real, x + 0j, x + 1j * imag)
    z2 = np.where(real, partner + 0j, x - 1j * imag)
    z = np.concatenate([z1, z2], axis=1)
    # np.poly(z) = [1, a_1, ..., a_N] for Π(s − z_i): identical to (5.32) with λ = −z
    return np.array([np.poly(row).real[1:] for row in z])


def is_stable(a: np.ndarray) -> bool:
    """All roots of z^N + Σ a_q z^{N−q} strictly inside the unit circle (constraint of 5.30)."""
    return bool(np.all(np.abs(np.roots(np.r_[1.0, a])) < 1.0))


def simulate(a: np.ndarray, b: np.ndarray, u: np.ndarray, y_init: np.ndarray) -> np.ndarray:
    """Run (5.27) in output-error form over the input u; the first N outputs are the given y_init."""
    n = len(a)
    u = np.asarray(u, dtype=float)
    y = np.empty(len(u))
    y[:n] = y_init[:n]
    if len(u) <= n:
        return y[:len(u)]
    from scipy.signal import lfilter, lfiltic   # here, not at the top: see _basis
    den = np.r_[1.0, a]
    num = np.r_[0.0, b]
    zi = lfiltic(num, den, y[n - 1::-1], u[n - 1::-1])
    y[n:], _ = lfilter(num, den, u[n:], zi=zi)
    return y


@dataclass(frozen=True)
class IdentifierConfig:
    """Settings of (5.29)-(5.35); none are given in the dissertation (module docstring: the choices).

    Args:
        c1: weight of the peak error ‖e‖∞ in (5.29).
        c2: weight of ‖θ_b‖₂ in (5.29) (against over-fitting).
        pool: M, candidate denominators sampled per order.
        clusters: K, k-means representatives.
        iterations: L, alternating steps of (5.33)-(5.34).
        step: initial ρ of (5.34), halved until (5.35) holds.
        magnitude: range of the sampled root magnitudes.
        seed: sampler / k-means seed (deterministic fits).
        init: "ls" (least-squares θ_b^(0) per representative) or "random" (the dissertation's start).
        refine: after the L steps, also try every pool member of the ``refine_clusters`` clusters whose
            representatives fit best (least-squares θ_b, then the same alternation) and keep the result if
            J is lower — a second, finer (5.33) (not in the dissertation; off reproduces it exactly).
        refine_clusters: how many of the best clusters the refinement searches.
    """

    c1: float = 0.02
    c2: float = 1e-3
    pool: int = 4000
    clusters: int = 40
    iterations: int = 60
    step: float = 1.0
    magnitude: tuple[float, float] = (0.80, 0.995)
    seed: int = 9
    init: str = "ls"
    refine: bool = True
    refine_clusters: int = 4


@dataclass
class ArxModel:
    """A fitted model (5.27): denominators a_1..a_N, numerators b_1..b_N, cost J (5.29) on its window."""

    a: np.ndarray
    b: np.ndarray
    cost: float
    rms_mps: float
    history: list = field(default_factory=list)

    @property
    def order(self) -> int:
        """N."""
        return len(self.a)

    @property
    def dc_gain(self) -> float:
        """Steady-state gain of (5.27), Σ b / (1 + Σ a) from v_p to v_{i−1} (1 for a chain in equilibrium)."""
        return float(np.sum(self.b) / (1.0 + np.sum(self.a)))

    def predict(self, u: np.ndarray, y_init: np.ndarray) -> np.ndarray:
        """Free-run prediction (5.27) over the input u from the first N values of y_init."""
        return simulate(self.a, self.b, u, y_init)


class ModelPredictor:
    """Runs a frozen :class:`ArxModel` forward one sample at a time (5.27), from its own past outputs."""

    def __init__(self, model: ArxModel, y_past: np.ndarray, u_past: np.ndarray) -> None:
        n = model.order
        self.model = model
        self._y = list(np.asarray(y_past, float)[-n:][::-1])   # newest first
        self._u = list(np.asarray(u_past, float)[-n:][::-1])

    def step(self, u_now: float) -> float:
        """(5.27): predict v̂(t_k) from v̂(t_{k−1..k−N}) and v_p(t_{k−1..k−N}); then store v_p(t_k)."""
        m = self.model
        y = float(-np.dot(m.a, self._y) + np.dot(m.b, self._u))
        self._y = [y] + self._y[:-1]
        if np.isfinite(u_now):
            self._u = [float(u_now)] + self._u[:-1]
        else:
            self._u = [self._u[0]] + self._u[:-1]
        return y


class NetworkIdentifier:
    """Network-dynamics identifier (5.27)-(5.35) with a per-order cached candidate pool.

    Args:
        config: :class:`IdentifierConfig`.
    """

    def __init__(self, config: IdentifierConfig | None = None) -> None:
        self.config = config or IdentifierConfig()
        self._reps: dict[int, np.ndarray] = {}
        self._clusters: dict[int, list[np.ndarray]] = {}

    def representatives(self, order: int) -> np.ndarray:
        """K stable representative denominators for order N (pool (5.31)-(5.32) → k-means → nearest member)."""
        if order not in self._reps:
            c = self.config
            rng = np.random.default_rng(c.seed + order)
            pool = sample_denominators(order, c.pool, rng, c.magnitude)
            k = min(c.clusters, len(pool))
            from scipy.cluster.vq import kmeans2   # here, not at the top: see _basis
            centroids, labels = kmeans2(pool, k, minit="++", seed=c.seed + order)
            reps, clusters = [], []
            for m in range(k):
                members = np.flatnonzero(labels == m)
                if len(members) == 0:
                    continue
                d = np.sum((pool[members] - centroids[m]) ** 2, axis=1)
                reps.append(pool[members[np.argmin(d)]])
                clusters.append(pool[members])
            self._reps[order] = np.array(reps)
            self._clusters[order] = clusters
        return self._reps[order]

    def cost(self, e: np.ndarray, b: np.ndarray) -> float:
        """J of (5.29) from the error vector over the window and θ_b."""
        c = self.config
        return float(np.linalg.norm(e) / len(e) + c1_term(c.c1, e) + c.c2 * np.linalg.norm(b))

    def _basis(self, a: np.ndarray, u: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """v̂ = free + G θ_b for fixed θ_a: free response from the measured first N outputs, G's columns the
        responses of 1/A(z) to u delayed by q (rows: samples N..end)."""
        # scipy.signal is imported by the fits that need it: every node process imports this module (the
        # planner for its types) and its import costs about a second of start-up CPU
        from scipy.signal import lfilter, lfiltic
        n = len(a)
        den = np.r_[1.0, a]
        zi = lfiltic([1.0], den, y[n - 1::-1])
        free, _ = lfilter([1.0], den, np.zeros(len(u) - n), zi=zi)
        shifted = np.stack([u[n - q:len(u) - q] for q in range(1, n + 1)])   # row q-1: u(k − q), k = n..
        g = lfilter([1.0], den, shifted, axis=1).T
        return free, g

    def fit(self, u: np.ndarray, y: np.ndarray, order: int) -> ArxModel:
        """Fit (5.27) of order N to input v_p = u and output v_{i−1} = y over one window (5.29)-(5.35).

        Raises:
            IdentifierError: fewer than 3 N samples or non-finite data.
        """
        c = self.config
        u = np.asarray(u, dtype=float)
        y = np.asarray(y, dtype=float)
        if len(u) != len(y) or len(u) < 3 * order:
            raise IdentifierError(f"need equal-length windows of >= {3 * order} samples, got {len(u)}, {len(y)}")
        if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
            raise IdentifierError("non-finite samples in the identification window")
        reps = self.representatives(order)
        target = y[order:]
        a, b, history = self._alternate(reps, u, y, order, target)
        if c.refine:
            ranked = np.argsort([self._ls_cost(rep, u, y, order, target) for rep in reps])
            members = np.concatenate([self._clusters[order][k] for k in ranked[:c.refine_clusters]])
            a2, b2, h2 = self._alternate(members, u, y, order, target, max_iter=c.iterations // 3)
            if h2[-1] < history[-1]:
                a, b, history = a2, b2, history + h2
        free, g = self._basis(a, u, y)
        e = np.r_[np.zeros(order), target - free - g @ b]
        return ArxModel(a=a.copy(), b=b.copy(), cost=self.cost(e, b),
                        rms_mps=float(np.sqrt(np.mean(e[order:] ** 2))), history=history)

    def _ls_cost(self, a: np.ndarray, u: np.ndarray, y: np.ndarray, order: int, target: np.ndarray) -> float:
        """J (5.29) of denominator a with its least-squares θ_b."""
        free, g = self._basis(a, u, y)
        gg = g.T @ g
        b = np.linalg.solve(gg + (1e-8 * np.trace(gg) / order + 1e-12) * np.eye(order), g.T @ (target - free))
        return self.cost(np.r_[np.zeros(order), target - free - g @ b], b)

    def _alternate(self, cands: np.ndarray, u: np.ndarray, y: np.ndarray, order: int, target: np.ndarray,
                   max_iter: int | None = None) -> tuple[np.ndarray, np.ndarray, list]:
        """θ_b^(0), then alternating (5.33) over ``cands`` and gradient steps (5.34)-(5.35) on θ_b."""
        c = self.config
        bases = [self._basis(a, u, y) for a in cands]
        n_total = len(y)

        def j_of(k: int, b: np.ndarray) -> tuple[float, np.ndarray]:
            free, g = bases[k]
            e = np.r_[np.zeros(order), target - free - g @ b]
            return self.cost(e, b), e

        if c.init == "random":
            b = np.random.default_rng(c.seed).normal(0.0, 0.1, order)
        else:
            best = (np.inf, None)
            for k, (free, g) in enumerate(bases):
                gg = g.T @ g
                reg = 1e-8 * np.trace(gg) / order + 1e-12
                bk = np.linalg.solve(gg + reg * np.eye(order), g.T @ (target - free))
                jk, _ = j_of(k, bk)
                if jk < best[0]:
                    best = (jk, bk)
            b = best[1]
        history = []
        k_best = 0
        rho = c.step
        for _ in range(c.iterations if max_iter is None else max(max_iter, 1)):
            costs = [j_of(k, b)[0] for k in range(len(cands))]              # (5.33)
            k_best = int(np.argmin(costs))
            j0, e = j_of(k_best, b)
            free, g = bases[k_best]
            eg = e[order:]
            grad = -(g.T @ eg) / (np.linalg.norm(e) * n_total + 1e-300)     # ∂ ‖e‖₂/(Δ+1)
            grad -= c.c1 * _peak_gradient(eg, g)                            # ∂ c1 ‖e‖∞ (smoothed)
            nb = np.linalg.norm(b)
            if nb > 0:
                grad += c.c2 * b / nb                                       # ∂ c2 ‖θ_b‖₂
            j1 = j0
            for _h in range(40):                                            # (5.34) with (5.35)
                b_new = b - rho * grad
                j1, _ = j_of(k_best, b_new)
                if j1 <= j0:
                    b = b_new
                    rho *= 2.0                                              # grow after a success
                    break
                rho *= 0.5
            history.append(min(j0, j1))
        return cands[k_best], b, history


def _peak_gradient(e: np.ndarray, g: np.ndarray, p: float = 16.0) -> np.ndarray:
    """Gradient of ‖e‖_p (p = 16) w.r.t. θ_b, with e = target − G θ_b: a smooth stand-in for ∂‖e‖∞.

    The subgradient of the ∞-norm (one sample's row) is rarely a descent direction of (5.29), so the
    halving of (5.35) would reject every step; the p-norm gradient spreads over the near-peak samples.
    (5.35) is still checked with the true J.
    """
    a = np.abs(e)
    top = a.max()
    if top <= 0:
        return np.zeros(g.shape[1])
    r = (a / top) ** (p - 1) * np.sign(e)
    norm_p = top * np.sum((a / top) ** p) ** (1.0 / p)
    return (r @ g) * (top / norm_p) ** (p - 1)


def c1_term(c1: float, e: np.ndarray) -> float:
    """c1 ‖e‖∞ of (5.29)."""
    return c1 * float(np.max(np.abs(e))) if len(e) else 0.0


_WORKER_IDENTIFIERS: dict = {}          # per process: one identifier (and its candidate pools) per config


def worker_identifier(config: IdentifierConfig, orders=()) -> NetworkIdentifier:
    """The identifier of ``config`` kept in this process, with the candidate pools of ``orders`` built."""
    identifier = _WORKER_IDENTIFIERS.get(config)
    if identifier is None:
        identifier = _WORKER_IDENTIFIERS[config] = NetworkIdentifier(config)
    for order in orders:
        identifier.representatives(order)
    return identifier


def fit_in_process(config: IdentifierConfig, u: np.ndarray, y: np.ndarray, order: int) -> ArxModel | None:
    """:meth:`NetworkIdentifier.fit` for a worker process (perception_node fits beside its 10 Hz ticks): one
    identifier per config is kept in the process (:func:`worker_identifier`), so its candidate pools are built
    once; None where the data cannot be fitted (IdentifierError)."""
    identifier = worker_identifier(config)
    try:
        return identifier.fit(u, y, order)
    except IdentifierError:
        return None
