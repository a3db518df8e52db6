"""The general connected cruise control law (2.12) with the average distance (2.15).

The human driver (2.8) is the same law with a single link to the predecessor: the simulator's drivers
and the truck's planner both call :func:`law_acceleration`. Everything is vectorised over links.
"""
from __future__ import annotations

import math

import numpy as np

from .range_policy import range_policy_speed, range_policy_speed_float

_SCALAR = (float, int)


def average_distance(s_j, s_i, length_sum, n):
    """Average distance h_i,j (2.15): (s_j - s_i - sum_{k=j}^{i-1} l_k) / (i - j)."""
    return (np.asarray(s_j, dtype=float) - s_i - length_sum) / n


def link_terms(alpha, beta, s_i, v_i, s_j, v_j, n, length_sum, v_max, h_st, h_go, linear=False,
               sensing_range=np.inf, out=None, scratch=None):
    """Per-link terms of (2.12): alpha (V(h_i,j) - v_i) + beta (v_j - v_i), all arguments already delayed.

    ``sensing_range`` [m] (a scenario parameter, not in the paper): the relative-speed term acts only while
    the bumper-to-bumper distance s_j - s_i - sum l is within it — a driver does not react to the speed of a
    car a kilometre ahead; the distance term saturates at v_max there anyway (2.9).

    Plain numbers in, a float out (:func:`link_term`). ``out`` and ``scratch`` (two float arrays of the links'
    shape, not aliasing the inputs): the terms are written into ``out`` with no temporaries, for the chain
    simulator's per-step call on every link.
    """
    if isinstance(s_j, _SCALAR) and isinstance(s_i, _SCALAR) and isinstance(v_j, _SCALAR) \
            and isinstance(v_i, _SCALAR) and isinstance(alpha, _SCALAR) and isinstance(beta, _SCALAR) \
            and isinstance(sensing_range, _SCALAR):
        return link_term(alpha, beta, s_i, v_i, s_j, v_j, n, length_sum, v_max, h_st, h_go, linear, sensing_range)
    if out is None:
        distance = np.asarray(s_j, dtype=float) - s_i - length_sum
        relative = np.asarray(beta) * (np.asarray(v_j) - v_i)
    else:
        distance = np.subtract(s_j, s_i, out=out)
        distance -= length_sum
        relative = np.subtract(v_j, v_i, out=scratch)
        relative *= beta
    if not (isinstance(sensing_range, _SCALAR) and sensing_range == math.inf):
        relative = np.where(distance <= sensing_range, relative, 0.0)
    if out is None:
        h = distance / n                                # (2.15), as average_distance
        return np.asarray(alpha) * (range_policy_speed(h, v_max, h_st, h_go, linear) - v_i) + relative
    if not (isinstance(n, _SCALAR) and n == 1):
        distance /= n                                   # (2.15), as average_distance
    terms = range_policy_speed(distance, v_max, h_st, h_go, linear, out=distance)
    terms -= v_i
    terms *= alpha
    terms += relative
    return terms


def link_term(alpha: float, beta: float, s_i: float, v_i: float, s_j: float, v_j: float, n: float,
              length_sum: float, v_max: float, h_st: float, h_go: float, linear: bool = False,
              sensing_range: float = math.inf) -> float:
    """The term of (2.12) of one link on floats (as :func:`link_terms`): no numpy per-call overhead, for the
    per-step callers that handle one link at a time (the planner, a chain of a few links)."""
    distance = s_j - s_i - length_sum
    relative = beta * (v_j - v_i) if distance <= sensing_range or sensing_range == math.inf else 0.0
    return alpha * (range_policy_speed_float(distance / n, v_max, h_st, h_go, linear) - v_i) + relative


def law_acceleration(follower, n_vehicles, terms):
    """Sum (2.12) over the links of each follower: u_i = sum_j term_ij (links grouped by ``follower``)."""
    return np.bincount(np.asarray(follower), weights=np.asarray(terms, dtype=float), minlength=n_vehicles)
