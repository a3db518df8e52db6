"""Theorem 10: the Taylor approximation of Appendix A.4 (M = 3, R = 1) against the linear |G| and simulation."""
import numpy as np
import pytest

from ccc_ros.analysis.amplification import (eventual_string_condition, linear_gains, link_response,
                                            policy_condition, policy_derivatives, simulated_amplification,
                                            taylor_amplification, taylor_steady_state)
from ccc_ros.analysis.nonlinear_diagram import section34_network_dict
from ccc_ros.network import parse_network


def net(beta3=0.25, alpha3=0.25, n=9):
    return parse_network(section34_network_dict(beta3, alpha3, n_vehicles=n))


def test_policy_derivatives_match_finite_differences():
    rp = net().vehicles[1].range_policy
    h, d = 21.3, 1e-3
    vp, e2, e3 = policy_derivatives(rp, h)
    V = rp.speed
    assert vp == pytest.approx((V(h + d) - V(h - d)) / (2 * d), rel=1e-6)
    assert 2 * e2 == pytest.approx((V(h + d) - 2 * V(h) + V(h - d)) / d ** 2, rel=1e-4)
    assert 6 * e3 == pytest.approx((V(h + 2 * d) - 2 * V(h + d) + 2 * V(h - d) - V(h - 2 * d)) / (2 * d ** 3),
                                   rel=1e-3)


def test_linear_recursion_matches_chapter2_httf():
    ln = pytest.importorskip("ccc_ros.analysis.linear_network")
    tr = pytest.importorskip("ccc_ros.analysis.transfer")
    network = net(1.0, 1.0)
    w = np.linspace(0.05, 2.0, 40)
    ours = np.array(link_response(network, 1j * w, 25.0))
    theirs = tr.httf(ln.LinearNetwork.from_network(network), 1j * w, vehicles="all")
    for i in (1, 4, 8):
        assert np.max(np.abs(ours[i] - np.asarray(theirs[i]).ravel()) / np.abs(ours[i])) < 1e-9


def test_taylor_tends_to_linear_gain_as_amplitude_vanishes():
    network = net()
    w = np.array([0.05, 0.18, 0.5, 1.0])
    lin = linear_gains(network, w)[-1]
    d1 = taylor_amplification(network, w, 1e-2)[0] - lin
    d2 = taylor_amplification(network, w, 1e-3)[0] - lin
    assert np.max(np.abs(taylor_amplification(network, w, 1e-6)[0] - lin)) < 1e-7  # sampling floor of Linf
    # the 2-omega harmonic (eps_2 v_amp^2) moves the peak of |v~| at first order: Phi - |G| = O(v_amp)
    assert np.all(np.abs(d2 / d1 - 0.1) < 0.01)


def _paper_real_form(network, omega, v_amp, h):
    """(A.39)-(A.48) in the paper's real 4-vector form z = [a, b, c, d] (s cos, s sin, v cos, v sin)."""
    F = np.array([[0.0, 1.0], [-1.0, 0.0]])
    G = (lambda th: np.array([[np.cos(th), -np.sin(th)], [np.sin(th), np.cos(th)]]))
    Istar = np.array([[0.0, 0.0], [0.0, 1.0]])
    z00 = {0: np.array([0.0, v_amp / omega, v_amp, 0.0])}  # (A.36)
    z10, z01, z03 = ({0: np.zeros(4)} for _ in range(3))
    for veh in network.vehicles[1:]:
        i = veh.index
        vp, e2, e3 = policy_derivatives(veh.range_policy, h)

        def Dmat(w):
            lower = sum(lk.alpha * vp / (i - lk.source) * G(w * lk.delay) for lk in veh.links)
            right = w * F + sum((lk.alpha + lk.beta) * G(w * lk.delay) for lk in veh.links)
            return np.block([[w * F, -np.eye(2)], [lower, right]])

        def B(lk):
            return np.array([[0.0, 0.0], [lk.alpha * vp / (i - lk.source), lk.beta]])

        E00 = sum(np.kron(B(lk), G(omega * lk.delay)) @ z00[lk.source] for lk in veh.links)
        z00[i] = np.linalg.solve(Dmat(omega), E00)
        E10, E01, E03 = np.zeros(4), np.zeros(4), np.zeros(4)
        for lk in veh.links:
            da, db = z00[lk.source][0] - z00[i][0], z00[lk.source][1] - z00[i][1]
            J = np.array([0, 0, (da ** 2 - db ** 2) / 2, da * db])
            K = np.array([0, 0, 3 * da ** 3 / 4 + 3 * da * db ** 2 / 4, 3 * da ** 2 * db / 4 + 3 * db ** 3 / 4])
            L = np.array([0, 0, da ** 3 / 4 - 3 * da * db ** 2 / 4, 3 * da ** 2 * db / 4 - db ** 3 / 4])
            n = i - lk.source
            E10 += np.kron(B(lk), G(2 * omega * lk.delay)) @ z10[lk.source] \
                + lk.alpha / n ** 2 * np.kron(Istar, G(2 * omega * lk.delay)) @ J * e2
            E01 += np.kron(B(lk), G(omega * lk.delay)) @ z01[lk.source] \
                + lk.alpha / n ** 3 * np.kron(Istar, G(omega * lk.delay)) @ K * e3
            E03 += np.kron(B(lk), G(3 * omega * lk.delay)) @ z03[lk.source] \
                + lk.alpha / n ** 3 * np.kron(Istar, G(3 * omega * lk.delay)) @ L * e3
        z10[i] = np.linalg.solve(Dmat(2 * omega), E10)
        z01[i] = np.linalg.solve(Dmat(omega), E01)
        z03[i] = np.linalg.solve(Dmat(3 * omega), E03)
    return z00, z10, z01, z03


def test_phasor_form_equals_paper_real_form():
    network = net(-0.4, 1.8, n=7)
    omega, v_amp = 0.3, 4.0
    ss = taylor_steady_state(network, [omega], v_amp)
    z00, z10, z01, z03 = _paper_real_form(network, omega, v_amp, 25.0)
    for i in range(7):
        for z, V in ((z00, ss.V00), (z10, ss.V10), (z01, ss.V01), (z03, ss.V03)):
            # a cos + b sin = Re((a - j b) e^{j w t}) for the velocity coefficients (c, d)
            assert complex(z[i][2], -z[i][3]) == pytest.approx(complex(V[i][0]), abs=1e-10)


@pytest.fixture(scope="module")
def sims():
    network = net(-0.4, 1.8)
    out = {}
    for v_amp in (0.5, 2.0):
        out[v_amp] = simulated_amplification(network, 0.18, v_amp, settle=120.0, dt=0.02)[-1]
    return network, out


def test_taylor_matches_simulation_for_small_amplitude(sims):
    network, sim = sims
    tay = taylor_amplification(network, [0.18], 0.5)[0, 0]
    lin = linear_gains(network, [0.18])[-1, 0]
    assert abs(tay - sim[0.5]) < 2e-3  # stated tolerance: 0.002 at v_amp = 0.5 m/s (measured ~3e-4)
    assert abs(tay - sim[0.5]) < abs(lin - sim[0.5])


def test_taylor_closer_to_simulation_than_linear(sims):
    network, sim = sims
    tay = taylor_amplification(network, [0.18], 2.0)[0, 0]
    lin = linear_gains(network, [0.18])[-1, 0]
    assert abs(tay - sim[2.0]) < 0.01
    assert abs(tay - sim[2.0]) < 0.3 * abs(lin - sim[2.0])


def test_eventual_condition_worst_case_at_steepest_slope():
    res = eventual_string_condition(net(-0.4, 1.8, n=41), (15.0, 25.0))
    assert res["worst_h_star"] == pytest.approx(20.0)  # V' is largest at the inflection point
    assert not res["string_stable"] and res["sup_gain"] > 1.0
    ok = eventual_string_condition(net(0.25, 0.25, n=41), (15.0, 25.0))
    assert ok["string_stable"] and ok["policy_condition"]


def test_policy_condition_cosine_policy():
    pc = policy_condition(net().vehicles[1].range_policy)
    assert pc["holds"]
    s = pc["sup_derivatives"]
    assert s[0] > 1.0 > s[1] > s[2]  # V' itself exceeds 1: (3.22) is for k > 1 only
