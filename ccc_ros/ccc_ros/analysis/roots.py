"""Characteristic roots of the delayed chain and plant stability (Theorem 3, 2.31).

The network (2.18) is block lower triangular (forward-looking links), so its characteristic function is the
product of one quasi-polynomial per follower,

    d_i(s) = s^2 + sum_k (kappa_ik s + phi_ik) e^{-s xi_ik}        (denominator of 2.23),

and the network is plant stable iff every d_i has all its (infinitely many) roots in Re s < 0.

:func:`spectral_roots` discretises the infinitesimal generator of the delay equation
y'' + sum_k (kappa_k y'(t - xi_k) + phi_k y(t - xi_k)) = 0 on Chebyshev points of [-xi_max, 0]
(pseudospectral collocation, Breda-Maset-Vermiglio); its rightmost eigenvalues converge spectrally to the
rightmost characteristic roots and are polished by Newton's method on d_i(s). :func:`rhp_root_count`
counts right-half-plane roots of many quasi-polynomials at once by the argument principle along the
imaginary axis (used for diagram masks; unreliable points fall back to the spectral method).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .linear_network import LinearNetwork

STABILITY_TOL = 1e-9  # a root with Re s > -STABILITY_TOL counts as not strictly stable (2.31)


def chebyshev(N: int) -> tuple[np.ndarray, np.ndarray]:
    """Chebyshev points x_j = cos(j pi / N) on [-1, 1] and the differentiation matrix (Trefethen)."""
    x = np.cos(np.pi * np.arange(N + 1) / N)
    c = np.ones(N + 1)
    c[0] = c[-1] = 2.0
    c *= (-1.0) ** np.arange(N + 1)
    X = x[:, None] - x[None, :]
    D = np.outer(c, 1.0 / c) / (X + np.eye(N + 1))
    D -= np.diag(D.sum(axis=1))
    return x, D


def _lagrange_row(nodes: np.ndarray, theta: float) -> np.ndarray:
    """Values at theta of the Lagrange basis on Chebyshev ``nodes`` (barycentric form)."""
    N = len(nodes) - 1
    w = (-1.0) ** np.arange(N + 1)
    w[0] *= 0.5
    w[-1] *= 0.5
    diff = theta - nodes
    hit = np.flatnonzero(np.abs(diff) < 1e-14)
    if hit.size:
        row = np.zeros(N + 1)
        row[hit[0]] = 1.0
        return row
    q = w / diff
    return q / q.sum()


def characteristic_value(s, kappa, phi, delay):
    """d(s) = s^2 + sum_k (kappa_k s + phi_k) e^{-s xi_k} (denominator of 2.23) and d'(s)."""
    s = np.asarray(s, dtype=complex)[..., None]
    kappa, phi, delay = (np.asarray(a, dtype=float) for a in (kappa, phi, delay))
    E = np.exp(-s * delay)
    d = s[..., 0] ** 2 + ((kappa * s + phi) * E).sum(-1)
    dd = 2 * s[..., 0] + ((kappa - delay * (kappa * s + phi)) * E).sum(-1)
    return d, dd


def spectral_roots(kappa, phi, delay, N: int = 32, polish: bool = True, count: int = 12) -> np.ndarray:
    """Rightmost characteristic roots of d(s) = 0 (2.31) for one follower; sorted by real part, descending.

    Args:
        kappa, phi, delay: the follower's links (2.20).
        N: number of Chebyshev intervals; the generator matrix has size 2 (N + 1).
        polish: refine the eigenvalues by Newton's method on d(s) (quadratic convergence).
        count: how many of the rightmost roots to return.
    """
    kappa, phi, delay = (np.atleast_1d(np.asarray(a, dtype=float)) for a in (kappa, phi, delay))
    tau = float(delay.max()) if delay.size else 0.0
    if tau <= 0.0:
        lam = np.roots([1.0, kappa.sum(), phi.sum()])
    else:
        x, D = chebyshev(N)
        nodes = tau * (x - 1.0) / 2.0  # nodes[0] = 0, nodes[N] = -tau
        D = D * (2.0 / tau)
        M = np.kron(D, np.eye(2))
        top = np.zeros((2, 2 * (N + 1)))
        top[0, 1] = 1.0  # y' = y' at theta = 0
        for k, p, xi in zip(kappa, phi, delay):
            ell = _lagrange_row(nodes, -xi)
            top[1, 0::2] -= p * ell
            top[1, 1::2] -= k * ell
        M[:2] = top
        lam = np.linalg.eigvals(M)
    lam = lam[np.argsort(-lam.real)][: max(count * 2, count + 4)]
    if polish and tau > 0.0:
        lam = _newton(lam, kappa, phi, delay)
    lam = _unique(lam)
    order = np.lexsort((-lam.imag, -np.round(lam.real, 10)))  # rightmost first, then Im > 0 first
    return lam[order][:count]


def _newton(lam: np.ndarray, kappa, phi, delay, iters: int = 30) -> np.ndarray:
    z = lam.astype(complex).copy()
    for _ in range(iters):
        d, dd = characteristic_value(z, kappa, phi, delay)
        step = np.where(np.abs(dd) > 0, d / np.where(dd == 0, 1, dd), 0)
        z = z - step
        if np.all(np.abs(step) < 1e-14 * (1 + np.abs(z))):
            break
    d, _ = characteristic_value(z, kappa, phi, delay)
    ok = np.abs(d) < 1e-8 * (1 + np.abs(z) ** 2)
    return np.where(ok, z, lam)


def _unique(lam: np.ndarray, tol: float = 1e-7) -> np.ndarray:
    out: list[complex] = []
    for z in lam:
        if all(abs(z - w) > tol * (1 + abs(z)) for w in out):
            out.append(z)
    return np.array(out, dtype=complex)


@dataclass
class PlantStability:
    """Verdict of Theorem 3 (2.31) with the rightmost root and the roots of each follower."""

    stable: bool
    rightmost_real: float
    rightmost_root: complex
    vehicle: int
    roots: dict[int, np.ndarray] = field(default_factory=dict)


def plant_stability(lin: LinearNetwork, point: int = 0, N: int = 32, count: int = 6) -> PlantStability:
    """Plant stability of the network (Theorem 3, 2.31): rightmost roots of every d_i, i = 1..n.

    Followers with identical links are solved once. ``point`` picks the design point of a gain grid. A
    vehicle without links (replayed from a recording) has no dynamics of its own and no d_i.
    """
    cache: dict[bytes, np.ndarray] = {}
    roots: dict[int, np.ndarray] = {}
    phi, kappa = lin.phi[:, min(point, lin.grid_size - 1)], lin.kappa[:, min(point, lin.grid_size - 1)]
    for i in np.unique(lin.follower).tolist():
        rows = lin.links_of(i)
        key = np.concatenate([kappa[rows], phi[rows], lin.delay[rows]]).tobytes()
        if key not in cache:
            cache[key] = spectral_roots(kappa[rows], phi[rows], lin.delay[rows], N=N, count=count)
        roots[i] = cache[key]
    best = max(roots, key=lambda i: roots[i][0].real)
    lead = complex(roots[best][0])
    return PlantStability(stable=bool(lead.real < -STABILITY_TOL), rightmost_real=float(lead.real),
                          rightmost_root=lead, vehicle=best, roots=roots)


def axis_grid(lin: LinearNetwork, points: int = 800) -> np.ndarray:
    """Frequencies 0..W on which the argument of every d_i(j w) has settled (w^2 > 2 |rest| beyond W)."""
    K = np.abs(lin.kappa).max(axis=1)
    F = np.abs(lin.phi).max(axis=1)
    Ks = np.bincount(lin.follower, weights=K, minlength=lin.n_vehicles).max()
    Fs = np.bincount(lin.follower, weights=F, minlength=lin.n_vehicles).max()
    W = 2.0 * (Ks + np.sqrt(Ks ** 2 + 2 * Fs)) + 1.0
    return np.linspace(0.0, W, points)


def rhp_root_count(d_axis: np.ndarray, max_step: float = np.pi / 3) -> tuple[np.ndarray, np.ndarray]:
    """Right-half-plane roots of quasi-polynomials s^2 + ... from samples of d(j w) on w = 0..W (2.31).

    Argument principle: for a retarded quasi-polynomial with principal term s^2 and no roots on the axis,
    N_rhp = 1 - Delta arg_{w: 0 -> W} d(j w) / pi once arg d has settled near pi (see :func:`axis_grid`).

    Args:
        d_axis: samples, shape (..., W) (last axis: frequency from 0 upwards).
        max_step: a phase step larger than this between samples marks the count as unreliable.

    Returns:
        (count, reliable): integer array (...,) and a boolean array; d(0) <= 0 or |d| ~ 0 on the axis
        (a root on or very near the imaginary axis) gives count >= 1 and reliable False where ambiguous.
    """
    d_axis = np.asarray(d_axis)
    if d_axis.ndim == 1:
        count, reliable = rhp_root_count(d_axis[None], max_step)
        return count[0], reliable[0]
    if not 0.0 < max_step <= np.pi / 2:
        return _phase_steps_count(d_axis, max_step)
    count, reliable = _reliable_count(d_axis, np.tan(max_step))
    if not reliable.all():
        bad = ~reliable
        count[bad], reliable[bad] = _phase_steps_count(d_axis[bad], max_step)
    return count, reliable


def _reliable_count(d_axis: np.ndarray, tan_max: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rhp_root_count` without a phase per sample, exact where the sampling is conclusive.

    With p_k = d_(k+1) conj(d_k), a phase step |arg p_k| < max_step (<= pi/2) is Re p_k > 0 and
    |Im p_k| < tan(max_step) Re p_k
    (no arctangent). Where every step is that small the unwrapped phase change is arg d(jW) - arg d(0) minus
    2 pi for each crossing of the negative real axis from below to above (consecutive samples both left of
    the axis, on opposite sides of it; arg's branch cut), plus 2 pi for each crossing the other way. Only the
    two end phases are arctangents. ``reliable`` False marks points the caller must count step by step."""
    d0, d1 = d_axis[..., :-1], d_axis[..., 1:]
    p = d1 * d0.conj()
    pr, pi_ = p.real, p.imag
    small = (pr > 0.0) & (np.abs(pi_) < tan_max * pr)
    reliable = small.all(axis=-1) & (d_axis[..., -1].real < 0.0)
    left = d_axis.real < 0.0
    below = np.signbit(d_axis.imag)
    both_left = left[..., :-1] & left[..., 1:]
    up = (both_left & below[..., :-1] & ~below[..., 1:]).sum(axis=-1)
    down = (both_left & ~below[..., :-1] & below[..., 1:]).sum(axis=-1)
    total = np.angle(d_axis[..., -1]) - np.angle(d_axis[..., 0]) - 2.0 * np.pi * (up - down)
    count = np.where(reliable, np.rint(1.0 - np.where(reliable, total, 0.0) / np.pi), 1).astype(int)
    return count, reliable


def _phase_steps_count(d_axis: np.ndarray, max_step: float) -> tuple[np.ndarray, np.ndarray]:
    """:func:`rhp_root_count` summing the phase of every sample step (any sampling, however coarse)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        steps = np.angle(d_axis[..., 1:] / d_axis[..., :-1])
    total = steps.sum(axis=-1)
    finite = np.isfinite(total)
    count = np.where(finite, np.rint(1.0 - np.where(finite, total, 0.0) / np.pi), 1).astype(int)
    end_phase = np.abs(np.angle(-d_axis[..., -1]))  # distance of arg d(jW) from pi
    reliable = (np.abs(steps).max(axis=-1) < max_step) & (end_phase < np.pi / 2)
    reliable &= np.isfinite(total)
    return count, reliable
