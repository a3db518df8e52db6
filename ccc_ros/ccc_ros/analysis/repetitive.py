"""Infinite chains with a repetitive connectivity pattern (2.38)-(2.42), Theorem 6.

Every vehicle uses the same links of lengths 1..l, T_k(s) = T_i,i-k(s); then G_i,0 = sum_k T_k G_i-k,0
(2.39), i.e. the vector recursion G_i = P(s) G_i-1 with the companion matrix P (2.40)-(2.41). The
disturbance dies out along the infinite chain iff every eigenvalue of P(j w) has modulus < 1 for all
w > 0 (2.42). At w = 0 one eigenvalue is 1 (sum_k T_k(0) = 1), so the verdict near w = 0 is taken from
(rho(w)^2 - 1) / w^2 at the lowest scanned frequency, as for the HTTF. The pattern vehicle must also be
plant stable (Theorem 3).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linear_network import LinearNetwork
from .roots import plant_stability
from .string_stability import W_MIN, gain_bound_frequency
from .transfer import link_transfer_functions


def pattern_transfer_functions(lin: LinearNetwork, vehicle: int | None, s) -> np.ndarray:
    """T_k(s), k = 1..l, of the links of ``vehicle`` (the repeated pattern, 2.38); shape (l, G, S)."""
    i = lin.tail if vehicle is None else vehicle
    rows = lin.links_of(i)
    spans = lin.span[rows]
    T_all = link_transfer_functions(lin, s)[rows]
    T = np.zeros((int(spans.max()),) + T_all.shape[1:], dtype=complex)
    T[spans - 1] = T_all
    return T


def companion_matrix(T: np.ndarray) -> np.ndarray:
    """P(s) of (2.41): first row T_1..T_l, ones on the sub-diagonal; T shape (l, ...) -> (..., l, l)."""
    ell = T.shape[0]
    P = np.zeros(T.shape[1:] + (ell, ell), dtype=complex)
    P[..., 0, :] = np.moveaxis(T, 0, -1)
    for k in range(1, ell):
        P[..., k, k - 1] = 1.0
    return P


def spectral_radius(T: np.ndarray) -> np.ndarray:
    """max_k |lambda_k(P)| of (2.42), shape T.shape[1:]."""
    ell = T.shape[0]
    if ell == 1:
        return np.abs(T[0])
    if ell == 2:
        r = np.sqrt(T[0] ** 2 + 4 * T[1])
        return np.maximum(np.abs(T[0] + r), np.abs(T[0] - r)) / 2
    return np.abs(np.linalg.eigvals(companion_matrix(T))).max(axis=-1)


@dataclass
class Theorem6:
    """Verdict of Theorem 6 (2.42), with plant stability of the pattern vehicle."""

    attenuates: bool
    plant_stable: bool
    sup_radius: float
    peak_omega: float
    low_frequency_slope: float

    def as_dict(self) -> dict:
        """JSON-friendly summary."""
        return dict(self.__dict__)


def theorem6_field(lin: LinearNetwork, omega: np.ndarray, vehicle: int | None = None):
    """max over w of (rho(P(j w))^2 - 1) / min(w^2, 1) (2.42) on a grid of design points; negative iff attenuation.

    Returns (field (G,), arg-max frequency (G,)); ``omega`` should start at a small w (e.g. W_MIN).
    """
    rho = spectral_radius(pattern_transfer_functions(lin, vehicle, 1j * omega))
    f = (rho ** 2 - 1.0) / np.minimum(omega ** 2, 1.0)
    k = np.argmax(f, axis=1)
    return f[np.arange(len(k)), k], omega[k]


def theorem6(lin: LinearNetwork, vehicle: int | None = None, points: int = 4000) -> Theorem6:
    """Theorem 6 (2.42) for the links of ``vehicle`` (default: the tail) repeated along an infinite chain."""
    i = lin.tail if vehicle is None else vehicle
    plant = plant_stability(lin)
    stable = bool(plant.roots[i][0].real < -1e-9)
    omega = np.geomspace(W_MIN, gain_bound_frequency(lin) * 2, points)
    rho = spectral_radius(pattern_transfer_functions(lin, i, 1j * omega))[0]
    slope = float((rho[0] ** 2 - 1) / omega[0] ** 2)
    k = int(np.argmax(rho))
    sup = float(rho[k])
    attenuates = bool(stable and slope < 0 and sup < 1.0)
    return Theorem6(attenuates=attenuates, plant_stable=stable, sup_radius=max(sup, 1.0),
                    peak_omega=float(omega[k]) if sup >= 1 else 0.0, low_frequency_slope=slope)


def m2_intersection_network(n: int, alpha1: float, beta1: float, tau: float, alpha2, beta2, sigma: float,
                            vprime: float = np.pi / 2) -> LinearNetwork:
    """M2 intersections of size n (Fig. 2.13): human vehicle 1, CCC vehicles 2..n with links to i-1
    (alpha1, beta1, tau) and i-2 (alpha2, beta2, sigma) — the repetitive pattern of Theorem 6 with l = 2."""
    links = [(1, 0, alpha1, beta1, tau)]
    for i in range(2, n + 1):
        links += [(i, i - 1, alpha1, beta1, tau), (i, i - 2, alpha2, beta2, sigma)]
    kinds = ("head", "human") + ("ccc",) * (n - 1)
    return LinearNetwork.from_links(links, vprime, n + 1, kinds)
