"""Robustness against delays: where the string-stable domain of the varied gains vanishes (Fig. 2.7, 2.9,
2.11, 2.13).

The domain {(beta, alpha): plant stable and sup_w |G(jw)| < 1} (Theorems 3-4, 2.31/2.33) is non-empty iff
the minimum over the gains of the string field max_w (|G|^2 - 1) / min(w^2, 1) (see
:func:`~.string_stability.string_field`) over the plant-stable gains is negative. :func:`best_gains`
finds that minimum by a grid search followed by Nelder-Mead; :func:`vanishing_delay` bisects the delay at
which it crosses zero.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import minimize

from .linear_network import LinearNetwork
from .roots import STABILITY_TOL, plant_stability
from .string_stability import W_MIN, gain_bound_frequency, string_field


@dataclass(frozen=True)
class BestGains:
    """The most string-stable gains found: field < 0 means a non-empty string-stable domain."""

    field: float
    beta: float
    alpha: float
    omega: float


def _point_field(lin: LinearNetwork, rows, beta: float, alpha: float, omega: np.ndarray) -> tuple[float, float]:
    lg = lin.take([0]).with_gains(rows, alpha, beta)
    if plant_stability(lg, N=24, count=2).rightmost_real >= -STABILITY_TOL:
        return np.inf, 0.0
    f, w = string_field(lg, omega)
    return float(f[0]), float(w[0])


def best_gains(lin: LinearNetwork, rows, beta_lim, alpha_lim, points: int = 41, omega_points: int = 600,
               refine: bool = True) -> BestGains:
    """Minimum of the string field (2.33) over plant-stable gains (2.31) of the links ``rows`` in the box."""
    from .diagram import compute_diagram

    rows = np.atleast_1d(rows)
    base = lin.take([0])
    bound = base.with_gains(rows, max(map(abs, alpha_lim)), max(map(abs, beta_lim)))
    omega = np.geomspace(W_MIN, gain_bound_frequency(bound), omega_points)
    d = compute_diagram(base, rows, beta_lim, alpha_lim, (points, points), omega_points=omega_points // 2,
                        trace=False, field_everywhere=True)
    masked = np.where(d.plant_stable, d.string_field, np.inf)
    ka, kb = np.unravel_index(np.argmin(masked), masked.shape)
    best = BestGains(np.inf, np.nan, np.nan, np.nan)
    if np.isfinite(masked[ka, kb]):
        val, w = _point_field(base, rows, d.beta[kb], d.alpha[ka], omega)
        best = BestGains(val, float(d.beta[kb]), float(d.alpha[ka]), w)
    if not refine or not np.isfinite(best.field):
        return best

    def obj(x):
        b, a = x
        if not (beta_lim[0] <= b <= beta_lim[1] and alpha_lim[0] <= a <= alpha_lim[1]):
            return 1e6
        return _point_field(base, rows, b, a, omega)[0]

    res = minimize(obj, [best.beta, best.alpha], method="Nelder-Mead",
                   options={"xatol": 1e-4, "fatol": 1e-7, "maxiter": 300,
                            "initial_simplex": [[best.beta, best.alpha], [best.beta + 0.05, best.alpha],
                                                [best.beta, best.alpha + 0.05]]})
    if res.fun < best.field:
        val, w = _point_field(base, rows, res.x[0], res.x[1], omega)
        best = BestGains(val, float(res.x[0]), float(res.x[1]), w)
    return best


def vanishing_delay(build: Callable[[float], tuple[LinearNetwork, np.ndarray]], lo: float, hi: float,
                    beta_lim, alpha_lim, tol: float = 2e-3, points: int = 41) -> float:
    """Delay in [lo, hi] at which the string-stable domain vanishes (bisection on best_gains(...).field < 0).

    ``build(delay)`` returns the network and the varied rows; the domain must exist at ``lo`` and not at
    ``hi``; raises ValueError otherwise.
    """
    def exists(x: float) -> bool:
        lin, rows = build(x)
        return best_gains(lin, rows, beta_lim, alpha_lim, points).field < 0

    if not exists(lo) or exists(hi):
        raise ValueError(f"the domain must exist at {lo} and not at {hi}")
    while hi - lo > tol:
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if exists(mid) else (lo, mid)
    return 0.5 * (lo + hi)
