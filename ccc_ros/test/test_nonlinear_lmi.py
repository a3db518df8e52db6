"""Theorem 8 (LMIs 3.13-3.14 over D_h) and the linear plant-stability count used beside it."""
import numpy as np
import pytest

from ccc_ros.analysis.nonlinear_diagram import section34_network_dict
from ccc_ros.analysis.nonlinear_lmi import (delay_structure, linear_unstable_roots, network_lmi, slope_range,
                                            vehicle_lmi)
from ccc_ros.network import parse_network

D_H = (15.0, 25.0)


def net(beta3, alpha3, n=9):
    return parse_network(section34_network_dict(beta3, alpha3, n_vehicles=n))


def test_delay_structure_collects_equal_delays():
    veh = net(0.25, 0.25).vehicles[4]
    sig, groups = delay_structure(veh)  # (3.8): 0 < sigma = 0.2 < xi = 0.5
    assert sig.tolist() == [0.0, 0.2, 0.5]
    assert [sorted(lk.source for lk in g) for g in groups] == [[], [1, 2], [3]]


def test_slope_range_of_section34_domain():
    lo, hi = slope_range(net(0.25, 0.25).vehicles[1].range_policy, D_H)
    assert lo == pytest.approx(np.pi / 2 * np.sin(np.pi / 3), rel=1e-6)  # V'(15) = V'(25)
    assert hi == pytest.approx(np.pi / 2, rel=1e-6)  # V'(20), the inflection point


@pytest.mark.parametrize("solver", ["CLARABEL", "SCS"])
def test_certificate_inside_plant_stable_region(solver):
    network = net(0.25, 0.25)
    for i in (1, 4):  # the human driver and a CCC vehicle with links to 1, 2, 3 ahead
        res = vehicle_lmi(network.vehicles[i], D_H, solver=solver)
        assert res.feasible, res.status
        assert res.max_eig < 0.0 and res.checked_points >= 17
        for X in [res.P, *res.Q, *res.R, *res.W]:
            assert np.linalg.eigvalsh(X).min() > 0.0
        assert len(res.Q) == len(res.W) == len(res.sigma) - 1 and len(res.R) == len(res.sigma) - 2
        assert linear_unstable_roots(network.vehicles[i], 25.0) == 0


@pytest.mark.parametrize("beta3, alpha3", [(0.2, -2.0), (0.0, -1.5)])
def test_no_certificate_far_outside(beta3, alpha3):
    # alpha3 < -3 alpha1 = -0.9: D_i(0) = sum phi < 0, a real root in the right half plane (2.52)
    veh = net(beta3, alpha3).vehicles[4]
    assert linear_unstable_roots(veh, 25.0) >= 1
    assert not vehicle_lmi(veh, D_H).feasible


def test_lmi_is_conservative_but_consistent_with_reference_points():
    # the independent reference's (0.2, -0.4) is linearly plant/string stable yet diverged in simulation:
    # Theorem 8 gives no certificate there; the benchmark (no V2V) and B = (0.25, 0.25) have one.
    assert not network_lmi(net(0.2, -0.4), D_H)["plant_stable"]
    assert network_lmi(parse_network(section34_network_dict(None, None, n_vehicles=9)), D_H)["plant_stable"]
    res = network_lmi(net(0.25, 0.25), D_H)
    assert res["plant_stable"] and res["first_failure"] is None


def test_narrower_domain_is_easier():
    # (3.13) must hold for every Psi in D_h: a certificate on D_h is one on any sub-domain
    veh = net(0.0, 0.9).vehicles[4]
    wide, point = vehicle_lmi(veh, D_H), vehicle_lmi(veh, (25.0, 25.0))
    assert point.feasible
    assert (not wide.feasible) or point.feasible


def test_root_count_agrees_with_spectral_roots():
    roots = pytest.importorskip("ccc_ros.analysis.roots")
    for beta3, alpha3 in [(0.25, 0.25), (1.0, 1.0), (0.2, -2.0), (-0.5, 3.0), (2.0, 3.0)]:
        veh = net(beta3, alpha3).vehicles[4]
        vp = veh.range_policy.slope(25.0)
        kappa = [lk.alpha + lk.beta for lk in veh.links]
        phi = [lk.alpha * vp / (4 - lk.source) for lk in veh.links]
        lam = roots.spectral_roots(kappa, phi, [lk.delay for lk in veh.links])
        assert (linear_unstable_roots(veh, 25.0) == 0) == bool(lam[0].real < 0), (beta3, alpha3, lam[0])


def test_delay_dependence_is_conservative_but_sound():
    # human driver (0.3, 0.5): linearly stable up to a delay near 1.1 s; Theorem 8 certifies 0.2 and 0.5 s, never
    # a delay where the linearisation at some h in D_h is unstable
    for tau, lmi_expected in [(0.2, True), (0.5, True), (1.2, False), (2.0, False)]:
        data = {"range_policy": {"v_max": 30, "h_st": 5, "h_go": 35}, "h_star": 25.0,
                "vehicles": [{"profile": {"kind": "constant", "speed": 22.5}},
                             {"links": [{"from": 0, "alpha": 0.3, "beta": 0.5, "delay": tau}]}]}
        veh = parse_network(data).vehicles[1]
        feasible = vehicle_lmi(veh, D_H).feasible
        assert feasible == lmi_expected, tau
        if feasible:
            assert all(linear_unstable_roots(veh, h) == 0 for h in np.linspace(*D_H, 5))
        if tau >= 1.2:
            assert linear_unstable_roots(veh, 25.0) > 0
