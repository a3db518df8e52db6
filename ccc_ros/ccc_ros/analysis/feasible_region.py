"""Feasible region (Definition 6) of the operating domain D_h x D_v (3.2), approximated by simulation.

Definition 6: R_F is the set of (constant) initial states z(theta) = [h, v] on [-sigma_m, 0] from which the state
stays in D = D_h x D_v for all t >= 0 and converges to the equilibrium z* = [h*, v*]. The state z is that of
one vehicle i (3.15), in the setting of Theorem 8: the vehicles ahead of i move in the uniform flow (h*, v*)
and only vehicle i starts off it. As in §3.4 (Fig. 3.2c,d) the initial history is constant: vehicle i has
gap h_0 and speed v_0 with s_i(theta) = s_i(0) + v_0 theta. A grid point is feasible when [h_i,i-1, v_i] stays
in D over the run, no collision occurs, and at the end it is within the tolerances of (h*, v*). The delayed
chain (2.17), truncated after vehicle i, is integrated by ``ChainSimulator``.

(Starting the whole 41-vehicle chain at (h_0, v_0) instead gives an empty region in §3.4: h* = 25 m is the
upper edge of D_h and the string-unstable human vehicles overshoot it from every start.)
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..network import Network

__all__ = ["FeasibleRegion", "feasible_point", "feasible_region"]


@dataclass
class FeasibleRegion:
    """Definition 6 on a grid: ``feasible[k_v, k_h]`` on the grids ``h`` and ``v`` of D_h x D_v (3.2)."""

    h: np.ndarray
    v: np.ndarray
    feasible: np.ndarray
    reason: np.ndarray
    h_star: float
    v_star: float
    d_h: tuple
    d_v: tuple

    def as_dict(self) -> dict:
        """JSON-friendly view of the Definition 6 grid."""
        return {"h": self.h.tolist(), "v": self.v.tolist(), "feasible": self.feasible.tolist(),
                "reason": self.reason.tolist(), "h_star": self.h_star, "v_star": self.v_star,
                "d_h": list(self.d_h), "d_v": list(self.d_v)}


def _prefix(network: Network, vehicle: int | None) -> Network:
    from dataclasses import replace
    i = len(network.vehicles) - 1 if vehicle is None else int(vehicle)
    if not 1 <= i < len(network.vehicles):
        raise ValueError(f"vehicle: {vehicle} is not a follower of the {len(network.vehicles)}-vehicle chain")
    return replace(network, vehicles=network.vehicles[:i + 1])


def feasible_point(network: Network, h0: float, v0: float, d_h: tuple[float, float], d_v: tuple[float, float],
                   *, vehicle: int | None = None, h_star: float | None = None, duration: float = 120.0,
                   dt: float = 0.02, tol_h: float = 0.5, tol_v: float = 0.25, slack: float = 0.0) -> str:
    """Definition 6 for one constant initial state (h0, v0): 'feasible', 'left_domain', 'collision' or
    'not_converged' (stayed in D but did not reach (h*, v*) within the tolerances in ``duration`` s).
    ``vehicle`` (default: the last one) is the vehicle tested; the ones ahead start in the uniform flow.
    ``slack`` [m, m/s] widens D for the check (h* = 25 m sits on the edge of D_h in §3.4)."""
    from ..models.chain import ChainSimulator

    h_star = network.h_star if h_star is None else h_star
    v_star = float(network.vehicles[-1].range_policy.speed(h_star))
    net = _prefix(network, vehicle)
    s0, vv0 = ChainSimulator.initial_state(net, v_star)
    i = len(net.vehicles) - 1
    s0[i], vv0[i] = s0[i - 1] - net.vehicles[i - 1].length - h0, v0
    sim = ChainSimulator(net, lambda t: v_star, dt=dt, s0=s0, v0=vv0)
    idx = np.array([i])
    steps = int(round(duration / dt))
    eps = 1e-9 + slack
    for _ in range(steps):
        sim.step()
        if sim.collision is not None:
            return "collision"
        gaps = sim.gaps()[idx - 1]
        vel = sim.v[idx]
        if (gaps.min() < d_h[0] - eps or gaps.max() > d_h[1] + eps or vel.min() < d_v[0] - eps
                or vel.max() > d_v[1] + eps):
            return "left_domain"
    gaps = sim.gaps()[idx - 1]
    vel = sim.v[idx]
    if np.abs(gaps - h_star).max() <= tol_h and np.abs(vel - v_star).max() <= tol_v:
        return "feasible"
    return "not_converged"


def feasible_region(network: Network, d_h: tuple[float, float], d_v: tuple[float, float], *, n_h: int = 21,
                    n_v: int = 16, h_star: float | None = None, progress: bool = False, **kwargs) -> FeasibleRegion:
    """Definition 6 on an (h, v) grid over D_h x D_v (Fig. 3.2c,d); ``kwargs`` (``vehicle``, ``duration``, ...)
    go to :func:`feasible_point`."""
    h_star = network.h_star if h_star is None else h_star
    v_star = float(network.vehicles[-1].range_policy.speed(h_star))
    hs = np.linspace(d_h[0], d_h[1], n_h)
    vs = np.linspace(d_v[0], d_v[1], n_v)
    reason = np.empty((n_v, n_h), dtype=object)
    pts = [(kv, kh) for kv in range(n_v) for kh in range(n_h)]
    if progress:
        from tqdm import tqdm
        pts = tqdm(pts, desc="feasible region", unit="pt")
    for kv, kh in pts:
        reason[kv, kh] = feasible_point(network, hs[kh], vs[kv], d_h, d_v, h_star=h_star, **kwargs)
    return FeasibleRegion(h=hs, v=vs, feasible=reason == "feasible", reason=reason.astype(str), h_star=h_star,
                          v_star=v_star, d_h=tuple(d_h), d_v=tuple(d_v))
