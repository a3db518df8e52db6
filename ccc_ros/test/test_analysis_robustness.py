"""Fig. 2.9 / 2.11: string-stable domains of M2, M3 and M2 U M3 shrink with sigma and vanish (sigma_cr)."""
import numpy as np
import pytest

from ccc_ros.analysis.diagram import compute_diagram
from ccc_ros.analysis.linear_network import LinearNetwork, motif_network
from ccc_ros.analysis.robustness import best_gains
from ccc_ros.analysis.string_stability import string_stability

A1, B1, TAU = 0.6, 0.7, 0.5
BETA = (-1.0, 4.0)
POS, FREE = (0.0, 8.0), (-3.0, 8.0)  # alpha_n >= 0, or negative alpha_n allowed


def motif(n, sigma):
    lin = motif_network(n, A1, B1, TAU, 0.0, 0.0, sigma)
    return lin, lin.ccc_links(n)


def union(sigma):
    """M2 U M3 (Fig. 2.10f): vehicle 3 uses 2 (human gains), 1 (alpha2 = 0, beta2 = 0.8) and 0 (varied)."""
    links = [(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (3, 2, A1, B1, TAU), (3, 1, 0.0, 0.8, sigma), (3, 0, 0, 0, sigma)]
    lin = LinearNetwork.from_links(links, np.pi / 2, 4, ("head", "human", "human", "ccc"))
    return lin, np.flatnonzero((lin.follower == 3) & (lin.source == 0))


def exists(build, sigma, alpha_lim):
    lin, rows = build(sigma)
    return best_gains(lin, rows, BETA, alpha_lim, points=33, omega_points=400).field < 0


@pytest.mark.parametrize("name,build,alpha_lim,last_stable,first_unstable", [
    ("M2, alpha2 >= 0", lambda s: motif(2, s), POS, 0.40, 0.45),
    ("M3", lambda s: motif(3, s), FREE, 0.30, 0.35),
    ("M2 U M3, alpha3 >= 0", union, POS, 0.45, 0.50),
])
def test_string_stable_domain_vanishes_at_sigma_cr(name, build, alpha_lim, last_stable, first_unstable):
    assert exists(build, last_stable, alpha_lim), name
    assert not exists(build, first_unstable, alpha_lim), name


def test_negative_alpha2_keeps_m2_string_stable_longer():
    assert exists(lambda s: motif(2, s), 0.45, FREE)


def test_union_beats_m3_and_m3_has_gains_near_17_13_at_sigma_02():
    assert exists(union, 0.35, POS) and not exists(lambda s: motif(3, s), 0.35, FREE)
    r = string_stability(motif_network(3, A1, B1, TAU, 1.7, 1.3, 0.2))
    assert r.string_stable and r.plant_stable


def test_m3_domain_shrinks_as_sigma_grows():
    areas = []
    for sigma in (0.1, 0.2, 0.3):
        lin, rows = motif(3, sigma)
        d = compute_diagram(lin, rows, BETA, (-1.5, 6.0), (40, 40), omega_points=200)
        areas.append(d.string_stable.sum())
    assert areas[0] > areas[1] > areas[2] > 0


def cascade(sigma):
    """M1 + M2 (Fig. 2.10e): human 1, then the M2 block 1-2-3 with the CCC link 3 <- 1 (varied)."""
    links = [(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (3, 2, A1, B1, TAU), (3, 1, 0, 0, sigma)]
    lin = LinearNetwork.from_links(links, np.pi / 2, 4, ("head", "human", "human", "ccc"))
    return lin, np.flatnonzero((lin.follower == 3) & (lin.source == 1))


def embedment(sigma):
    """M2 in M3 (Fig. 2.10g): CCC 2 <- 0 (alpha2 = 0, beta2 = 0.8), CCC 3 <- 0 (varied)."""
    links = [(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (2, 0, 0.0, 0.8, sigma), (3, 2, A1, B1, TAU), (3, 0, 0, 0, sigma)]
    lin = LinearNetwork.from_links(links, np.pi / 2, 4, ("head", "human", "ccc", "ccc"))
    return lin, np.flatnonzero((lin.follower == 3) & (lin.source == 0))


def test_fig211_cascade_loses_at_03_where_m2_survives_and_embedment_beats_m3():
    # section 2.4.1: "for M1 + M2 the string stable domain disappears for sigma = 0.3 s, while M2 can still
    # be stabilized"; section 2.4.3: the domains of M2 in M3 are larger than those of M3
    assert exists(cascade, 0.25, FREE) and not exists(cascade, 0.30, FREE)
    assert exists(lambda s: motif(2, s), 0.30, FREE)
    assert exists(embedment, 0.35, FREE) and not exists(lambda s: motif(3, s), 0.35, FREE)
