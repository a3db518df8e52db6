"""HTTF by recursion (2.21), permanent (2.26-2.27) and matrix series (2.25); example (2.29); series (2.37)."""
import numpy as np
import pytest

from ccc_ros.analysis import transfer as tr
from ccc_ros.analysis.linear_network import LinearNetwork, motif_network

VP = np.pi / 2  # V'(h* = 20) for v_max = 30, h_st = 5, h_go = 35


def random_network(rng, n):
    links = []
    for i in range(1, n + 1):
        for j in range(i):
            if j == i - 1 or rng.random() < 0.45:
                links.append((i, j, rng.uniform(0.05, 1.5), rng.uniform(-0.3, 1.5), rng.uniform(0.0, 0.8)))
    return LinearNetwork.from_links(links, VP, n + 1)


@pytest.mark.parametrize("seed", range(6))
def test_three_httf_methods_agree_on_random_networks(seed):
    rng = np.random.default_rng(seed)
    s = np.concatenate([1j * np.geomspace(1e-3, 20, 60), rng.uniform(-0.3, 1, 20) + 1j * rng.uniform(-5, 5, 20)])
    for n in range(1, 8):  # up to 8 vehicles
        lin = random_network(rng, n)
        rec = tr.httf_tail(lin, s)[0]
        perm = tr.httf_permanent(lin, s)
        series = tr.httf_matrix_series(lin, s)
        assert np.max(np.abs(rec - perm) / np.abs(rec)) < 1e-9
        assert np.max(np.abs(rec - series) / np.abs(rec)) < 1e-9


def fig23_network():
    rng = np.random.default_rng(23)
    links = [(1, 0), (2, 0), (2, 1), (3, 2), (4, 1), (4, 2), (4, 3)]
    return LinearNetwork.from_links([(i, j, rng.uniform(0.2, 1), rng.uniform(0.2, 1), rng.uniform(0.1, 0.6))
                                     for i, j in links], VP, 5)


def test_recursion_equals_229_on_fig23_network():
    lin = fig23_network()
    s = 1j * np.linspace(0.01, 6, 200) + 0.05
    T = {(int(i), int(j)): t[0] for i, j, t in zip(lin.follower, lin.source, tr.link_transfer_functions(lin, s))}
    g229 = T[4, 1] * T[1, 0] + (T[4, 2] + T[4, 3] * T[3, 2]) * (T[2, 0] + T[2, 1] * T[1, 0])
    assert np.max(np.abs(tr.httf_tail(lin, s)[0] - g229) / np.abs(g229)) < 1e-12
    # (2.30): the modified coupling matrix has the structure printed in the paper
    That = tr.modified_coupling_matrix(lin, s[:1])[0]
    assert That[0, 1] == 1 and That[1, 2] == 1 and That[2, 3] == 1
    assert That[0, 0] == T[1, 0][0] and That[3, 1] == T[4, 1][0] and That[2, 0] == 0


def test_link_tf_223_matches_motif_formula_247():
    # T_n,0 of M2 printed in (2.47): (beta_n s + phi_n) / (s^2 e^{s sigma} + (kappa1 s + phi1) e^{s(sigma-xi)} + kappa_n s + phi_n)
    a1, b1, tau, a2, b2, sig = 0.6, 0.7, 0.5, 0.4, 0.8, 0.2
    lin = motif_network(2, a1, b1, tau, a2, b2, sig)
    s = 0.1 + 1j * np.linspace(0.1, 5, 30)
    T = tr.link_transfer_functions(lin, s)[:, 0]
    phi1, phin = a1 * VP, a2 * VP / 2
    den = s ** 2 * np.exp(s * sig) + ((a1 + b1) * s + phi1) * np.exp(s * (sig - tau)) + (a2 + b2) * s + phin
    row = int(np.flatnonzero((lin.follower == 2) & (lin.source == 0))[0])
    assert np.allclose(T[row], (b2 * s + phin) / den, rtol=1e-12)
    Th = (b1 * s + phi1) / (s ** 2 * np.exp(s * tau) + (a1 + b1) * s + phi1)
    g248 = Th * (b1 * s + phi1) * np.exp(s * (sig - tau)) / den + (b2 * s + phin) / den
    assert np.allclose(tr.httf_tail(lin, s)[0], g248, rtol=1e-12)


def test_g_at_zero_is_one_and_series_matches_numerics():
    lin = random_network(np.random.default_rng(5), 6)
    g = tr.httf(lin, [1e-12j], "all")
    assert all(abs(v[0, 0] - 1) < 1e-9 for v in g.values())
    w = 2e-3
    c2 = tr.low_frequency_curvature(lin)[0]
    num = (abs(tr.httf_tail(lin, 1j * w)[0, 0]) ** 2 - 1) / w ** 2
    assert abs(num - c2) < 1e-4 * max(1, abs(c2))
    # the first derivative of |G|^2 at 0 vanishes: odd part of |G(jw)|^2 is zero
    assert abs(abs(tr.httf_tail(lin, 1j * w)[0, 0]) - abs(tr.httf_tail(lin, -1j * w)[0, 0])) < 1e-14


def test_derivative_recursion_matches_finite_difference():
    lin = random_network(np.random.default_rng(9), 5)
    s0, h = 0.2 + 1.3j, 1e-6
    _, dG = tr.httf(lin, [s0], derivative=True)
    fd = (tr.httf_tail(lin, s0 + h) - tr.httf_tail(lin, s0 - h)) / (2 * h)
    assert abs(dG[lin.tail][0, 0] - fd[0, 0]) < 1e-7 * abs(fd[0, 0])


def test_grid_vectorised_gains_equal_single_evaluations():
    lin = motif_network(2, 0.6, 0.7, 0.5, 0.0, 0.0, 0.2)
    rows = lin.ccc_links(2)
    alpha, beta = np.array([0.0, 0.5, -0.3]), np.array([0.8, 0.1, 1.2])
    s = 1j * np.linspace(0.1, 4, 17)
    grid = tr.httf_tail(lin.with_gains(rows, alpha, beta), s)
    for k in range(3):
        single = tr.httf_tail(lin.with_gains(rows, alpha[k], beta[k]), s)[0]
        assert np.allclose(grid[k], single, rtol=1e-13)
