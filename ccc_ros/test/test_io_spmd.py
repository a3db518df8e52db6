"""UMTRI SPMD BSM CSV reader: fixtures with/without header, two transmitters, trip filter, malformed rows."""
import calendar
import os

import pytest

from ccc_ros.io import DataError
from ccc_ros.io.spmd import COLUMNS, GENTIME_EPOCH_UNIX, gentime_to_unix, read_spmd

D = os.path.join(os.path.dirname(__file__), "data", "spmd")
HDR = os.path.join(D, "bsm_header.csv")
NOHDR = os.path.join(D, "bsm_noheader.csv")
BAD = os.path.join(D, "bsm_malformed.csv")
REORD = os.path.join(D, "bsm_reordered_crlf.csv")
T0 = 1350302459.5  # 2012-10-15T12:00:59.5Z, first Gentime of bsm_header.csv


def test_epoch_constant():
    assert GENTIME_EPOCH_UNIX == calendar.timegm((2004, 1, 1, 0, 0, 0))


def test_header_file_counts_and_times():
    recs, st = read_spmd(HDR)
    assert len(recs) == 20 and st.rows_ok == 20 and st.rows_read == 20 and st.rows_bad == 0
    assert st.header[HDR] is True
    assert dict(st.per_tx) == {101: 10, 202: 10}
    assert recs[0].t_gen == pytest.approx(T0, abs=1e-6)
    assert st.t_first == pytest.approx(T0, abs=1e-6)
    assert st.t_last == pytest.approx(T0 + 100 + 0.3 + 0.02, abs=1e-6)
    assert all(a.t_gen <= b.t_gen for a, b in zip(recs, recs[1:]))
    r = recs[0]
    assert (r.temporary_id, r.msg_count, r.sec_mark, r.rx_device, r.file_id) == (101, 17, 59500, 30, 500)
    assert (r.latitude, r.longitude, r.elevation, r.speed, r.heading) == (42.28, -83.74, 250.5, 12.5, 90.25)
    assert r.accel_vert == 9.81 and r.radius_of_curve == 3276.7 and r.tx_random == 9101 and r.brake_status == 0x10
    # the trip crosses a minute boundary: DSecond wraps, and Gentime -> sec mark agrees (POSIX UTC, no leap seconds)
    assert st.dsecond_offset_s == 0
    assert {x.sec_mark for x in recs if x.file_id == 500} >= {59500, 0, 20}
    for x in recs:
        assert round((x.t_gen % 60) * 1000) % 60000 == x.sec_mark


def test_no_header_file():
    recs, st = read_spmd(NOHDR)
    assert len(recs) == 10 and st.header[NOHDR] is False
    assert {r.rx_device for r in recs} == {31} and {r.file_id for r in recs} == {600}
    assert recs[0].t_gen == pytest.approx(T0 + 200, abs=1e-6)


def test_two_files_and_trip_filter():
    recs, st = read_spmd([HDR, NOHDR])
    assert len(recs) == 30
    recs, st = read_spmd([HDR, NOHDR], file_id=501)
    assert len(recs) == 8 and st.rows_filtered == 22 and dict(st.per_tx) == {101: 4, 202: 4}
    assert {r.file_id for r in recs} == {501}
    recs, st = read_spmd([HDR, NOHDR], rx_device=31)
    assert len(recs) == 10 and st.rows_filtered == 20
    recs, _ = read_spmd([HDR, NOHDR], rx_device=[30, 31], file_id=[500, 600])
    assert len(recs) == 22
    recs, _ = read_spmd(HDR, rx_device=99)
    assert recs == []


def test_malformed_row_named_by_line_and_column():
    with pytest.raises(DataError) as ei:
        read_spmd(BAD)
    e = ei.value
    assert e.line == 4 and e.column == "Latitude" and e.path == BAD
    assert "line 4" in str(e) and "Latitude" in str(e) and "bsm_malformed.csv" in str(e)


def test_skip_bad_counts():
    recs, st = read_spmd(BAD, skip_bad=True)
    assert len(recs) == 6 and st.rows_bad == 2 and st.rows_read == 8
    assert "line 4" in st.errors[0] and "line 7" in st.errors[1] and "RadiusOfCurve" in st.errors[1]


def test_reordered_header_crlf_extra_column():
    recs, st = read_spmd(REORD)
    assert len(recs) == 3 and {r.temporary_id for r in recs} == {303}
    assert recs[0].latitude == 42.28 and recs[0].rx_device == 32


def test_filter_does_not_stop_on_other_trips_bad_rows():
    recs, st = read_spmd(BAD, file_id=999)
    assert recs == [] and st.rows_filtered == 8


def test_gentime_leap_second_choice():
    g = (1350302400 - GENTIME_EPOCH_UNIX) * 1_000_000
    assert gentime_to_unix(g) == 1350302400.0
    # an IEEE 1609.2-style count includes the 3 leap seconds of 2005, 2008 and 2012-06-30
    assert gentime_to_unix(g + 3_000_000, "tai") == pytest.approx(1350302400.0)
    assert gentime_to_unix(0, "tai") == GENTIME_EPOCH_UNIX
    with pytest.raises(ValueError):
        gentime_to_unix(0, "gps")


def _write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


ROW = "30,500,101,277387259500000,9101,17,59500,42.28,-83.74,250.5,12.5,90.25,0,0,9.81,0,5,3276.7,95"


@pytest.mark.parametrize("row,col,line", [
    (ROW.replace(",17,", ",128,"), "MsgCount", 2),             # out of range
    (ROW.replace(",-83.74,", ",-183.74,"), "Longitude", 2),
    (ROW.replace(",277387259500000,", ",2.7e14x,"), "Gentime", 2),
    (ROW.replace(",12.5,", ",,"), "Speed", 2),                 # required value missing
    (ROW.replace(",17,", ",17.5,"), "MsgCount", 2),            # not an integer
])
def test_bad_values(tmp_path, row, col, line):
    p = _write(tmp_path, "x.csv", ",".join(COLUMNS) + "\n" + ROW + "\n" + row + "\n")
    with pytest.raises(DataError) as ei:
        read_spmd(p)
    assert ei.value.line == line + 1 and ei.value.column == col


def test_optional_columns_may_be_blank_and_blank_lines(tmp_path):
    row = ROW.replace(",3276.7,95", ",,").replace(",277387259500000,", ",277387259600000,")
    p = _write(tmp_path, "x.csv", ROW + "\n\n" + row + "\n")
    recs, st = read_spmd(p)
    assert len(recs) == 2 and st.blank_lines == 1
    import math
    assert math.isnan(recs[1].radius_of_curve) and math.isnan(recs[1].confidence)


def test_field_count_without_header(tmp_path):
    p = _write(tmp_path, "x.csv", ROW + "\n" + ROW + ",1\n")
    with pytest.raises(DataError) as ei:
        read_spmd(p)
    assert ei.value.line == 2 and "expected 19 fields, found 20" in str(ei.value)


def test_bad_header_missing_file_binary_empty(tmp_path):
    p = _write(tmp_path, "h.csv", "RxDevice,FileId,TxDevice\n1,2,3\n")
    with pytest.raises(DataError, match="lacks column"):
        read_spmd(p)
    with pytest.raises(DataError, match="cannot open"):
        read_spmd(str(tmp_path / "nope.csv"))
    b = tmp_path / "b.csv"
    b.write_bytes(b"\xff\xfe\x00\x81\x00binary")
    with pytest.raises(DataError):
        read_spmd(str(b))
    recs, st = read_spmd(_write(tmp_path, "e.csv", ""))
    assert recs == [] and st.rows_read == 0


def test_dsecond_offset_reveals_a_leap_second_counting_gentime(tmp_path):
    # Gentime counted in elapsed SI seconds (3 leap seconds by 2012-10) while DSecond is the UTC ms-in-minute
    t = 1350302400.0 + 12.3
    g = int(round((t - GENTIME_EPOCH_UNIX + 3) * 1e6))
    row = f"30,500,101,{g},1,0,{int(round((t % 60) * 1000))},42.28,-83.74,250,12,90,0,0,9.8,0,5,3276.7,95"
    p = _write(tmp_path, "tai.csv", row + "\n")
    recs, st = read_spmd(p)
    assert st.dsecond_offset_s == 3 and recs[0].t_gen == pytest.approx(t + 3)
    recs, st = read_spmd(p, time_scale="tai")
    assert st.dsecond_offset_s == 0 and recs[0].t_gen == pytest.approx(t)
    with pytest.raises(ValueError):
        read_spmd(p, time_scale="gps")
