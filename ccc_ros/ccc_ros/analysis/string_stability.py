"""Head-to-tail L2 string stability (Theorem 4, 2.33): sup over w > 0 of |G_n,0(j w)|.

The search cannot miss a narrow peak: a peak of |G_n,0(j w)| of a plant-stable network comes from a
characteristic root lambda close to the imaginary axis and has a width of order |Re lambda| around
w = Im lambda, so the coarse logarithmic scan is augmented with Im lambda of the rightmost roots of every
follower (:mod:`.roots`) before each local maximum is refined by bounded Brent iterations. Beyond
:func:`gain_bound_frequency` every follower has sum_j |T_i,j(j w)| < 1, hence |G_n,0(j w)| < 1 there
(induction along the chain), so the scan range is finite and exhaustive. Near w = 0, |G|^2 = 1 + c2 w^2
with c2 from the exact Taylor series (2.37): c2 > 0 means amplification of slow waves.

A network is called string stable only if it is also plant stable: |G| < 1 means nothing otherwise.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from .linear_network import LinearNetwork
from .roots import PlantStability, plant_stability
from .transfer import httf, low_frequency_curvature

W_MIN = 1e-3  # [rad/s] lowest scanned frequency; below it the series (2.37) decides


def gain_bound_frequency(lin: LinearNetwork) -> float:
    """w above which sum_j |T_i,j(j w)| < 1 for every follower (bound on (2.23)), so |G_n,0| < 1 (2.33).

    With B = sum |beta|, K = sum |kappa|, F = sum |phi| over a follower's links,
    |T| sum <= (B w + F) / (w^2 - K w - F) < 1  iff  w^2 - (B + K) w - 2F > 0.
    """
    b = np.abs(lin.beta).max(axis=1)
    k = np.abs(lin.kappa).max(axis=1)
    f = np.abs(lin.phi).max(axis=1)
    n = lin.n_vehicles
    B = np.bincount(lin.follower, weights=b, minlength=n)
    K = np.bincount(lin.follower, weights=k, minlength=n)
    F = np.bincount(lin.follower, weights=f, minlength=n)
    w = 0.5 * ((B + K) + np.sqrt((B + K) ** 2 + 8 * F))
    return float(w.max() * 1.01 + 1e-6)


def scan_frequencies(lin: LinearNetwork, points: int = 3000, extra=()) -> np.ndarray:
    """Log-spaced w in [W_MIN, gain_bound_frequency] plus the given extra frequencies, sorted."""
    w = np.geomspace(W_MIN, gain_bound_frequency(lin), points)
    extra = np.asarray([e for e in np.atleast_1d(extra) if W_MIN < e < w[-1]], dtype=float)
    return np.unique(np.concatenate([w, extra]))


@dataclass
class StringStability:
    """Verdict of Theorem 4 (2.33) for the tail (or a chosen vehicle), plant stability included."""

    vehicle: int
    string_stable: bool
    plant_stable: bool
    rightmost_root_real: float
    sup_gain: float
    peak_omega: float
    low_frequency_curvature: float
    max_local_gain: float
    max_local_omega: float
    amplifying_bands: list[tuple[float, float]] = field(default_factory=list)
    plant: PlantStability | None = None

    def as_dict(self) -> dict:
        """JSON-friendly summary (the ``ccc design check`` output)."""
        return {"vehicle": self.vehicle, "plant_stable": self.plant_stable,
                "rightmost_root_real": self.rightmost_root_real,
                "rightmost_root": [self.plant.rightmost_root.real, self.plant.rightmost_root.imag]
                if self.plant else None,
                "string_stable": self.string_stable, "sup_gain": self.sup_gain, "peak_omega": self.peak_omega,
                "low_frequency_curvature": self.low_frequency_curvature,
                "max_local_gain": self.max_local_gain, "max_local_omega": self.max_local_omega,
                "amplifying_bands": [list(b) for b in self.amplifying_bands]}


def gain(lin: LinearNetwork, omega, vehicle: int | None = None) -> np.ndarray:
    """|G_i,0(j w)| (2.32), shape (G, W)."""
    i = lin.tail if vehicle is None else vehicle
    return np.abs(httf(lin, 1j * np.asarray(omega, dtype=float), [i])[i])


def bands_above_one(omega: np.ndarray, g: np.ndarray) -> list[tuple[float, float]]:
    """Frequency intervals where |G| > 1 (ends linearly interpolated between samples)."""
    above = g > 1.0
    bands = []
    k = 0
    while k < len(g):
        if above[k]:
            m = k
            while m + 1 < len(g) and above[m + 1]:
                m += 1
            lo = omega[k] if k == 0 else np.interp(1.0, [g[k - 1], g[k]], [omega[k - 1], omega[k]])
            hi = omega[m] if m == len(g) - 1 else np.interp(1.0, [g[m + 1], g[m]], [omega[m + 1], omega[m]])
            bands.append((float(lo), float(hi)))
            k = m + 1
        else:
            k += 1
    return bands


def string_stability(lin: LinearNetwork, vehicle: int | None = None, points: int = 3000,
                     plant: PlantStability | None = None) -> StringStability:
    """sup_{w>0} |G_i,0(j w)| with its frequency, and the verdict of Theorem 4 (2.33) with Theorem 3.

    ``sup_gain`` is the true supremum: 1.0 at ``peak_omega`` = 0 when only the limit w -> 0 reaches it
    (G(0) = 1 always); ``max_local_gain`` is the largest local maximum at w > 0 (may be < 1).
    """
    i = lin.tail if vehicle is None else vehicle
    if lin.grid_size != 1:
        raise ValueError("string_stability: one design point only (use diagram tools for grids)")
    plant = plant or plant_stability(lin)
    extra = [abs(z.imag) for rs in plant.roots.values() for z in rs if abs(z.imag) > 0]
    w = scan_frequencies(lin, points, extra)
    g = gain(lin, w, i)[0]
    c2 = float(low_frequency_curvature(lin, i)[0])

    def neg(x: float) -> float:
        return -float(gain(lin, [x], i)[0, 0])

    peaks = [k for k in range(1, len(g) - 1) if g[k] >= g[k - 1] and g[k] >= g[k + 1]]
    best_g, best_w = -np.inf, 0.0
    for k in peaks:
        res = minimize_scalar(neg, bounds=(w[k - 1], w[k + 1]), method="bounded",
                              options={"xatol": 1e-10 * max(1.0, w[k])})
        gk, wk = (-res.fun, res.x) if -res.fun > g[k] else (g[k], w[k])
        if gk > best_g:
            best_g, best_w = gk, float(wk)
    if g[0] > best_g:  # monotone decay from the lowest frequency: no interior maximum
        best_g, best_w = g[0], float(w[0])
    if c2 > 0 and best_g <= 1.0:  # the slow-wave amplification peak lies below W_MIN
        best_g, best_w = float(g[0]), float(w[0])
    if best_g > 1.0:
        sup, peak = float(best_g), best_w
    else:
        sup, peak = 1.0, 0.0
    stable = bool(plant.stable and c2 < 0 and best_g < 1.0)
    return StringStability(vehicle=i, string_stable=stable, plant_stable=plant.stable,
                           rightmost_root_real=plant.rightmost_real, sup_gain=sup, peak_omega=peak,
                           low_frequency_curvature=c2, max_local_gain=float(best_g), max_local_omega=best_w,
                           amplifying_bands=bands_above_one(w, g), plant=plant)


def string_field(lin: LinearNetwork, omega: np.ndarray, vehicle: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """max over w > 0 of (|G_i,0(j w)|^2 - 1) / min(w^2, 1) on a grid of design points (2.33, 2.36-2.37).

    Negative iff |G_i,0(j w)| < 1 for every scanned w > 0 (the limit w -> 0 is the curvature c2 of 2.37),
    so its zero level set is the L2 string stability boundary; the weight 1/w^2 below 1 rad/s keeps the
    low-frequency part finite, above it the field is |G|^2 - 1 itself (a margin usable for optimisation).
    Returns (field (G,), arg-max frequency (G,)).
    """
    i = lin.tail if vehicle is None else vehicle
    g = np.abs(httf(lin, 1j * omega, [i])[i]) ** 2
    return field_of_gain(g, omega, low_frequency_curvature(lin, i))


def field_of_gain(g2: np.ndarray, omega: np.ndarray, c2: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The string field of :func:`string_field` from |G(j w)|^2 on the grid ``omega`` (shape (..., W)) and,
    when given, the curvature c2 of (2.37) (the limit w -> 0). Returns (field (...,), arg-max frequency)."""
    f = (g2 - 1.0) / np.minimum(omega ** 2, 1.0)
    k = np.argmax(f, axis=-1)
    fmax = np.take_along_axis(f, k[..., None], axis=-1)[..., 0]
    if c2 is None:
        return fmax, omega[k]
    zero = c2 >= fmax
    return np.where(zero, c2, fmax), np.where(zero, 0.0, omega[k])
