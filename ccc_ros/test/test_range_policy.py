"""Range policy V(h) (2.9)-(2.11) and its slope."""
import math

import numpy as np
import pytest

from ccc_ros.models.range_policy import RangePolicy, RangePolicyError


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


@pytest.mark.parametrize("kwargs, field", [({"v_max": -1.0}, "v_max"), ({"h_go": 4.0}, "h_go"),
                                           ({"h_st": float("nan")}, "h_st"), ({"shape": "cubic"}, "shape")])
def test_impossible_parameters_name_the_field(kwargs, field):
    with pytest.raises(RangePolicyError, match=field):
        RangePolicy(**kwargs)
