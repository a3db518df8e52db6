"""Critical delay (2.64) of M1 and its numerical confirmation on fine grids."""
import numpy as np
import pytest

from ccc_ros.analysis.critical_delay import anchor_points, critical_delay, m1_anchor_report
from ccc_ros.analysis.diagram import compute_diagram
from ccc_ros.analysis.linear_network import motif_network
from ccc_ros.models.range_policy import RangePolicy

VP = RangePolicy(30, 5, 35).slope(20.0)


def test_xi_cr_is_one_over_pi_for_the_chapter2_range_policy():
    assert abs(VP - np.pi / 2) < 1e-12
    assert abs(critical_delay(VP) - 1 / np.pi) < 1e-12  # 0.3183 s (the paper prints ~0.325 s)
    rep = m1_anchor_report(VP, 1 / np.pi)
    assert np.allclose(rep.minus, (VP, 0.0), atol=1e-12) and np.allclose(rep.plus, (VP, 0.0), atol=1e-12)


def _stable_count(xi, box_b=(1.2, 2.0), box_a=(-0.05, 0.5), n=90):
    d = compute_diagram(motif_network(1, 0.6, 0.7, xi), [0], box_b, box_a, (n, n))
    return int(d.string_stable.sum()), d


def test_no_string_stable_gain_just_above_xi_cr_and_some_just_below():
    xi_cr = critical_delay(VP)
    below, d = _stable_count(0.97 * xi_cr)
    assert below > 20
    (bm, am), (bp, _) = anchor_points(VP, 0.97 * xi_cr)
    B = np.broadcast_to(d.beta, d.string_stable.shape)[d.string_stable]
    A = np.broadcast_to(d.alpha[:, None], d.string_stable.shape)[d.string_stable]
    h = d.beta[1] - d.beta[0]
    assert np.all(A > -h) and np.all(A > 2 * (VP - B) - 2 * h) and B.max() < bp + 2 * h  # bounded by 2.61/2.62
    assert B.min() < bm < B.max() and A.max() > am  # and it reaches past the anchor- (the w_cr > 0 branch)
    above, _ = _stable_count(1.03 * xi_cr)
    assert above == 0
    wide = compute_diagram(motif_network(1, 0.6, 0.7, 1.03 * xi_cr), [0], (-1, 4), (-0.5, 6), (70, 70))
    assert not wide.string_stable.any() and wide.plant_stable.any()


def test_anchor_points_reject_zero_delay():
    with pytest.raises(ValueError, match="xi"):
        anchor_points(VP, 0.0)
