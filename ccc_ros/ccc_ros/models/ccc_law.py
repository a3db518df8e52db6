"""The general connected cruise control law (2.12) with the average distance (2.15).

The human driver (2.8) is the same law with a single link to the predecessor: the simulator's drivers
and the truck's planner both call :func:`law_acceleration`. Everything is vectorised over links.
"""
from __future__ import annotations

import math

import numpy as np

from .range_policy import range_policy_speed

_SCALAR = (float, int)


def average_distance(s_j, s_i, length_sum, n):
    """Average distance h_i,j (2.15): (s_j - s_i - sum_{k=j}^{i-1} l_k) / (i - j)."""
    return (np.asarray(s_j, dtype=float) - s_i - length_sum) / n


def link_terms(alpha, beta, s_i, v_i, s_j, v_j, n, length_sum, v_max, h_st, h_go, linear=False,
               sensing_range=np.inf):
    """Per-link terms of (2.12): alpha (V(h_i,j) - v_i) + beta (v_j - v_i), all arguments already delayed.

    ``sensing_range`` [m] (a scenario parameter, not in the paper): the relative-speed term acts only while
    the bumper-to-bumper distance s_j - s_i - sum l is within it — a driver does not react to the speed of a
    car a kilometre ahead; the distance term saturates at v_max there anyway (2.9).
    """
    if isinstance(s_j, _SCALAR) and isinstance(s_i, _SCALAR) and isinstance(v_j, _SCALAR) \
            and isinstance(v_i, _SCALAR) and isinstance(alpha, _SCALAR) and isinstance(beta, _SCALAR) \
            and isinstance(sensing_range, _SCALAR):
        # one link (the planner's per-step call): plain floats, no numpy per-call overhead
        distance = s_j - s_i - length_sum
        relative = beta * (v_j - v_i) if distance <= sensing_range or sensing_range == math.inf else 0.0
        return alpha * (range_policy_speed(distance / n, v_max, h_st, h_go, linear) - v_i) + relative
    distance = np.asarray(s_j, dtype=float) - s_i - length_sum
    h = distance / n                                    # (2.15), as average_distance
    relative = np.asarray(beta) * (np.asarray(v_j) - v_i)
    if not (np.ndim(sensing_range) == 0 and sensing_range == np.inf):
        relative = np.where(distance <= sensing_range, relative, 0.0)
    return np.asarray(alpha) * (range_policy_speed(h, v_max, h_st, h_go, linear) - v_i) + relative


def law_acceleration(follower, n_vehicles, terms):
    """Sum (2.12) over the links of each follower: u_i = sum_j term_ij (links grouped by ``follower``)."""
    return np.bincount(np.asarray(follower), weights=np.asarray(terms, dtype=float), minlength=n_vehicles)
