"""Motif combinations (2.65)-(2.68) and Theorem 7: the general recursion reproduces the paper's HTTFs."""
import numpy as np

from ccc_ros.analysis.linear_network import LinearNetwork
from ccc_ros.analysis.roots import plant_stability
from ccc_ros.analysis.transfer import httf, link_transfer_functions

VP = np.pi / 2
A1, B1, TAU, SIG = 0.6, 0.7, 0.5, 0.2
S = 0.05 + 1j * np.linspace(0.05, 5, 40)


def build(links):
    lin = LinearNetwork.from_links(links, VP)
    T = {(int(i), int(j)): t[0] for i, j, t in zip(lin.follower, lin.source, link_transfer_functions(lin, S))}
    return lin, T, httf(lin, S, "all")


def test_cascade_265_and_theorem7():
    lin, T, G = build([(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (3, 2, A1, B1, TAU), (3, 1, 0.4, 0.9, SIG)])
    Th = T[1, 0]
    assert np.allclose(G[3][0], Th * (T[3, 1] + T[3, 2] * Th), rtol=1e-12)  # (2.65)
    m2, _, Gm2 = build([(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (2, 0, 0.4, 0.9, SIG)])
    assert np.allclose(G[3][0], Th * Gm2[2][0], rtol=1e-12)  # HTTF of a cascade = product of the motifs'
    r_c, r_m = plant_stability(lin), plant_stability(m2)
    assert abs(r_c.rightmost_real - r_m.rightmost_real) < 1e-10  # same characteristic roots


def test_union_266():
    lin, T, G = build([(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (3, 2, A1, B1, TAU),
                       (3, 1, 0.0, 0.8, SIG), (3, 0, 0.5, 0.5, SIG)])
    Th = T[1, 0]
    assert np.allclose(G[3][0], sum(T[3, j] * Th ** j for j in range(3)), rtol=1e-12)


def test_embedment_267():
    lin, T, G = build([(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (2, 0, 0.0, 0.8, SIG),
                       (3, 2, A1, B1, TAU), (3, 0, 0.5, 0.5, SIG)])
    Th = T[1, 0]
    n, m = 3, 2
    g267 = T[3, 0] + T[3, 2] * Th ** (n - m - 1) * (T[2, 1] * Th ** (m - 1) + T[2, 0])
    assert np.allclose(G[3][0], g267, rtol=1e-12)


def test_intersection_268():
    lin, T, G = build([(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (2, 0, 0.3, 0.9, SIG),
                       (3, 2, A1, B1, TAU), (3, 1, 0.3, 0.9, SIG)])
    Th = T[1, 0]
    assert np.allclose(G[3][0], T[3, 1] * Th + T[3, 2] * (T[2, 1] * Th + T[2, 0]), rtol=1e-12)
    assert np.allclose(T[3, 2], T[2, 1]) and np.allclose(T[3, 1], T[2, 0])  # identical CCC vehicles
