"""Online gain design (planning.design) and the gain schedule: numbers from the dissertation's chapters 2 and 4."""
import math

import numpy as np
import pytest

from ccc_ros.analysis.critical_delay import critical_delay
from ccc_ros.analysis.linear_network import LinearNetwork
from ccc_ros.analysis.string_stability import string_stability
from ccc_ros.network import NetworkError, parse_network
from ccc_ros.planning.design import (DesignError, DesignLink, DesignProblem, HumanPrior, certify, design_gains,
                                     vprime_at_speed)
from ccc_ros.planning.gain_schedule import GainSchedule, certificate_summary
from ccc_ros.planning.planner import PlannerLink

VP = math.pi / 2        # V'(h*) at h* = 20 m for v_max 30, h_st 5, h_go 35 (the chapter-2 equilibrium)


def test_chapter2_motif_designed_gains_are_plant_and_string_stable():
    # the chapter-2 humans (alpha1 0.6, beta1 0.7, tau 0.5 s; they amplify, peak near 1.45 rad/s), a prior box
    # around them, the truck's radar at 0.2 s and BSMs from 2 and 3 ahead at sigma = 0.2 s
    prior = HumanPrior(alpha=(0.5, 0.6), beta=(0.6, 0.7), tau=(0.45, 0.5))
    problem = DesignProblem((DesignLink(1, 0.2, True), DesignLink(2, 0.2), DesignLink(3, 0.2)), VP, exec_lag=0.0,
                            prior=prior)
    d = design_gains(problem)
    assert d.certified and d.plant_stable and d.string_stable, d.reasons
    assert d.delay_margin_s >= problem.delay_margin
    # the independent exhaustive verdict (Theorems 3-4) at the paper's parameters
    g = d.gains.gains
    lin = LinearNetwork.from_links([(1, 0, 0.6, 0.7, 0.5), (2, 1, 0.6, 0.7, 0.5), (3, 2, *g[1], 0.2),
                                    (3, 1, *g[2], 0.2), (3, 0, *g[3], 0.2)], VP, 4)
    verdict = string_stability(lin)
    assert verdict.plant_stable and verdict.string_stable
    # the same truck with the humans' own gains on radar only (a fourth human-like follower) amplifies
    human = certify(problem, np.array([0.6, 0.7, 0.0, 0.0, 0.0, 0.0]))
    assert not human.string_stable and human.peak_gain > 1.0


def test_radar_only_beyond_the_critical_delay_is_rejected():
    # M1 (2.64): no string-stable (alpha, beta) exists once xi > xi_cr = 1 / (2 V'); 0.45 s > 0.318 s
    assert critical_delay(VP) < 0.45
    problem = DesignProblem((DesignLink(1, 0.45, True),), VP, exec_lag=0.0)
    d = design_gains(problem)
    assert not d.string_stable and not d.certified
    assert d.peak_gain > 1.0


def test_plant_unstable_gains_are_rejected():
    # d(s) = s^2 + (kappa s + phi) e^{-s xi} with kappa = 1.0, phi = 1.0 V', xi = 1.2 s has roots in Re s > 0
    problem = DesignProblem((DesignLink(1, 1.2, True), DesignLink(2, 0.2)), VP, exec_lag=0.0)
    c = certify(problem, np.array([1.0, 0.0, 0.0, 0.0]))
    assert not c.plant_stable and not c.certified and c.delay_margin_s == 0.0


def test_design_errors_name_the_field():
    with pytest.raises(DesignError, match="radar"):
        DesignProblem((DesignLink(2, 0.2),), VP)
    with pytest.raises(DesignError, match="vprime"):
        DesignProblem((DesignLink(1, 0.2, True),), 0.0)
    with pytest.raises(DesignError, match="delay"):
        DesignLink(1, -0.1, True)


def test_vprime_at_speed_matches_the_range_policy():
    # V(20 m) = 15 m/s for (30, 5, 35) and V'(20) = pi/2 (the chapter-2 equilibrium)
    assert vprime_at_speed(15.0, 30.0, 5.0, 35.0) == pytest.approx(VP, rel=1e-9)


def _links(sources):
    return [PlannerLink(-1, 0.4, 0.2, 0.3, 1, 0.0)] + [PlannerLink(s, 0.0, 0.4, 0.2, n, 10.0)
                                                       for s, n in zip(sources, (2, 3))]


def test_schedule_blends_without_a_step_and_holds_a_flipping_set():
    sch = GainSchedule({0: (0.4, 0.2), 1: (0.0, 0.4), 2: (0.0, 0.4)}, (0.4, 0.5), (30.0, 5.0, 35.0),
                       design_kwargs={"maxiter": 4, "popsize": 5, "certify_points": 300, "mixed": 0})
    dt = 0.02
    empty = _links([-2, -2])
    full = _links([7, 8])
    t = 0.0
    prev = sch.update(t, empty, {}, 20.0)
    assert prev[0] == (0.4, 0.5)                         # no V2V: predecessor-only gains
    biggest = 0.0
    for k in range(1, 400):
        t = k * dt
        links = full if k < 20 or k > 60 else empty      # a link set that flips back after 0.8 s, then fills
        g = sch.update(t, links, {}, 20.0)
        biggest = max(biggest, max(abs(g[i][j] - prev[i][j]) for i in g for j in (0, 1)))
        prev = g
    assert sch.switches == 1                             # the 0.4 s flicker was never adopted
    # linear blend over 1 s: per step at most the largest gain difference (<= 1/s) times dt / blend_s
    assert biggest <= 1.0 * dt / 1.0 + 1e-12
    cert = sch.certificate(t)
    assert cert.state in ("unverified", "uncertified")   # no identifier error observed: never "certified"
    sch.observe_model_error(7, 0.1)
    sch.observe_model_error(8, 0.1)
    if cert.state == "unverified":
        assert sch.certificate(t).state == "certified"
    s = certificate_summary([cert, cert], 1.0)
    assert s[f"time_{cert.state}_s"] == 2.0


def test_scenario_planning_gains_is_checked():
    base = {"range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0},
            "vehicles": [{"profile": {"kind": "constant", "speed": 15.0}, "broadcasts": True},
                         {"kind": "truck", "links": [{"from": 0, "alpha": 0.4, "beta": 0.5, "delay": 0.3}]}]}
    parse_network({**base, "planning": {"gains": "designed"}})
    with pytest.raises(NetworkError, match="planning.gains"):
        parse_network({**base, "planning": {"gains": "optimal"}})
