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


def repetitive_chain(n, spans=3, extra=()):
    links = [(i, j, 0.4 / (k + 1), 0.5 / (k + 1), 0.3 + 0.1 * k)
             for i in range(1, n + 1) for k, j in enumerate(range(i - 1, max(-1, i - 1 - spans), -1))]
    return LinearNetwork.from_links(links + list(extra), VP, n + 1)


def test_identical_predecessor_chain_is_the_power_of_its_link_tf():
    # a chain of n identical predecessor-followers has G_n,0 = T^n (2.27 with one link type)
    lin = repetitive_chain(400, spans=1)
    s = 1j * np.geomspace(1e-3, 10, 200)
    T = tr.link_transfer_functions(lin.take([0]), s)[0, 0]
    assert np.allclose(tr.httf_tail(lin, s)[0], T ** 400, rtol=1e-10, atol=1e-300)


def test_runs_of_identical_vehicles_equal_the_matrix_series_225():
    s = np.concatenate([1j * np.geomspace(1e-3, 8, 40), 0.2 + 1j * np.linspace(-3, 3, 7)])
    for lin in (repetitive_chain(30),
                # vehicle 25 listens to vehicle 12 inside the run: the run must stop before it
                repetitive_chain(30, extra=[(25, 12, 0.05, 0.1, 0.2)])):
        series = tr.httf_matrix_series(lin, s)
        rec = tr.httf_tail(lin, s)[0]
        assert np.max(np.abs(rec - series) / np.abs(series)) < 1e-10
        every = tr.httf(lin, s, "all")
        assert np.max(np.abs(every[lin.tail][0] - series) / np.abs(series)) < 1e-10
        assert np.allclose(every[17][0], tr.httf(lin, s, [17])[17][0], rtol=1e-11)


def test_chain_of_all_different_vehicles_equals_the_matrix_series_225():
    rng = np.random.default_rng(4)
    links = [(i, j, rng.uniform(0.2, 0.6), rng.uniform(0.2, 0.6), rng.choice([0.3, 0.4, 0.5]))
             for i in range(1, 41) for j in range(max(0, i - 3), i)]
    lin = LinearNetwork.from_links(links, VP, 41)
    s = 1j * np.geomspace(1e-3, 8, 300)
    series = tr.httf_matrix_series(lin, s)  # |G| down to 1e-17 at 8 rad/s: the series' own rounding is 1e-10
    assert np.max(np.abs(tr.httf_tail(lin, s)[0] - series) / np.abs(series)) < 1e-9
