"""Nonlinear amplification of sinusoidal head disturbances (dissertation ch. 3, Theorems 10 and 11).

Three estimates of the L-infinity amplification ratio Phi_n,0(omega, v_amp) (3.19) of a chain whose head moves
as v* + v_amp cos(omega t) (3.18):

* linear: |G_i,0(j omega)| from the link transfer functions (2.23) and the forward recursion (2.21);
* Taylor: the steady state approximated by the expansion of Appendix A.4 with M = 3, R = 1 (A.35)-(A.48);
* simulated: the steady state of the nonlinear delayed chain (2.17) integrated by ``ChainSimulator``.

The Taylor approximation is written with complex phasors instead of the paper's real coefficient vectors
z = [a, b, c, d] (A.40); the two are the same thing (a cos + b sin = Re((a - j b) e^{j omega t})), and the
paper's matrices D(omega) (A.42) and E (A.47) are the real 4x4 form of the complex scalar equations below.
The DC part of the squared forcing (it shifts the mean gap, not the speed) is dropped as in (A.48).

The linear recursion here is a small private helper (``link_response``): the chapter-2 toolkit
(``ccc_ros.analysis`` transfer functions) was not yet in the repository when this module was written.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import minimize_scalar

from ..models.range_policy import RangePolicy
from ..network import Network

__all__ = [
    "policy_derivatives", "link_response", "linear_gains", "TaylorSteadyState", "taylor_steady_state",
    "taylor_amplification", "simulated_amplification", "sup_over_omega", "linf_string_condition",
    "policy_condition", "eventual_string_condition", "default_omegas", "head_cosine",
]


def policy_derivatives(rp: RangePolicy, h) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """V'(h), eps_2 = V''(h)/2 and eps_3 = V'''(h)/6 of the range policy (2.9)-(2.11), as used in (A.29).

    Inside (h_st, h_go) only (:meth:`~ccc_ros.models.range_policy.RangePolicy.middle_derivative`).
    """
    return rp.middle_derivative(h, 1), rp.middle_derivative(h, 2) / 2.0, rp.middle_derivative(h, 3) / 6.0


def _equilibrium(network: Network, h_star: float | None) -> tuple[float, float]:
    h = network.h_star if h_star is None else h_star
    if h is None:
        raise ValueError("h_star: the network has no h_star field and none was given")
    return float(h), float(network.vehicles[-1].range_policy.speed(h))


def link_response(network: Network, s: np.ndarray, h_star, inputs: Sequence[np.ndarray] | None = None,
                  forcing: Callable[[int, np.ndarray], np.ndarray] | None = None,
                  head: np.ndarray | complex = 1.0) -> list[np.ndarray]:
    """Velocity phasors of all vehicles from the link transfer functions (2.23) and the recursion (2.21).

    Solves, vehicle by vehicle, D_i(s) V_i = sum_j (beta_ij s + phi_ij) e^{-s xi_ij} V_j + s F_i(s) with
    D_i(s) = s^2 + sum_j (kappa_ij s + phi_ij) e^{-s xi_ij} (the denominator of (2.23)), phi_ij = alpha_ij V'(h*)
    /(i - j) (2.20); F_i is an optional acceleration forcing phasor (A.32). With no forcing and head = 1 this is
    G_i,0(s) = sum_j T_ij(s) G_j,0(s) (2.21).

    Args:
        network: the chain.
        s: Laplace variable(s), any shape (e.g. j omega).
        h_star: equilibrium gap(s), broadcastable against ``s``.
        forcing: (i, s) -> F_i phasor (acceleration forcing of vehicle i), or None.
        head: V_0 phasor.

    Returns:
        list of arrays, entry i = V_i (same broadcast shape).
    """
    s = np.asarray(s, dtype=complex)
    h_star = np.asarray(h_star, dtype=float)
    shape = np.broadcast(s, h_star).shape
    out = [np.broadcast_to(np.asarray(head, dtype=complex), shape).astype(complex)]
    for veh in network.vehicles[1:]:
        i = veh.index
        vp = policy_derivatives(veh.range_policy, h_star)[0]
        den = s * s + np.zeros(shape)
        num = np.zeros(shape, dtype=complex)
        for lk in veh.links:
            phi = lk.alpha * vp / (i - lk.source)
            e = np.exp(-s * lk.delay)
            den = den + ((lk.alpha + lk.beta) * s + phi) * e
            num = num + (lk.beta * s + phi) * e * out[lk.source]
        if forcing is not None:
            num = num + s * forcing(i, s)
        out.append(num / den)
    return out


def linear_gains(network: Network, omegas, h_star: float | np.ndarray | None = None) -> np.ndarray:
    """|G_i,0(j omega)| of every vehicle (2.21)-(2.23): array (n_vehicles, *omega shape)."""
    h = _equilibrium(network, None)[0] if h_star is None else h_star
    G = link_response(network, 1j * np.asarray(omegas, dtype=float), h)
    return np.abs(np.array(G))


@dataclass
class TaylorSteadyState:
    """Velocity harmonics of every vehicle from the Taylor approximation (A.35) with M = 3, R = 1.

    v~_i(t) = Re( (V00_i + V01_i) e^{j w t} + V10_i e^{2 j w t} + V03_i e^{3 j w t} ), where V00 is the
    linear response (A.39)/(A.41), V10 = eps_2 x~_[1,0] (A.44, 2 omega), V01 / V03 = eps_3 x~_[0,1] at omega
    and 3 omega (A.44); arrays (n_vehicles, *omega shape).
    """

    omega: np.ndarray
    v_amp: float
    V00: np.ndarray
    V10: np.ndarray
    V01: np.ndarray
    V03: np.ndarray

    def velocity(self, t, vehicle: int = -1) -> np.ndarray:
        """v~_i(t) (A.35) at the times t (broadcast against omega: t along a new last axis)."""
        w = self.omega[..., None]
        t = np.asarray(t, dtype=float)
        e1 = np.exp(1j * w * t)
        return np.real((self.V00[vehicle][..., None] + self.V01[vehicle][..., None]) * e1
                       + self.V10[vehicle][..., None] * e1 ** 2 + self.V03[vehicle][..., None] * e1 ** 3)

    def linf(self, vehicles=None, samples: int = 512) -> np.ndarray:
        """||v~_i||_Linf over one period (3.19 numerator), arrays (len(vehicles), *omega shape).

        The periodic signal is sampled at ``samples`` phases and the largest |v~| refined by a parabola
        through the three samples around it (relative error ~ (2 pi / samples)^4).
        """
        theta = np.linspace(0.0, 2.0 * np.pi, samples, endpoint=False)
        e1 = np.exp(1j * theta)
        idx = range(self.V00.shape[0]) if vehicles is None else vehicles
        out = []
        for i in idx:
            v = np.abs(np.real((self.V00[i] + self.V01[i])[..., None] * e1 + self.V10[i][..., None] * e1 ** 2
                               + self.V03[i][..., None] * e1 ** 3))
            k = np.argmax(v, axis=-1)[..., None]
            y0 = np.take_along_axis(v, (k - 1) % samples, -1)[..., 0]
            y1 = np.take_along_axis(v, k, -1)[..., 0]
            y2 = np.take_along_axis(v, (k + 1) % samples, -1)[..., 0]
            curv = y0 - 2.0 * y1 + y2
            with np.errstate(divide="ignore", invalid="ignore"):
                peak = np.where(curv < 0.0, y1 - (y0 - y2) ** 2 / (8.0 * curv), y1)
            out.append(np.maximum(peak, y1))
        return np.array(out)


def taylor_steady_state(network: Network, omegas, v_amp: float, h_star=None) -> TaylorSteadyState:
    """Steady state of the chain under the head disturbance (3.18) by the Taylor expansion (A.28)-(A.48).

    Order [0,0] (A.39)-(A.42): the linear response V00_i = G_i,0(j w) v_amp. Orders [1,0] and [0,1]
    (A.44)-(A.47): the same linear chain driven by f_i,[1,0] = sum_j alpha_ij eps2 dh_ij^2 and f_i,[0,1] =
    sum_j alpha_ij eps3 dh_ij^3 (A.37), with dh_ij(t) = (s~_j - s~_i)(t - xi_ij)/(i - j) the first-order average
    distance; in phasors dh = Re(H e^{jwt}) with H = (S_j - S_i)/(i - j), S = V/(j w):
    dh^2 -> H^2/2 at 2w (the J_j of (A.48)), dh^3 -> 3|H|^2 H/4 at w (K_j) and H^3/4 at 3w (L_j).
    """
    h, _ = _equilibrium(network, h_star)
    w = np.asarray(omegas, dtype=float)
    s1 = 1j * w
    V00 = link_response(network, s1, h, head=v_amp)
    S00 = [v / s1 for v in V00]
    eps = {veh.index: policy_derivatives(veh.range_policy, h)[1:] for veh in network.vehicles[1:]}

    def dist(i, lk):
        return (S00[lk.source] - S00[i]) / (i - lk.source)

    def force(order: int, harmonic: int):
        def f(i, s):
            veh = network.vehicles[i]
            e2, e3 = eps[i]
            total = np.zeros(np.shape(s), dtype=complex)
            for lk in veh.links:
                if lk.alpha == 0.0:
                    continue
                H = dist(i, lk)
                if order == 2:
                    term = e2 * H * H / 2.0
                elif harmonic == 1:
                    term = e3 * 3.0 * np.abs(H) ** 2 * H / 4.0
                else:
                    term = e3 * H ** 3 / 4.0
                total = total + lk.alpha * np.exp(-s * lk.delay) * term
            return total
        return f

    V10 = link_response(network, 2 * s1, h, forcing=force(2, 2), head=0.0)
    V01 = link_response(network, s1, h, forcing=force(3, 1), head=0.0)
    V03 = link_response(network, 3 * s1, h, forcing=force(3, 3), head=0.0)
    return TaylorSteadyState(omega=w, v_amp=float(v_amp), V00=np.array(V00), V10=np.array(V10),
                             V01=np.array(V01), V03=np.array(V03))


def taylor_amplification(network: Network, omegas, v_amp: float, h_star=None, vehicles=None) -> np.ndarray:
    """Phi_i,0(omega, v_amp) (3.19) in Linf from the Taylor steady state (A.35): (len(vehicles), *omega)."""
    if vehicles is None:
        vehicles = [len(network.vehicles) - 1]
    return taylor_steady_state(network, omegas, v_amp, h_star).linf(vehicles) / float(v_amp)


def head_cosine(v_star: float, v_amp: float, omega: float) -> Callable[[float], float]:
    """Head speed v* + v_amp cos(omega t) of (3.18) (the profile of Fig. 3.4)."""
    return lambda t: v_star + v_amp * np.cos(omega * t)


def simulated_amplification(network: Network, omega: float, v_amp: float, h_star=None, *, dt: float = 0.02,
                            settle: float | None = None, periods: int = 2, s0=None, v0=None,
                            return_run: bool = False):
    """Phi_i,0(omega, v_amp) (3.19) in Linf for every vehicle from the simulated steady state of (2.17).

    The head moves as v* + v_amp cos(omega t) (3.18); by default the chain starts in the uniform flow at
    (h*, v*) with a constant history. After ``settle`` seconds (default: max(150 s, 3 periods)) the Linf
    norms of v_i - v* over the next ``periods`` periods are divided by v_amp. Returns an array over all
    vehicles (entry 0 = 1), NaN everywhere after a collision (``ChainSimulator`` stops there), and the
    simulator's record as a second value when ``return_run``.
    """
    from ..models.chain import ChainSimulator

    h, v_star = _equilibrium(network, h_star)
    T = 2.0 * np.pi / omega
    settle = max(150.0, 3.0 * T) if settle is None else settle
    if s0 is None or v0 is None:
        s0, v0 = ChainSimulator.initial_state(network, v_star)
    sim = ChainSimulator(network, head_cosine(v_star, v_amp, omega), dt=dt, s0=s0, v0=v0)
    every = max(1, int(round(0.1 / dt)))
    run = sim.run(settle + periods * T, record_every=every)
    if sim.collision is not None:
        phi = np.full(len(network.vehicles), np.nan)
    else:
        keep = run["t"] >= settle
        phi = np.abs(run["v"][keep] - v_star).max(axis=0) / v_amp
    if return_run:
        run["collision"] = sim.collision
        return phi, run
    return phi


def default_omegas(lo: float = 0.01, hi: float = 3.0, n: int = 300) -> np.ndarray:
    """Frequency grid [rad/s] for the sups (3.20)/(3.23), dense at low frequency where ch. 3 chains amplify."""
    return np.unique(np.concatenate([np.geomspace(lo, hi, n // 2), np.linspace(lo, hi, n - n // 2)]))


def sup_over_omega(fn: Callable[[np.ndarray], np.ndarray], omegas=None, refine: bool = True
                   ) -> tuple[float, float]:
    """sup_{omega > 0} fn(omega) of (3.20)/(3.23) by a grid scan plus a bounded local refinement at the best point."""
    w = default_omegas() if omegas is None else np.asarray(omegas, dtype=float)
    vals = np.asarray(fn(w), dtype=float)
    k = int(np.nanargmax(vals))
    best, arg = float(vals[k]), float(w[k])
    if refine:
        lo, hi = w[max(k - 1, 0)], w[min(k + 1, len(w) - 1)]
        if hi > lo:
            res = minimize_scalar(lambda x: -float(np.asarray(fn(np.array([x])))[0]), bounds=(lo, hi),
                                  method="bounded", options={"xatol": 1e-6})
            if -res.fun > best:
                best, arg = float(-res.fun), float(res.x)
    return best, arg


def linf_string_condition(network: Network, v_amp: float, h_star=None, omegas=None) -> dict:
    """Theorem 10 (3.20): sup_omega Phi_n,0(omega, v_amp) < 1, with Phi from the Taylor approximation (A.35).

    Plant stability (Theorem 8) is a separate premise, checked by ``nonlinear_lmi``.
    """
    sup, arg = sup_over_omega(lambda w: taylor_amplification(network, w, v_amp, h_star)[0], omegas)
    return {"sup_phi": sup, "peak_omega": arg, "string_stable": bool(sup < 1.0), "v_amp": float(v_amp)}


def policy_condition(rp: RangePolicy, orders: int = 8, samples: int = 2001) -> dict:
    """Theorem 11's range-policy condition (3.22) in sup norms over (h_st, h_go).

    (3.22) read pointwise fails wherever V^(k)(h) = 0 (e.g. V'' at the inflection point of (2.11)), so it is
    checked as sup|V^(k+1)| < sup|V^(k)| < 1 for k = 2..orders, and sup|V^(k)| -> 0 (geometric decay).
    """
    sups = [rp.derivative_sup(k) for k in range(1, orders + 2)]
    ok = all(sups[k] < sups[k - 1] < 1.0 for k in range(2, orders + 1))
    return {"sup_derivatives": sups[:orders + 1], "holds": bool(ok and sups[-1] < sups[1])}


def eventual_string_condition(network: Network, h_range: tuple[float, float], omegas=None,
                              n_h: int = 11, block: int | None = None) -> dict:
    """Theorem 11 (3.23): sup over omega > 0 and h* in D_h of |G_n,0(j omega, h*)| < 1, plus (3.22).

    ``block`` (a vehicle index) evaluates G_block,0 of the sub-network 0..block instead of the tail (the
    theorem is stated for one block of a cascade). Returns the sup, where it is attained, and the verdicts;
    plant stability (Theorem 8) is a separate premise.
    """
    n = len(network.vehicles) - 1 if block is None else int(block)
    hs = np.linspace(h_range[0], h_range[1], n_h)
    w = default_omegas() if omegas is None else np.asarray(omegas, dtype=float)
    G = np.abs(link_response(_prefix(network, n), 1j * w[None, :], hs[:, None])[-1])
    kh, kw = np.unravel_index(int(np.argmax(G)), G.shape)
    sup, arg = sup_over_omega(lambda x: np.abs(link_response(_prefix(network, n), 1j * x, hs[kh])[-1]), w)
    pol = policy_condition(network.vehicles[-1].range_policy)
    return {"sup_gain": sup, "peak_omega": arg, "worst_h_star": float(hs[kh]), "tail": n,
            "gain_condition": bool(sup < 1.0), "policy_condition": pol["holds"],
            "string_stable": bool(sup < 1.0 and pol["holds"])}


def _prefix(network: Network, n: int) -> Network:
    if n >= len(network.vehicles) - 1:
        return network
    from dataclasses import replace
    return replace(network, vehicles=network.vehicles[:n + 1])
