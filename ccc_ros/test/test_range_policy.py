"""Range policy V(h) (2.9)-(2.11) and its slope."""
import math

import numpy as np
import pytest

from ccc_ros.models.range_policy import RangePolicy, RangePolicyError, range_policy_gap


def test_values_of_the_cosine_policy():
    rp = RangePolicy(v_max=30.0, h_st=5.0, h_go=35.0)
    assert rp.speed(5.0) == 0.0 and rp.speed(0.0) == 0.0
    assert rp.speed(35.0) == 30.0 and rp.speed(100.0) == 30.0
    assert rp.speed(20.0) == pytest.approx(15.0)            # midpoint: v_max / 2
    assert rp.speed(12.5) == pytest.approx(15.0 * (1 - math.cos(math.pi / 4)))
    # V'(h*) at h* = 20: v_max pi / (2 (h_go - h_st)) = pi/2, the value behind xi_cr = 1/pi (2.64)
    assert rp.slope(20.0) == pytest.approx(math.pi / 2)


def test_linear_policy_2_10():
    rp = RangePolicy(30.0, 5.0, 35.0, shape="linear")
    assert rp.speed(20.0) == pytest.approx(15.0)
    assert rp.slope(10.0) == pytest.approx(1.0)


def test_continuity_and_slope_matches_finite_differences():
    rp = RangePolicy(32.0, 4.0, 38.0)
    h = np.linspace(0, 50, 20001)
    v = rp.speed(h)
    assert np.max(np.abs(np.diff(v))) < 32.0 * math.pi / 2 / 34 * (h[1] - h[0]) * 1.01
    fd = np.gradient(v, h)
    assert np.max(np.abs(fd - rp.slope(h))) < 1e-3
    # (2.11) is C1 at h_st and h_go: the slope vanishes at both ends
    assert rp.slope(4.0 + 1e-9) < 1e-6 and rp.slope(38.0 - 1e-9) < 1e-6


def test_inverse_is_the_equilibrium_gap():
    rp = RangePolicy(30.0, 5.0, 35.0)
    for v in (0.5, 10.0, 15.0, 29.5):
        assert rp.speed(rp.gap(v)) == pytest.approx(v)
    with pytest.raises(RangePolicyError, match="outside"):
        rp.gap(31.0)


def test_vectorised_inverse_is_the_gap_of_each_policy_and_clips_at_the_ends():
    """range_policy_gap per element: the midpoint speed v_max/2 sits at the midpoint gap (h_st + h_go)/2 for both
    shapes; speeds at or beyond v_max map to h_go, speeds at or below 0 to h_st."""
    v_max, h_st, h_go = np.array([30.0, 36.0]), np.array([5.0, 3.0]), np.array([35.0, 45.0])
    np.testing.assert_allclose(range_policy_gap(v_max / 2, v_max, h_st, h_go), [20.0, 24.0])
    np.testing.assert_allclose(range_policy_gap(v_max / 2, v_max, h_st, h_go, linear=True), [20.0, 24.0])
    np.testing.assert_array_equal(range_policy_gap([40.0, 36.0], v_max, h_st, h_go), h_go)
    np.testing.assert_array_equal(range_policy_gap([-1.0, 0.0], v_max, h_st, h_go), h_st)
    rp = RangePolicy(30.0, 5.0, 35.0, shape="linear")
    assert rp.gap(6.0) == pytest.approx(11.0)                # h_st + (h_go - h_st) v / v_max


def test_higher_derivatives_match_finite_differences_and_their_sup():
    """(2.11): V^(k) = (v_max/2) c^k times sin, cos, -sin, -cos for k = 1, 2, 3, 4, c = pi/(h_go - h_st); the sup
    over (h_st, h_go) is (v_max/2) c^k."""
    rp = RangePolicy(32.0, 4.0, 38.0)
    h, d = 17.3, 1e-3
    for k in (1, 2, 3):
        fd = (rp.middle_derivative(h + d, k) - rp.middle_derivative(h - d, k)) / (2 * d)
        assert float(rp.middle_derivative(h, k + 1)) == pytest.approx(float(fd), rel=1e-6)
    assert float(rp.middle_derivative(h, 1)) == pytest.approx(rp.slope(h))
    c = math.pi / 34.0
    assert float(rp.middle_derivative(h, 4)) == pytest.approx(-16.0 * c ** 4 * math.cos(c * (h - 4.0)))
    grid = np.linspace(4.0, 38.0, 40001)
    for k in (1, 2, 3, 4):
        assert rp.derivative_sup(k) == pytest.approx(16.0 * c ** k)
        assert np.max(np.abs(rp.middle_derivative(grid, k))) == pytest.approx(rp.derivative_sup(k), rel=1e-6)
    lin = RangePolicy(30.0, 5.0, 35.0, shape="linear")
    assert lin.derivative_sup(1) == pytest.approx(1.0) and lin.derivative_sup(2) == 0.0
    with pytest.raises(RangePolicyError, match="order"):
        rp.middle_derivative(h, 0)


@pytest.mark.parametrize("kwargs, field", [({"v_max": -1.0}, "v_max"), ({"h_go": 4.0}, "h_go"),
                                           ({"h_st": float("nan")}, "h_st"), ({"shape": "cubic"}, "shape")])
def test_impossible_parameters_name_the_field(kwargs, field):
    with pytest.raises(RangePolicyError, match=field):
        RangePolicy(**kwargs)
