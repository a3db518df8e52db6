"""Theorem 6 (2.41)-(2.42) for repetitive chains; M2 intersections converge to its domain (Fig. 2.13)."""
import numpy as np

from ccc_ros.analysis.diagram import compute_diagram
from ccc_ros.analysis.repetitive import (companion_matrix, m2_intersection_network, pattern_transfer_functions,
                                         spectral_radius, theorem6)
from ccc_ros.analysis.transfer import httf_tail

A1, B1, TAU, SIGMA = 0.6, 0.7, 0.5, 0.2


def test_companion_eigenvalues_give_the_growth_rate_of_long_chains():
    lin = m2_intersection_network(300, A1, B1, TAU, 0.3, 0.9, SIGMA)
    w = np.array([0.3, 1.0, 1.45, 2.5])
    rho = spectral_radius(pattern_transfer_functions(lin, None, 1j * w))[0]
    P = companion_matrix(pattern_transfer_functions(lin, None, 1j * w))[0]
    assert np.allclose(rho, np.abs(np.linalg.eigvals(P)).max(axis=-1))
    g = np.abs(httf_tail(lin, 1j * w)[0])
    g_short = np.abs(httf_tail(m2_intersection_network(200, A1, B1, TAU, 0.3, 0.9, SIGMA), 1j * w)[0])
    assert np.allclose((g / g_short) ** (1 / 100), rho, rtol=1e-3)  # |G_n| ~ rho^n


def test_theorem6_verdicts():
    good = theorem6(m2_intersection_network(4, A1, B1, TAU, 0.0, 0.8, SIGMA))
    bad = theorem6(m2_intersection_network(4, A1, B1, TAU, 0.0, 0.0, SIGMA))
    assert not bad.attenuates and bad.sup_radius > 1
    assert good.plant_stable
    lin = m2_intersection_network(4, A1, B1, TAU, 0.0, 0.8, SIGMA)
    w = np.geomspace(1e-3, 20, 4000)
    rho = spectral_radius(pattern_transfer_functions(lin, None, 1j * w))[0]
    assert good.attenuates == bool(rho.max() < 1 and good.low_frequency_slope < 0)


def test_m2_intersection_domain_converges_to_theorem6_domain():
    mismatch = []
    for n in (3, 15):
        lin = m2_intersection_network(n, A1, B1, TAU, 0.0, 0.0, SIGMA)
        d = compute_diagram(lin, lin.ccc_links(2), (-1, 3), (-1.5, 4.5), (28, 28), omega_points=200, theorem6=True,
                            trace=False)
        assert d.theorem6_stable.sum() > 20
        mismatch.append(int((d.string_stable != d.theorem6_stable).sum()))
    assert mismatch[1] < mismatch[0] / 3
