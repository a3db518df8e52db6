"""Importers (records -> messages -> bag, no rclpy): SPMD fixtures, the OpenACC excerpt, a road experiment; their
bags read back by rosbags and by the mcap reader + rclpy deserialisation; failures leave no bag."""
from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
import yaml

from ccc_ros.bag.importers import (TOPIC_BSM, TOPIC_RADAR, TOPIC_STATE, BagImportError, import_openacc,
                                   import_road_experiment, import_spmd, time_ns)
from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.io.openacc import openacc_case
from ccc_ros.io.spmd import COLUMNS, GENTIME_EPOCH_UNIX

DATA = Path(__file__).resolve().parent / "data"
SPMD = DATA / "spmd"
HDR, NOHDR, BAD, CRLF = (SPMD / n for n in ("bsm_header.csv", "bsm_noheader.csv", "bsm_malformed.csv",
                                             "bsm_reordered_crlf.csv"))
OPENACC = DATA / "openacc" / "short4_v1-4_45s.csv"
ROAD = Path(__file__).resolve().parents[2].parent / "shared" / "data" / "ccc-road-experiments"
T0_NS = (GENTIME_EPOCH_UNIX + 277387259) * 10**9 + 500_000_000   # first row of bsm_header.csv


def _bsms(bag):
    return [(ns, m) for _, ns, m in read_messages(bag, [TOPIC_BSM])]


def test_spmd_header_and_no_header_files_import_to_the_expected_counts_and_times(tmp_path):
    res = import_spmd([HDR, NOHDR], tmp_path / "bag")
    assert res.counts == {TOPIC_BSM: 30} and res.rows == 30
    msgs = _bsms(tmp_path / "bag")
    assert len(msgs) == 30
    ns0, m0 = msgs[0]
    # Gentime (us since 2004-01-01 UTC) -> message time = log time, exact to the nanosecond
    assert ns0 == T0_NS
    assert (m0.header.stamp.sec, m0.header.stamp.nanosec) == (T0_NS // 10**9, T0_NS % 10**9)
    assert (m0.generation_time.sec, m0.generation_time.nanosec) == (m0.header.stamp.sec, m0.header.stamp.nanosec)
    assert (m0.temporary_id, m0.msg_count, m0.sec_mark) == (101, 17, 59500)
    assert (m0.latitude, m0.longitude, m0.elevation, m0.speed, m0.heading) == (42.28, -83.74, 250.5, 12.5, 90.25)
    assert m0.header.frame_id == "rx30" and len(m0.certificate) == 0 and len(m0.signature) == 0
    assert math.isnan(m0.road_position)            # no ego trail in these fixtures
    times = [ns for ns, _ in msgs]
    assert times == sorted(times)
    # the no-header file (receiver 31) starts 200 s later
    first31 = next(ns for ns, m in msgs if m.header.frame_id == "rx31")
    assert first31 == T0_NS + 200 * 10**9
    assert {m.temporary_id for _, m in msgs} == {101, 202}
    # last of the header file: trip 501, 100.32 s after the first row
    assert max(ns for ns, m in msgs if m.header.frame_id == "rx30") == T0_NS + 100_320_000_000


def test_spmd_trip_filter(tmp_path):
    res = import_spmd([HDR, NOHDR], tmp_path / "bag", file_id=[501])
    assert res.counts == {TOPIC_BSM: 8} and res.filtered == 22
    res = import_spmd([HDR, NOHDR], tmp_path / "bag2", rx_device=31)
    assert res.counts == {TOPIC_BSM: 10} and res.filtered == 20
    assert {m.header.frame_id for _, m in _bsms(tmp_path / "bag2")} == {"rx31"}


def test_spmd_reordered_columns_crlf(tmp_path):
    res = import_spmd([CRLF], tmp_path / "bag")
    assert res.counts == {TOPIC_BSM: 3}
    assert {m.temporary_id for _, m in _bsms(tmp_path / "bag")} == {303}


def test_spmd_malformed_row_is_named_by_line_and_no_bag_is_left(tmp_path):
    out = tmp_path / "bag"
    with pytest.raises(BagImportError) as err:
        import_spmd([BAD], out)
    assert "bsm_malformed.csv" in str(err.value) and "line 4" in str(err.value) and "Latitude" in str(err.value)
    assert not out.exists()
    res = import_spmd([BAD], out, skip_bad=True)
    assert res.counts == {TOPIC_BSM: 6} and res.skipped == {"bad_value": 1, "field_count": 1}
    assert "line 4" in res.errors[0] and "line 7" in res.errors[1]


def test_out_of_range_values_and_failures_while_writing_leave_no_bag(tmp_path, monkeypatch):
    """A value that does not fit its field (TxDevice > uint32) is refused before writing; a failure after
    messages were written (simulated in the serialiser) removes the partly written bag folder."""
    rows = ["RxDevice,FileId,TxDevice,Gentime,TxRandom,MsgCount,DSecond,Latitude,Longitude,Elevation,Speed,Heading,"
            "Ax,Ay,Az,Yawrate,PathCount,RadiusOfCurve,Confidence"]
    for k in range(5):
        rows.append(f"30,1,{101 if k < 4 else 2**33},{277387259500000 + k * 100000},1,{k},{59500 + k * 100},"
                    "42.28,-83.74,250,12,90,0,0,9.81,0,5,3276.7,95")
    p = tmp_path / "big_id.csv"
    p.write_text("\n".join(rows) + "\n")
    with pytest.raises(BagImportError, match="4294967295"):
        import_spmd([p], tmp_path / "bag")
    assert not (tmp_path / "bag").exists()
    # and a failure inside the writer itself (after messages were written)
    import ccc_ros.bag.importers as imp
    real = imp.encode_bsm
    calls = {"n": 0}

    def flaky(rec, frame_id):
        calls["n"] += 1
        if calls["n"] == 10:
            raise ValueError("simulated failure")
        return real(rec, frame_id)
    monkeypatch.setattr(imp, "encode_bsm", flaky)
    with pytest.raises(BagImportError, match="simulated failure"):
        import_spmd([HDR], tmp_path / "bag3")
    assert not (tmp_path / "bag3").exists()


def test_output_folder_must_be_new_or_empty(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "notes.txt").write_text("keep me")
    with pytest.raises(BagImportError, match="not an empty folder"):
        import_spmd([HDR], out)
    assert (out / "notes.txt").read_text() == "keep me"


def _spmd_with_ego(path: Path) -> None:
    """A receiver (RxDevice 7) logging its own BSMs (TxDevice 7) and a car 30 m ahead on a straight road north."""
    from ccc_ros.road.coordinate import LocalFrame
    fr = LocalFrame(42.28, -83.74)
    lines = [",".join(COLUMNS)]
    for k in range(100):
        t_us = 277387259500000 + k * 100000
        for tx, ahead in ((7, 0.0), (55, 30.0)):
            lat, lon, _ = fr.to_geodetic(0.0, 10.0 * k * 0.1 + ahead, 0.0)
            lines.append(f"7,900,{tx},{t_us + (20000 if tx == 55 else 0)},1,{k % 128},{(59500 + k * 100) % 60000},"
                         f"{float(lat):.9f},{float(lon):.9f},250,10.0,0.0,0,0,9.81,0,5,3276.7,95")
    path.write_text("\n".join(lines) + "\n")


def test_spmd_road_position_from_the_receivers_own_trail(tmp_path):
    csv = tmp_path / "ego.csv"
    _spmd_with_ego(csv)
    res = import_spmd([csv], tmp_path / "bag")
    assert res.road_position["ego_per_trip"] == {"7/900": 7}
    msgs = _bsms(tmp_path / "bag")
    ego = [(ns, m) for ns, m in msgs if m.temporary_id == 7]
    other = [(ns, m) for ns, m in msgs if m.temporary_id == 55]
    assert ego[0][1].road_position == pytest.approx(0.0, abs=1e-6)        # ego odometer: 0 at its first fix
    assert ego[-1][1].road_position == pytest.approx(99.0, abs=1.01)       # 9.9 s at 10 m/s, 1 m vertex spacing
    late = [m for ns, m in other[20:]]
    ego_at = {ns: m.road_position for ns, m in ego}
    gaps = [m.road_position - ego_at[ns - 20_000_000] for (ns, m) in other[20:]]
    assert np.allclose(gaps, 30.0 + 0.2, atol=1.1), gaps[:5]   # 30 m ahead, 20 ms later at 10 m/s
    assert all(math.isfinite(m.road_position) for m in late)


def test_openacc_excerpt_import(tmp_path):
    out = tmp_path / "bag"
    res = import_openacc(OPENACC, out, ego=4)
    assert res.counts == {TOPIC_STATE: 450, TOPIC_RADAR: 450, TOPIC_BSM: 3 * 450}
    case = openacc_case(OPENACC, ego=4)
    by = {TOPIC_STATE: [], TOPIC_RADAR: [], TOPIC_BSM: []}
    for topic, ns, m in read_messages(out):
        by[topic].append((ns, m))
    # message time = log time = the record's time (Date 08.10.2019 00:00 UTC + Time)
    assert by[TOPIC_STATE][0][0] == time_ns(case.ego[0].t) == 1570492800_100_000_000
    for (ns, m), r in zip(by[TOPIC_STATE], case.ego):
        assert ns == time_ns(r.t) and stamp_s(m.header.stamp) == pytest.approx(r.t, abs=1e-6)
        assert m.speed == r.speed and m.acceleration == r.accel and m.position == r.road_position
        assert math.isnan(m.grade) and m.gear == 0
    for (ns, m), r in zip(by[TOPIC_RADAR], case.radar):
        assert m.valid == r.valid and (not r.valid or (m.range == r.range and m.range_rate == r.range_rate))
    assert all(m.valid for _, m in by[TOPIC_RADAR])
    bsm = sorted(case.bsm, key=lambda r: (time_ns(r.t_gen), r.temporary_id))
    assert [(ns, m.temporary_id) for ns, m in by[TOPIC_BSM]] == [(time_ns(r.t_gen), r.temporary_id) for r in bsm]
    for (ns, m), r in zip(by[TOPIC_BSM], bsm):
        assert (m.latitude, m.longitude, m.speed) == (r.latitude, r.longitude, r.speed)
        assert (m.road_position == r.road_position) or (math.isnan(m.road_position) and math.isnan(r.road_position))
    # road_position: vehicle 3's BSM gap ahead of the ego ~ radar range (IVS3) + the antenna-to-antenna length
    ego_pos = {ns: m.position for ns, m in by[TOPIC_STATE]}
    radar = {ns: m.range for ns, m in by[TOPIC_RADAR]}
    d = [m.road_position - ego_pos[ns] - radar[ns] for ns, m in by[TOPIC_BSM]
         if m.temporary_id == 3 and math.isfinite(m.road_position)]
    assert len(d) > 400 and 2.5 < np.median(d) < 6.0 and np.std(d) < 0.3
    meta = yaml.safe_load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in meta["topics_with_message_count"]}
    # version 9: a sequence of profiles, the topic contract's (rosbag2 jazzy refuses a YAML string here)
    assert [(q["reliability"], q["history"], q["depth"]) for q in qos[TOPIC_BSM]] == [("best_effort", "keep_last", 200)]
    assert [(q["reliability"], q["history"], q["depth"]) for q in qos[TOPIC_STATE]] == [("reliable", "keep_last", 1000)]


def test_openacc_broadcaster_selection_and_errors(tmp_path):
    res = import_openacc(OPENACC, tmp_path / "b1", ego=3, broadcasters=[1])
    assert res.counts[TOPIC_BSM] == 450 and res.counts[TOPIC_STATE] == 450
    with pytest.raises(BagImportError, match="vehicle 7 has no columns"):
        import_openacc(OPENACC, tmp_path / "b2", ego=4, broadcasters=[7])
    assert not (tmp_path / "b2").exists()
    bad = tmp_path / "bad.csv"
    lines = OPENACC.read_text().splitlines()
    parts = lines[20].split(",")
    parts[3] = "12,5x"
    lines[20] = ",".join(parts)
    bad.write_text("\n".join(lines) + "\n")
    with pytest.raises(BagImportError) as err:
        import_openacc(bad, tmp_path / "b3", ego=4)
    assert "bad.csv" in str(err.value) and "line 21" in str(err.value)
    assert not (tmp_path / "b3").exists()


def test_both_readers_agree_on_an_imported_bag(tmp_path):
    """rosbags and the mcap reader + rclpy deserialize_message read the same messages."""
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    from ccc_ros.nodes.recorder_node import message_class
    out = tmp_path / "bag"
    import_openacc(OPENACC, out, ego=2)
    ours = [(t, ns, m) for t, ns, m in read_messages(out)]
    theirs = []
    with open(next(out.glob("*.mcap")), "rb") as fh:
        for schema, channel, message in make_reader(fh).iter_messages(log_time_order=True):
            m = deserialize_message(message.data, message_class(schema.name))
            theirs.append((channel.topic, message.log_time, m))
    assert [(t, ns) for t, ns, _ in ours] == [(t, ns) for t, ns, _ in theirs]
    for (_, _, a), (_, _, b) in zip(ours, theirs):
        if hasattr(b, "temporary_id"):
            assert (a.temporary_id, a.speed, a.latitude, a.msg_count) == (b.temporary_id, b.speed, b.latitude,
                                                                         b.msg_count)
        elif hasattr(b, "range"):
            assert a.valid == b.valid
        else:
            assert (a.speed, a.acceleration) == (b.speed, b.acceleration)


@pytest.mark.skipif(not (ROAD / "4vehicles_1.mat").exists(), reason="shared road-experiment data not present")
def test_road_experiment_import(tmp_path):
    from ccc_ros.io.road_experiment import road_experiment_case
    res = import_road_experiment(ROAD / "4vehicles_1.mat", tmp_path / "bag", ego=4)
    case = road_experiment_case(ROAD / "4vehicles_1.mat", ego=4)
    assert res.counts == {TOPIC_STATE: len(case.ego), TOPIC_RADAR: len(case.radar), TOPIC_BSM: len(case.bsm)}
    ids = {m.temporary_id for _, m in _bsms(tmp_path / "bag")}
    assert ids == {1, 2, 3}
    rp = [m.road_position for _, m in _bsms(tmp_path / "bag")]
    assert np.mean(np.isfinite(rp)) > 0.99


def test_road_experiment_bad_file(tmp_path):
    bad = tmp_path / "x.mat"
    bad.write_bytes(b"not a mat file at all" * 10)
    with pytest.raises(BagImportError, match="x.mat"):
        import_road_experiment(bad, tmp_path / "bag", ego=2)
    assert not (tmp_path / "bag").exists()
    assert not os.path.exists(tmp_path / "bag")


def test_fast_bsm_packer_gives_rosbags_bytes():
    """bsm_cdr (used for every imported BSM) is byte-identical to building the message and serialising it."""
    import random

    from ccc_ros.bag.importers import BSM_TYPE, bsm_cdr, bsm_message
    from ccc_ros.bag.types import typestore
    from ccc_ros.io.records import BsmRecord
    from ccc_ros.io.spmd import read_spmd
    store = typestore()
    recs, _ = read_spmd([HDR, NOHDR, CRLF])
    rng = random.Random(3)
    for k in range(200):
        recs.append(BsmRecord(rng.uniform(0, 2e9), rng.randrange(2**32), rng.randrange(128), rng.randrange(65536),
                              rng.choice([math.nan, rng.uniform(-90, 90)]), rng.uniform(-180, 180),
                              rng.choice([math.nan, 250.0]), rng.uniform(0, 40), rng.choice([math.nan, 725.0, -5.0]),
                              rng.uniform(-5, 5), rng.uniform(-30, 30), 4.8, 1.9, rng.randrange(256),
                              rng.choice([math.nan, rng.uniform(-1e4, 1e4)])))
    for k, r in enumerate(recs):
        fid = "x" * (k % 11)
        assert bsm_cdr(r, fid) == bytes(store.serialize_cdr(bsm_message(r, fid), BSM_TYPE)), (k, r)
