"""D-subdivision boundaries: closed forms (2.50)-(2.62) against the HTTF, the anchor points (2.63)."""
import numpy as np

from ccc_ros.analysis import dsubdivision as ds
from ccc_ros.analysis.critical_delay import anchor_points
from ccc_ros.analysis.diagram import compute_diagram
from ccc_ros.analysis.linear_network import motif_network
from ccc_ros.analysis.roots import spectral_roots
from ccc_ros.analysis.string_stability import W_MIN, gain, string_field
from ccc_ros.analysis.transfer import low_frequency_curvature

VP = np.pi / 2
A1, B1, TAU = 0.6, 0.7, 0.5


def _gain_and_slopes(lin, w, h=1e-4):
    g = [gain(lin, [w + k * h])[0, 0] for k in (-1, 0, 1)]
    return g[1], (g[2] - g[0]) / (2 * h), (g[2] - 2 * g[1] + g[0]) / h ** 2


def test_printed_259_equals_its_derivation_and_is_the_boundary():
    w = np.linspace(0.05, 4, 60)
    lit = np.array(ds.m1_string_boundary(w, VP, 0.2))
    der = np.array(ds.m1_string_boundary_derived(w, VP, 0.2))
    ok = np.isfinite(lit)
    assert np.array_equal(ok, np.isfinite(der)) and ok.sum() > 100
    assert np.allclose(lit[ok], der[ok], rtol=1e-9, atol=1e-12)
    for k in range(0, 60, 7):
        for br in (0, 2):
            b, a = lit[br, k], lit[br + 1, k]
            if np.isfinite(a):
                g, dg, _ = _gain_and_slopes(motif_network(1, a, b, 0.2), w[k])
                assert abs(g - 1) < 1e-9 and abs(dg) < 1e-6  # (2.36)


def test_anchor_points_263_are_the_zero_frequency_ends_of_259():
    for xi in (0.1, 0.2, 0.25):
        (bm, am), (bp, ap) = anchor_points(VP, xi)
        lit = ds.m1_string_boundary(np.array([1e-4]), VP, xi)
        assert abs(lit[0][0] - bm) < 1e-5 and abs(lit[1][0] - am) < 1e-5
        assert abs(lit[2][0] - bp) < 1e-5 and abs(lit[3][0] - ap) < 1e-5
        assert abs(am - 2 * (VP - bm)) < 1e-12  # anchor- lies on (2.62)


def test_zero_frequency_boundaries_261_262_257_258_are_c2_zero():
    for beta in (0.2, 1.0, 1.7):
        a62 = ds.m1_string_boundary_zero(beta, VP)[1]
        assert abs(low_frequency_curvature(motif_network(1, a62, beta, 0.2))[0]) < 1e-12
    for n in (2, 3, 5):
        for beta_n in (-0.4, 0.5, 1.2):
            a57, a58 = ds.mn_string_boundary_zero(beta_n, n, VP, A1, B1)
            assert abs(low_frequency_curvature(motif_network(n, A1, B1, TAU, a58, beta_n, 0.2))[0]) < 1e-12
            assert abs(a57 + n * A1) < 1e-15


def test_mn_plant_boundary_251_closed_form_equals_generic_and_gives_imaginary_roots():
    W = np.linspace(0.2, 6, 25)
    for n, sigma in ((2, 0.2), (3, 0.3)):
        lin = motif_network(n, A1, B1, TAU, 0.0, 0.0, sigma)
        b, a = ds.mn_plant_boundary(W, n, VP, A1, B1, TAU, sigma)
        c = ds.plant_boundaries(lin, lin.ccc_links(n), W)
        bc, ac = ds.mn_plant_boundary(c[0].omega, n, VP, A1, B1, TAU, sigma)
        assert np.allclose(c[0].beta, bc) and np.allclose(c[0].alpha, ac) and set(W) <= set(c[0].omega)
        assert np.allclose(c[1].alpha, -n * A1)  # (2.52)
        for k in (3, 12, 20):
            lk = lin.with_gains(lin.ccc_links(n), a[k], b[k])
            rows = lk.links_of(n)
            r = spectral_roots(lk.kappa[rows, 0], lk.phi[rows, 0], lk.delay[rows], count=30)
            assert np.min(np.abs(r - 1j * W[k])) < 1e-7


def test_mn_string_boundary_253_is_a_maximum_with_unit_gain():
    w = np.linspace(0.1, 4.5, 45)
    for n in (2, 3):
        br = ds.mn_string_boundary(w, n, VP, A1, B1, TAU, TAU, 0.2)
        checked = 0
        for k in range(0, 45, 4):
            for j in (0, 2):
                b, a = br[j][k], br[j + 1][k]
                if np.isfinite(a):
                    g, dg, ddg = _gain_and_slopes(motif_network(n, A1, B1, TAU, a, b, 0.2), w[k])
                    assert abs(g - 1) < 1e-9 and abs(dg) < 1e-6 and ddg < 0  # (2.36)
                    checked += 1
        assert checked > 8


def test_numerical_string_boundary_ends_its_curved_part_at_the_anchors():
    xi = 0.2
    lin = motif_network(1, A1, B1, xi)
    d = compute_diagram(lin, [0], (-0.5, 3.5), (-0.5, 5.5), (121, 121))
    h = d.beta[1] - d.beta[0]
    pts = np.concatenate([np.column_stack([c.beta, c.alpha]) for c in d.curves if c.label.startswith("numerical")])
    pts = pts[np.isfinite(pts).all(axis=1)]
    omega = np.geomspace(W_MIN, 40, 800)
    _, wcr = string_field(lin.with_gains([0], pts[:, 1], pts[:, 0]), omega)
    (bm, am), (bp, ap) = anchor_points(VP, xi)
    line62 = np.abs(pts[:, 1] - 2 * (VP - pts[:, 0])) < 2 * h
    line61 = np.abs(pts[:, 1]) < 2 * h
    curved = wcr > 0.2
    # the straight sides of the domain, up to the anchors: w_cr -> 0 there (2.61-2.62)
    assert np.all(wcr[line62 & (pts[:, 1] > 3 * h) & (pts[:, 1] < am - 3 * h)] < 0.2)
    assert np.all(wcr[line61 & (pts[:, 0] > VP + 3 * h) & (pts[:, 0] < bp - 3 * h)] < 0.2)
    for b0, a0 in ((bm, am), (bp, ap)):
        dist = np.hypot(pts[:, 0] - b0, pts[:, 1] - a0)
        assert dist.min() < 2 * h  # the numerical boundary passes through the anchor point
        assert dist[curved].min() < 0.15  # and the w_cr > 0 part ends there
    # the string-stable domain is exactly bounded by those curves: its gains lie right of (2.62), above (2.61)
    A, B = np.meshgrid(d.alpha, d.beta, indexing="ij")
    inside = d.string_stable
    assert np.all(A[inside] > -h) and np.all(A[inside] - 2 * (VP - B[inside]) > -2 * h)


def test_numerical_tracing_of_string_boundaries_matches_253_and_works_for_combinations():
    w = np.linspace(0.1, 6, 50)
    lin = motif_network(2, A1, B1, TAU, 0.0, 0.0, 0.2)
    curves = ds.trace_string_boundaries(lin, [2], (-1, 2.5), (-1.5, 4), w, grid=(40, 40))
    pts = np.concatenate([np.column_stack([c.omega, c.beta, c.alpha]) for c in curves])
    assert len(pts) > 30
    br = ds.mn_string_boundary(pts[:, 0], 2, VP, A1, B1, TAU, TAU, 0.2)
    dist = np.fmin(np.hypot(br[0] - pts[:, 1], br[1] - pts[:, 2]), np.hypot(br[2] - pts[:, 1], br[3] - pts[:, 2]))
    assert np.mean(dist < 1e-6) > 0.95
    # union M2 U M3 (2.66): no closed form; the traced points are where |G| touches 1 from below
    from ccc_ros.analysis.linear_network import LinearNetwork
    links = [(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (3, 2, A1, B1, TAU), (3, 1, 0.0, 0.8, 0.3), (3, 0, 0, 0, 0.3)]
    un = LinearNetwork.from_links(links, VP, 4, ("head", "human", "human", "ccc"))
    row = np.flatnonzero((un.follower == 3) & (un.source == 0))
    curves = ds.trace_string_boundaries(un, row, (-1, 3), (-1.5, 5), w, grid=(40, 40))
    pts = np.concatenate([np.column_stack([c.omega, c.beta, c.alpha]) for c in curves])
    assert len(pts) > 20
    for wk, b, a in pts[:: max(1, len(pts) // 8)]:
        g, dg, ddg = _gain_and_slopes(un.with_gains(row, a, b), wk)
        assert abs(g - 1) < 1e-8 and abs(dg) < 1e-5 and ddg < 0
