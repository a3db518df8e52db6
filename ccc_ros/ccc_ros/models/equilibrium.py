"""Uniform-flow equilibrium of a chain under the law (2.12) (Theorem 1)."""
from __future__ import annotations

import numpy as np

from ..network import Network
from .ccc_law import average_distance
from .range_policy import range_policy_speed


def uniform_flow_gaps(network: Network, v_star: float) -> np.ndarray:
    """Equilibrium gaps h*_i (gap of vehicle i to i-1; entry 0 is NaN) for all speeds equal to ``v_star``.

    Theorem 1: with alpha_i,j > 0 every vehicle keeps h* = V^-1(v*), whatever the gains, delays and
    topology. For vehicles with different range policies the averaged distances (2.15) couple the gaps;
    each gap is then the unique root of sum_j alpha_ij (V_i(h_ij) - v*) = 0 given the gaps ahead, found
    with brentq (the sum is increasing in h_i when alpha_ij >= 0 and some alpha_ij > 0). At v* = 0 or v_max
    the equilibrium gap is not unique; the boundary h_st or h_go is returned. A vehicle without links (replayed
    from a recording) is put at V^-1(v*) of its range policy.
    """
    gaps = np.full(len(network.vehicles), np.nan)
    s = np.zeros(len(network.vehicles))
    for veh in network.vehicles[1:]:
        rp = veh.range_policy
        i = veh.index
        if not 0.0 <= v_star <= rp.v_max:
            raise ValueError(f"v_star {v_star} outside [0, v_max={rp.v_max}] of vehicle {i}")
        if v_star <= 0.0 or v_star >= rp.v_max:
            h = rp.h_st if v_star <= 0.0 else rp.h_go
        elif not veh.links:        # a replayed vehicle follows no law: at its own range policy's gap
            h = rp.gap(v_star)
        else:
            links = [lk for lk in veh.links if lk.alpha > 0] or [veh.link_from(i - 1)]

            def residual(h_i):
                s_i = s[i - 1] - network.vehicles[i - 1].length - h_i
                total = 0.0
                for lk in links:
                    lsum = sum(network.vehicles[k].length for k in range(lk.source, i))
                    hij = average_distance(s[lk.source], s_i, lsum, i - lk.source)
                    total += max(lk.alpha, 1e-12) * (range_policy_speed(hij, rp.v_max, rp.h_st, rp.h_go,
                                                                        rp.shape == "linear") - v_star)
                return float(total)

            from scipy.optimize import brentq   # only mixed range policies need it; the sim starts without
            h = brentq(residual, 0.0, 10.0 * rp.h_go + 1e3, xtol=1e-12)
        gaps[i] = h
        s[i] = s[i - 1] - network.vehicles[i - 1].length - h
    return gaps
