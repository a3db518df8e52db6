"""String stability (2.33) with plant stability (2.31); Fig. 2.8 points H, I, J, linear and nonlinear."""
import numpy as np
import pytest

from ccc_ros.analysis.linear_network import LinearNetwork, design_network, motif_network
from ccc_ros.analysis.string_stability import gain, string_field, string_stability
from ccc_ros.models.chain import ChainSimulator

A1, B1, TAU, SIGMA = 0.6, 0.7, 0.5, 0.2
H, I, J = (0.0, 0.0), (0.0, 0.8), (3.0, -0.85)  # (alpha2, beta2); J found near the boundary intersection


def m2(alpha2, beta2, sigma=SIGMA):
    return motif_network(2, A1, B1, TAU, alpha2, beta2, sigma)


def test_human_driver_amplifies_with_peak_near_145():
    r = string_stability(motif_network(1, A1, B1, TAU))
    assert r.plant_stable and not r.string_stable
    assert abs(r.peak_omega - 1.45) < 0.01 and r.sup_gain > 1.5
    assert r.low_frequency_curvature > 0  # tau = 0.5 > xi_cr: amplification from w = 0 on


def test_fig28_H_low_frequency_amplification():
    r = string_stability(m2(*H))
    assert r.plant_stable and not r.string_stable
    assert r.low_frequency_curvature > 0 and r.amplifying_bands[0][0] <= 1e-3  # band starts at w -> 0
    assert abs(r.sup_gain - string_stability(motif_network(1, A1, B1, TAU)).sup_gain ** 2) < 1e-6  # T_h^2


def test_fig28_I_attenuates_at_all_frequencies():
    r = string_stability(m2(*I))
    assert r.plant_stable and r.string_stable and r.amplifying_bands == []
    w = np.geomspace(1e-3, 50, 5000)
    assert gain(m2(*I), w).max() < 1.0


def test_fig28_J_two_separate_bands():
    r = string_stability(m2(*J))
    assert r.plant_stable and not r.string_stable
    assert len(r.amplifying_bands) == 2
    (lo1, hi1), (lo2, hi2) = r.amplifying_bands
    assert lo1 > 0.1 and hi1 < lo2  # neither band reaches w = 0; a gap between them
    assert lo1 < 1.45 < hi1 and lo2 < 3.75 < hi2  # the paper's two simulated frequencies


def test_narrow_peak_is_found():
    # near the Hopf boundary the peak is tall and narrow (width ~ |Re lambda| ~ 1e-7); the scan seeded by
    # Im(lambda) must find its top, not only its shoulder
    from ccc_ros.analysis.dsubdivision import m1_plant_boundary
    b, a = m1_plant_boundary(5.0, np.pi / 2, 0.2)
    lin = motif_network(1, a * 0.9999999, b, 0.2)
    r = string_stability(lin, points=100)
    lam = r.plant.rightmost_root
    assert r.plant_stable and -1e-6 < lam.real < 0
    fine = np.linspace(abs(lam.imag) - 2e-6, abs(lam.imag) + 2e-6, 20001)
    top = gain(lin, fine).max()
    assert top > 1e7 and abs(r.peak_omega - fine[np.argmax(gain(lin, fine))]) < 1e-7
    assert r.sup_gain > 0.995 * top


@pytest.mark.parametrize("lin", [motif_network(1, 9.6, 3.1, 0.2), motif_network(2, A1, B1, TAU, -2.86, 1.6, 0.2)])
def test_plant_unstable_is_never_string_stable(lin):
    # |G(jw)| < 1 at every w > 0 here, but the network is plant unstable: the verdict must be False
    r = string_stability(lin)
    assert r.max_local_gain < 1 and r.low_frequency_curvature < 0
    assert not r.plant_stable and r.rightmost_root_real > 0.5
    assert not r.string_stable
    f, _ = string_field(lin, np.geomspace(1e-3, 30, 500))
    assert f[0] < 0  # the |G| test alone would pass


def _m2_scenario(alpha2, beta2):
    return design_network({"range_policy": {"v_max": 30, "h_st": 5, "h_go": 35}, "h_star": 20, "vehicles": [
        {"kind": "head"},
        {"kind": "human", "links": [{"from": 0, "alpha": A1, "beta": B1, "delay": TAU}]},
        {"kind": "ccc", "links": [{"from": 1, "alpha": A1, "beta": B1, "delay": TAU},
                                  {"from": 0, "alpha": alpha2, "beta": beta2, "delay": SIGMA}]}]})


@pytest.mark.parametrize("case,omegas", [(H, (1.45,)), (I, (1.45,)), (J, (1.45, 3.75))])
def test_nonlinear_simulation_243_matches_linear_gain(case, omegas):
    net = _m2_scenario(*case)
    lin = LinearNetwork.from_network(net)
    v_star = 15.0  # V(20) = 15 m/s, amplitude 1 m/s per frequency (section 2.3.2)
    sim = ChainSimulator(net, lambda t: v_star + sum(np.sin(w * t) for w in omegas), dt=0.02)
    out = sim.run(70.0)
    t = out["t"]
    keep = t > 40.0
    X = np.column_stack([np.ones(keep.sum())] + [f(w * t[keep]) for w in omegas for f in (np.sin, np.cos)])
    for i in (1, 2):
        c, *_ = np.linalg.lstsq(X, out["v"][keep, i], rcond=None)
        for k, w in enumerate(omegas):
            amp = np.hypot(c[1 + 2 * k], c[2 + 2 * k])
            g = gain(lin, [w], i)[0, 0]
            assert abs(amp - g) < 0.03 * g
            assert (amp > 1) == (g > 1)
    if case == J:  # vehicle 1 amplifies only the slow wave, vehicle 2 both
        assert gain(lin, [3.75], 1)[0, 0] < 1 < gain(lin, [1.45], 1)[0, 0]
