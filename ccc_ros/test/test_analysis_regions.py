"""Region filling of diagram masks (D-subdivision, 2.34-2.37): the same verdicts as testing every node."""
import numpy as np

from ccc_ros.analysis.diagram import compute_diagram, vehicle_stable_mask
from ccc_ros.analysis.dsubdivision import Curve
from ccc_ros.analysis.linear_network import motif_network
from ccc_ros.analysis.regions import curve_band, fill_regions, sign_change_band
from ccc_ros.analysis.roots import axis_grid
from ccc_ros.analysis.string_stability import W_MIN, gain_bound_frequency, string_field


def test_no_unmarked_neighbours_lie_on_both_sides_of_a_curve():
    beta, alpha = np.linspace(-1, 1, 57), np.linspace(-1, 1, 43)
    t = np.linspace(0, 2 * np.pi, 40)  # a coarse polygon: its straight sides are the curve
    for r, cx in ((0.5, 0.0), (0.013, 0.31), (0.9, 0.6)):
        bx, ay = cx + r * np.cos(t), 0.1 + r * np.sin(t)
        band = curve_band([Curve("plant", "circle", bx, ay, t)], beta, alpha)
        B, A = np.meshgrid(beta, alpha)
        from matplotlib.path import Path
        inside = Path(np.column_stack([bx, ay])).contains_points(np.column_stack([B.ravel(), A.ravel()]))
        inside = inside.reshape(B.shape)
        free = ~band
        for a, b in ((np.s_[1:, :], np.s_[:-1, :]), (np.s_[:, 1:], np.s_[:, :-1])):
            assert not np.any(free[a] & free[b] & (inside[a] != inside[b]))
        assert band.sum() < 8 * (2 * np.pi * r / (beta[1] - beta[0]) + 4)  # a band, not the plane


def test_regions_with_disagreeing_samples_are_evaluated_node_by_node():
    z = np.add.outer(np.linspace(-1, 1, 30), np.linspace(-1, 1, 50) ** 3)  # zero set unknown to the caller
    calls = []

    def evaluate(idx):
        calls.append(len(idx))
        return z.ravel()[idx]

    band = np.zeros(z.shape, dtype=bool)
    values, done = fill_regions(band, evaluate, lambda v: v < 0, step=8)
    assert np.array_equal(values.reshape(z.shape) < 0, z < 0) and done.all() and len(calls) == 2
    # with the band of its sign changes, one region each side and no second pass
    calls.clear()
    values, done = fill_regions(sign_change_band(z), evaluate, lambda v: v < 0, step=8)
    assert np.array_equal(values.reshape(z.shape) < 0, z < 0) and len(calls) == 1 and done.sum() < z.size / 2


def _every_node(lin, rows, beta_lim, alpha_lim, n):
    base = lin.take([0])
    B, A = np.meshgrid(np.linspace(*beta_lim, n), np.linspace(*alpha_lim, n))
    lg = base.with_gains(rows, A.ravel(), B.ravel())
    bound = base.with_gains(rows, max(map(abs, alpha_lim)), max(map(abs, beta_lim)))
    fixed = np.ones(lg.grid_size, dtype=bool)
    for i in sorted(set(base.follower.tolist()) - set(base.follower[rows].tolist())):
        fixed &= vehicle_stable_mask(lg, i, axis_grid(bound, 300), fixed)[0]
    plant = fixed.copy()
    for i in sorted(set(base.follower[rows].tolist())):
        plant &= vehicle_stable_mask(lg, i, axis_grid(bound, 300), fixed)[0]
    f, _ = string_field(lg, np.geomspace(W_MIN * 10, gain_bound_frequency(bound), 300))
    return plant.reshape(n, n), (plant & (f < 0)).reshape(n, n)


def test_m1_and_m2_masks_equal_testing_every_node():
    cases = ((motif_network(1, 0.6, 0.7, 0.2), [0], (-1, 4), (-0.5, 6)),
             (motif_network(2, 0.6, 0.7, 0.5, 0.0, 0.0, 0.2), [2], (-1, 3), (-1.5, 4.5)))
    for lin, rows, bl, al in cases:
        d = compute_diagram(lin, rows, bl, al, (90, 90))
        plant, string = _every_node(lin, rows, bl, al, 90)
        assert 0.3 < plant.mean() < 0.95 and string.sum() > 100
        assert np.array_equal(d.plant_stable, plant) and np.array_equal(d.string_stable, string)


def test_refined_count_decides_points_next_to_the_d_curve_like_the_spectral_roots():
    from ccc_ros.analysis.diagram import refined_root_count
    from ccc_ros.analysis.dsubdivision import m1_plant_boundary
    from ccc_ros.analysis.roots import rhp_root_count, spectral_roots
    from ccc_ros.analysis.diagram import _axis_values
    lin = motif_network(1, 0.6, 0.7, 0.2)
    W = np.array([1.0, 2.5, 4.0, 6.0])
    b, a = m1_plant_boundary(W, np.pi / 2, 0.2)  # (2.50): a root at j W
    shift = np.array([-1e-3, 1e-3])
    B, A = np.repeat(b, 2), np.repeat(a, 2) + np.tile(shift, len(W))
    lg = lin.with_gains([0], A, B)
    w = axis_grid(lin.with_gains([0], 8.0, 8.0), 300)
    _, coarse = rhp_root_count(_axis_values(lg, 1, w))
    assert not coarse.any()  # 300 samples cannot resolve a root 1e-3 from the axis
    count, reliable = refined_root_count(lg, 1, w, np.arange(len(A)))
    assert reliable.all()
    expected = [int(np.sum(spectral_roots(lg.kappa[0, p], lg.phi[0, p], lg.delay, N=32, count=20).real > 0))
                for p in range(len(A))]
    assert count.tolist() == expected and len(set(expected)) > 1  # both sides of the curve
