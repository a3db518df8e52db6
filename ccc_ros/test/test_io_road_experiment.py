"""Road-experiment .mat importer: synthetic files with known answers, plus the shared real files when present."""
import math
import os

import numpy as np
import pytest
import scipy.io as sio

from road_mat import cells, platoon_mat

from ccc_ros.io import DataError
from ccc_ros.io.road_experiment import (ARC_FROM_HEADWAY, ARC_INTEGRATED, ARC_MISSING, ARC_RECORDED,
                                        read_road_experiment, road_experiment_case)

SHARED = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..", "..", "shared", "data",
                                       "ccc-road-experiments"))


def test_synthetic_counts_numbering_and_radar(tmp_path):
    p, t = platoon_mat(tmp_path, lose={(1, 10), (1, 11), (2, 50)})
    f = read_road_experiment(p)
    assert f.present == [1, 2, 3] and f.kind == "platoon"
    c = road_experiment_case(f, ego=3)
    assert c.meta["broadcasters"] == [1, 2]
    assert len(c.ego) == len(t) - 1                    # the lost sample of the ego is not invented
    by = c.bsm_by_sender()
    assert len(by[1]) == len(t) and len(by[2]) == len(t) - 2
    assert [r.msg_count for r in by[2][8:11]] == [8, 9, 12]   # packet loss shows as a msg_count skip
    assert by[2][0].road_position == -20.0 and by[1][0].temporary_id == 1 and by[2][0].length == 5.0
    assert all(math.isnan(r.latitude) for r in c.bsm)   # no GNSS in these files
    # radar from hdwy where both exist; invalid where the vehicle ahead has no sample
    inval = [r for r in c.radar if not r.valid]
    assert len(inval) == 2 and {round(r.t, 1) for r in inval} == {1.0, 1.1}
    ok = [r for r in c.radar if r.valid]
    assert all(r.range == 15.0 and r.range_rate == 0.0 for r in ok)
    assert c.ego[0].road_position == -40.0 and c.ego[0].speed == 10.0


def test_nan_arc_rebuilt_from_headway_then_speed(tmp_path):
    # vehicle 2 (index 1): NaN at sample 30 -> from headway (vehicle 1 has it), vehicle 3 (index 2): NaN at
    # sample 60 where vehicle 2 lost its packet -> integrated from its own speed; vehicle 3 at 0 -> headway
    p, t = platoon_mat(tmp_path, lose={(1, 60)}, nan_arc={(1, 30), (2, 60), (2, 0)})
    f = read_road_experiment(p)
    v2, v3 = f.vehicles[2], f.vehicles[3]
    i = int(np.flatnonzero(np.isclose(v2.time, 3.0))[0])
    assert v2.arc_source[i] == ARC_FROM_HEADWAY and v2.arc[i] == pytest.approx(30.0 - 20.0)
    j = int(np.flatnonzero(np.isclose(v3.time, 6.0))[0])
    assert v3.arc_source[j] == ARC_INTEGRATED and v3.arc[j] == pytest.approx(60.0 - 40.0)
    assert v3.arc_source[0] == ARC_FROM_HEADWAY and v3.arc[0] == pytest.approx(-40.0)
    assert (v3.arc_source == ARC_RECORDED).sum() == len(v3.time) - 2
    c = road_experiment_case(f, ego=3)
    assert c.meta["arc_sources"][3] == {"recorded": len(v3.time) - 2, "from_headway": 1, "integrated_speed": 1,
                                        "missing": 0}


def test_unrecoverable_arc_stays_missing(tmp_path):
    p, t = platoon_mat(tmp_path, lose={(1, k) for k in range(40, 70)}, nan_arc={(2, 55)})
    f = read_road_experiment(p, max_integrate_gap=0.05)
    v3 = f.vehicles[3]
    j = int(np.flatnonzero(np.isclose(v3.time, 5.5))[0])
    assert v3.arc_source[j] == ARC_MISSING and math.isnan(v3.arc[j])


def test_synthetic_straight_road_positions(tmp_path):
    """With synthetic_road='straight' the BSM positions reproduce the recorded gaps through the GNSS module."""
    p, _ = platoon_mat(tmp_path)
    c = road_experiment_case(p, ego=1, broadcasters=[2, 3], synthetic_road="straight")
    by = c.bsm_by_sender()
    assert by[2][0].heading == 90.0 and not math.isnan(by[2][0].latitude)
    from ccc_ros.road import AlongRoadTracker
    tr = AlongRoadTracker()
    for a, b in zip(by[3], by[2]):          # vehicle 3 as the observer of vehicle 2
        tr.update_ego(a.t_gen, a.latitude, a.longitude, a.speed)
        tr.update_sender(2, b.t_gen, b.latitude, b.longitude, b.speed)
    assert tr.gap(2) == pytest.approx(20.0, abs=0.01)
    with pytest.raises(ValueError):
        road_experiment_case(p, ego=2, synthetic_road="circle")


def test_errors(tmp_path):
    bad = tmp_path / "x.mat"
    bad.write_text("not a mat file")
    with pytest.raises(DataError, match="not a readable MATLAB"):
        read_road_experiment(bad)
    with pytest.raises(DataError, match="cannot open"):
        read_road_experiment(tmp_path / "none.mat")
    q = tmp_path / "y.mat"
    sio.savemat(q, {"time": cells([[0, 1]]), "vel": cells([[1, 1]])})
    with pytest.raises(DataError, match=r"missing variable\(s\) arc, acc, tCom, hdwy"):
        read_road_experiment(q)
    p, _ = platoon_mat(tmp_path)
    with pytest.raises(DataError, match="no vehicle 7"):
        road_experiment_case(p, ego=7)
    with pytest.raises(DataError, match="cannot also be a broadcaster"):
        road_experiment_case(p, ego=2, broadcasters=[2])


@pytest.mark.skipif(not os.path.isdir(SHARED), reason="shared road-experiment data not present")
def test_real_files():
    f = read_road_experiment(os.path.join(SHARED, "4vehicles_1.mat"))
    c = road_experiment_case(f, ego=4)
    assert len(c.ego) == 557 and c.meta["broadcasters"] == [1, 2, 3]
    assert c.meta["arc_sources"][4]["missing"] == 0 and not any(math.isnan(e.road_position) for e in c.ego)
    assert sum(r.valid for r in c.radar) == 531     # = len(tCom{4})
    # radar range + 5 m = the arc difference wherever both arcs are recorded
    v3, v4 = f.vehicles[3], f.vehicles[4]
    ok = [r for r in c.radar if r.valid]
    r = ok[100]
    a3 = v3.arc[np.flatnonzero(np.isclose(v3.time, r.t))[0]]
    a4 = v4.arc[np.flatnonzero(np.isclose(v4.time, r.t))[0]]
    assert a3 - a4 == pytest.approx(r.range + 5.0, abs=1e-6)
    g = read_road_experiment(os.path.join(SHARED, "8vehicles_1.mat"))
    assert all((v.arc_source == ARC_MISSING).sum() == 0 for v in g.vehicles.values())
    tr = read_road_experiment(os.path.join(SHARED, "truck_1.mat"))
    ct = road_experiment_case(tr, ego=2)
    assert tr.kind == "truck" and len(ct.ego) == 2146 and all(r.valid for r in ct.radar)
    assert ct.radar[50].range == pytest.approx(ct.bsm[50].road_position - ct.ego[50].road_position - 5.0)
