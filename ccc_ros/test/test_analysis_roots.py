"""Characteristic roots by the spectral method vs D-subdivision (2.31, 2.34-2.35, 2.50, 2.52)."""
import numpy as np

from ccc_ros.analysis.dsubdivision import m1_plant_boundary
from ccc_ros.analysis.linear_network import motif_network
from ccc_ros.analysis.roots import characteristic_value, plant_stability, rhp_root_count, spectral_roots

VP = np.pi / 2


def test_delay_free_case_is_the_quadratic():
    r = spectral_roots([2.0], [1.0], [0.0])
    assert np.allclose(sorted(r.real), [-1, -1], atol=1e-6)


def test_spectral_roots_are_roots_and_converge():
    kappa, phi, xi = [1.3], [0.6 * VP], [0.5]
    r16 = spectral_roots(kappa, phi, xi, N=16, polish=False)
    r32 = spectral_roots(kappa, phi, xi, N=32)
    assert abs(r16[0] - r32[0]) < 1e-8
    d, _ = characteristic_value(r32[:6], kappa, phi, xi)
    assert np.all(np.abs(d) < 1e-9)
    assert abs(r32[0].real + 0.553485267) < 1e-8  # human driver of ch. 2 (alpha 0.6, beta 0.7, tau 0.5)


def test_hopf_crossing_at_red_boundary_250_xi_02():
    xi = 0.2
    for Om in (1.0, 3.0, 6.0):
        b, a = m1_plant_boundary(Om, VP, xi)
        on = spectral_roots([a + b], [a * VP], [xi])
        assert abs(on[0].real) < 1e-9 and abs(abs(on[0].imag) - Om) < 1e-8  # roots +-j Omega on the boundary
        # normal direction of the boundary curve in the (beta, alpha) plane
        h = 1e-4
        b2, a2 = m1_plant_boundary(Om + h, VP, xi)
        tb, ta = (b2 - b) / h, (a2 - a) / h
        nb, na = -ta / np.hypot(tb, ta), tb / np.hypot(tb, ta)
        eps = 0.02
        sides = [spectral_roots([a + sg * eps * na + b + sg * eps * nb], [(a + sg * eps * na) * VP], [xi])[0]
                 for sg in (-1, 1)]
        assert sides[0].real * sides[1].real < 0  # a complex pair crosses the imaginary axis
        assert all(abs(z.imag) > 0.5 * Om for z in sides)  # complex, near +-j Omega: Hopf, not a real root


def test_zero_boundary_252_real_root_crossing():
    # M2: alpha2 = -2 alpha1 (2.52) is where a real root crosses 0
    below = plant_stability(motif_network(2, 0.6, 0.7, 0.5, -1.25, 0.8, 0.2))
    above = plant_stability(motif_network(2, 0.6, 0.7, 0.5, -1.15, 0.8, 0.2))
    assert not below.stable and below.vehicle == 2 and abs(below.rightmost_root.imag) < 1e-9
    assert above.roots[2][0].real < 0


def test_argument_principle_count_agrees_with_spectral_method():
    rng = np.random.default_rng(1)
    w = np.linspace(0, 40, 6000)
    for _ in range(40):
        k = rng.uniform(-1, 4, 2)
        p = rng.uniform(-0.5, 4, 2)
        xi = rng.uniform(0.05, 0.8, 2)
        d = characteristic_value(1j * w, k, p, xi)[0]
        count, ok = rhp_root_count(d)
        roots = spectral_roots(k, p, xi, count=20)
        if ok:
            assert count == int(np.sum(roots.real > 0))


def test_root_count_without_per_sample_phases_equals_the_phase_step_sum_on_a_coarse_m1_grid():
    """The count from the end phases and the branch-cut crossings (no arctangent per sample) equals the sum of
    every sample's phase step, point by point, on a 40 x 40 M1 grid at 300 and at 30 axis samples (the coarse
    axis leaves most points inconclusive, which must then come out as the step sum says)."""
    from ccc_ros.analysis import roots
    from ccc_ros.analysis.diagram import _axis_values
    from ccc_ros.analysis.linear_network import motif_network

    base = motif_network(1, 0.6, 0.7, 0.2).take([0])
    B, A = np.meshgrid(np.linspace(-1, 4, 40), np.linspace(-0.5, 6, 40))
    lg = base.with_gains(np.array([0]), A.ravel(), B.ravel())
    i = int(base.follower[0])
    for points in (300, 30):
        w = roots.axis_grid(base.with_gains(np.array([0]), 6.0, 4.0), points)
        d = _axis_values(lg, i, w)
        count, reliable = roots.rhp_root_count(d)
        ref_count, ref_reliable = roots._phase_steps_count(d, np.pi / 3)
        assert np.array_equal(reliable, ref_reliable)
        assert np.array_equal(count, ref_count)
        assert reliable.any() and (count[reliable] == 0).any() and (count[reliable] > 0).any()
