"""OpenACC reader and observer case: real excerpt, missing vehicles, NaN samples, broken inputs."""
import calendar
import csv
import math
import os

import numpy as np
import pytest

from ccc_ros.io import DataError
from ccc_ros.io.openacc import openacc_case, read_openacc, smooth_derivative

EXCERPT = os.path.join(os.path.dirname(__file__), "data", "openacc", "short4_v1-4_45s.csv")
T0 = calendar.timegm((2019, 10, 8, 0, 0, 0))


@pytest.fixture(scope="module")
def f():
    return read_openacc(EXCERPT)


def _rows():
    return list(csv.reader(open(EXCERPT, newline="")))


def _write(tmp_path, rows, name="x.csv"):
    p = tmp_path / name
    with open(p, "w", newline="") as fh:
        csv.writer(fh, lineterminator="\n").writerows(rows)
    return str(p)


def test_read_excerpt(f):
    assert f.present == [1, 2, 3, 4]
    assert f.date == (2019, 10, 8) and f.n_vehicles == 11 and f.acc == 1 and f.distance_setting == "S"
    assert f.vehicles[2].name == "MERCEDES_GLE450"
    assert len(f.time) == 450 and f.time[0] == pytest.approx(0.1) and np.allclose(np.diff(f.time), 0.1)
    assert f.vehicles[4].ivs is None and f.vehicles[3].ivs is not None
    assert f.pair_valid(3).all() and not f.pair_valid(4).any()


def test_case_counts_times_and_radar(f):
    c = openacc_case(f, ego=4, along_road=False)
    assert c.meta["broadcasters"] == [1, 2, 3]
    assert len(c.ego) == 450 and len(c.radar) == 450 and len(c.bsm) == 3 * 450
    assert c.ego[0].t == pytest.approx(T0 + 0.1)
    assert all(r.valid for r in c.radar)
    v3, v4 = f.vehicles[3], f.vehicles[4]
    assert c.radar[10].range == v3.ivs[10] and c.radar[10].range_rate == pytest.approx(v3.speed[10] - v4.speed[10])
    by = c.bsm_by_sender()
    assert sorted(by) == [1, 2, 3]
    b1 = by[1]
    assert [r.msg_count for r in b1[:130]] == [i % 128 for i in range(130)]
    assert b1[5].latitude == f.vehicles[1].lat[5] and b1[5].speed == f.vehicles[1].speed[5]
    assert b1[5].sec_mark == round(((T0 + f.time[5]) % 60) * 1000)
    assert b1[5].length == 4.8 and b1[5].temporary_id == 1
    assert all(a.t_gen <= b.t_gen for a, b in zip(c.bsm, c.bsm[1:]))


def test_heading_yaw_and_accel_are_physical(f):
    c = openacc_case(f, ego=2, broadcasters=[1], along_road=False)
    b = c.bsm
    v = f.vehicles[1]
    # heading agrees with the direction of the file's own E/N track (its plane is ~north-aligned at this size)
    k = 200
    de, dn = v.E[k + 1] - v.E[k - 1], v.N[k + 1] - v.N[k - 1]
    ref = math.degrees(math.atan2(de, dn)) % 360
    assert abs((b[k].heading - ref + 180) % 360 - 180) < 1.0
    # on the ~143 m radius circle the yaw rate is about v / R
    yr = np.array([r.yaw_rate for r in b[50:400]])
    sp = np.array([r.speed for r in b[50:400]])
    assert np.median(np.abs(yr)) == pytest.approx(np.degrees(np.median(sp) / 143.4), rel=0.1)
    # accel is the smoothed derivative: close to a plain central difference on average, less noisy
    acc = np.array([r.accel for r in c.ego])
    raw = np.gradient(f.vehicles[2].speed, f.time)
    assert abs(np.mean(acc) - np.mean(raw)) < 0.01 and np.std(np.diff(acc)) < np.std(np.diff(raw))


def test_smooth_derivative_runs_and_nan():
    t = np.arange(30) * 0.1
    x = 2.0 * t
    x[15] = np.nan
    d = smooth_derivative(t, x)
    assert np.isnan(d[15]) and np.allclose(d[:15], 2.0) and np.allclose(d[16:], 2.0)
    x = np.array([1.0, np.nan, 3.0, 4.0])
    d = smooth_derivative(np.arange(4.0), x)
    assert np.isnan(d[0]) and np.isnan(d[1]) and np.allclose(d[2:], 1.0)


def test_leader_ego_has_no_radar(f):
    c = openacc_case(f, ego=1, broadcasters=[2], along_road=False)
    assert not any(r.valid for r in c.radar) and c.meta["radar_source"] is None


def test_missing_vehicle(tmp_path):
    rows = _rows()
    hdr = rows[5]
    drop = {i for i, h in enumerate(hdr) if h.endswith("3") and not h.startswith("Time") or h in ("IVS2", "IVS3")}
    rows = rows[:5] + [[x for i, x in enumerate(r) if i not in drop] for r in rows[5:]]
    p = _write(tmp_path, rows)
    g = read_openacc(p)
    assert g.present == [1, 2, 4]
    c = openacc_case(g, ego=4, along_road=False)
    assert c.meta["broadcasters"] == [1, 2]
    assert len(c.radar) == 450 and not any(r.valid for r in c.radar)  # K-1 = 3 has no columns
    with pytest.raises(DataError, match=r"vehicle 3 has no columns .*present: 1-2,4"):
        openacc_case(g, ego=4, broadcasters=[3])
    with pytest.raises(DataError, match="vehicle 9"):
        openacc_case(g, ego=9)


def test_nan_samples_stay_missing(tmp_path):
    rows = _rows()
    hdr = rows[5]
    ilat2, isp4, iivs3 = hdr.index("Lat2"), hdr.index("Speed4"), hdr.index("IVS3")
    for k in range(100, 105):          # data rows 100..104 (file lines 107..111)
        rows[6 + k][ilat2] = ""
    rows[6 + 200][isp4] = "NaN"
    rows[6 + 300][iivs3] = ""
    g = read_openacc(_write(tmp_path, rows))
    c = openacc_case(g, ego=4, along_road=False)
    b2 = c.bsm_by_sender()[2]
    assert len(b2) == 445
    mc = [r.msg_count for r in b2]
    assert mc[99] == 99 and mc[100] == 105           # lost samples show as a msg_count skip, no invented BSM
    ts = [r.t_gen - T0 for r in b2]
    assert not any(abs(t - g.time[k]) < 1e-6 for t in ts for k in range(100, 105))
    assert len(c.ego) == 449 and not any(abs(e.t - T0 - g.time[200]) < 1e-6 for e in c.ego)
    bad = [r for r in c.radar if not r.valid]
    assert len(bad) == 1 and abs(bad[0].t - T0 - g.time[300]) < 1e-6 and math.isnan(bad[0].range)


def _mutate(tmp_path, fn):
    rows = _rows()[:40]
    fn(rows)
    return _write(tmp_path, rows)


@pytest.mark.parametrize("fn,line,col,msg", [
    (lambda r: r.pop(2), 3, "1", "Number_of_vehicles"),
    (lambda r: r[0].__setitem__(1, "x"), 1, "2", "Date"),
    (lambda r: r[5].__setitem__(0, "T"), 6, "1", "Time"),
    (lambda r: r[5].__setitem__(3, "Foo1"), 6, "4", "unknown column"),
    (lambda r: r[10].__setitem__(2, "1.2.3"), 11, "E1", "bad value"),
    (lambda r: r[12].pop(), 13, "IVS3", "fields"),
    (lambda r: r[20].__setitem__(0, "0.1"), 21, "Time", "does not increase"),
])
def test_broken_inputs(tmp_path, fn, line, col, msg):
    p = _mutate(tmp_path, fn)
    with pytest.raises(DataError) as ei:
        read_openacc(p)
    assert ei.value.line == line and ei.value.column == col and msg in str(ei.value)
    assert os.path.basename(p) in str(ei.value)


def test_empty_missing_and_headeronly(tmp_path):
    with pytest.raises(DataError, match="cannot open"):
        read_openacc(tmp_path / "none.csv")
    with pytest.raises(DataError, match="Date"):
        read_openacc(_write(tmp_path, []))
    with pytest.raises(DataError, match="no data rows"):
        read_openacc(_write(tmp_path, _rows()[:6]))


def test_along_road_positions(f):
    c = openacc_case(f, ego=4)
    ego_pos = {round(e.t, 1): e.road_position for e in c.ego}
    b3 = c.bsm_by_sender()[3]
    gaps = np.array([r.road_position - ego_pos[round(r.t_gen, 1)] for r in b3])
    from ccc_ros.road.validate import pair_lengths
    truth = f.vehicles[3].ivs + pair_lengths(f)[3]
    err = gaps[30:] - truth[30:]
    assert np.max(np.abs(err)) < 0.3
    assert c.ego[-1].road_position == pytest.approx(np.sum(f.vehicles[4].speed[1:]) * 0.1, rel=0.01)


def test_ego_records_carry_the_gnss_fix_for_the_road_tracker(f):
    c = openacc_case(f, ego=3, broadcasters=[2], along_road=False)
    e = c.ego[100]
    assert e.latitude == f.vehicles[3].lat[100] and e.longitude == f.vehicles[3].lon[100]
    assert 0.0 <= e.heading < 360.0
    from ccc_ros.road import AlongRoadTracker
    tr = AlongRoadTracker()
    for a, b in zip(c.ego, c.bsm):
        tr.update_ego(a.t, a.latitude, a.longitude, a.speed)
        tr.update_sender(b.temporary_id, b.t_gen, b.latitude, b.longitude, b.speed)
    from ccc_ros.road.validate import pair_lengths
    assert tr.gap(2) == pytest.approx(f.vehicles[2].ivs[-1] + pair_lengths(f)[2], abs=0.25)
