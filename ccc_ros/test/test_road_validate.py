"""GNSS along-road gap vs the recorded IVS + vehicle length on a real OpenACC excerpt (ZalaZONE circle).

Bounds, measured on this excerpt (45 s, vehicles 1-4, `python -m ccc_ros.road.validate <excerpt> --hops 1 2 3`):
adjacent pairs p95 0.06-0.12 m, max 0.14 m; 2 hops p95 <= 0.41 m; 3 hops p95 0.74 m, max 0.78 m.
Why that size: the recorded IVS is the straight-line distance of the same GNSS fixes minus a per-pair constant, so
what remains is (a) the lateral offset between the two vehicles' lines (0.5-1 m -> y^2/2s ~ 0.03 m on the chord,
plus a radius ratio of ~0.5 % of the gap on the arc), (b) the arc-vs-chord geometry (s^3/24R^2 = 0.01 m at 19 m, but
summed chords vs one arc differ by ~0.3 m at 56 m) and (c) cm-level GNSS noise. The bounds below leave about 2x
margin for platform differences and are far below the +-1 m uncertainty of not knowing the vehicle length
(the 'nominal' errors reach 1.35 m / 3.0 m here).
"""
import os

import pytest

from ccc_ros.road.validate import main, validate_file

EXCERPT = os.path.join(os.path.dirname(__file__), "data", "openacc", "short4_v1-4_45s.csv")
BOUND = {1: (0.25, 0.30), 2: (0.8, 1.0), 3: (1.5, 1.6)}     # hops -> (p95, max) [m]


@pytest.fixture(scope="module")
def results():
    return validate_file(EXCERPT, hops=(1, 2, 3))


def test_all_pairs_validated(results):
    assert sorted((r.ego, r.sender) for r in results) == [(2, 1), (3, 1), (3, 2), (4, 1), (4, 2), (4, 3)]
    assert all(r.n == 449 for r in results)   # every row with both fixes (the first row has no IVS history)


def test_gap_error_below_measured_bounds(results):
    for r in results:
        p95, mx = BOUND[r.ego - r.sender]
        assert r.err_pair["p95"] < p95 and r.err_pair["max"] < mx, r
        assert abs(r.err_pair["mean"]) < p95 / 2
        assert r.methods.get("sender-trail", 0) > 0.75 * r.n


def test_along_road_beats_chord_on_the_curve(results):
    # the gap along the curved road exceeds the straight line; for 3 hops (56 m) by ~0.6 m
    r = next(r for r in results if r.ego - r.sender == 3)
    assert 0.3 < r.excess_over_chord < 1.0


def test_nominal_length_dominates_the_error(results):
    assert max(r.err_nominal["p95"] for r in results) > 3 * max(r.err_pair["p95"] for r in results
                                                                if r.ego - r.sender == 1)


def test_cli_prints_table(capsys):
    assert main([EXCERPT, "--hops", "1", "--max-rows", "120"]) == 0
    out = capsys.readouterr().out
    assert "short4_v1-4_45s.csv" in out and "summary: pairs=3" in out
