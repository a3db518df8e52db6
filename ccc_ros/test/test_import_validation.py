"""Importers refuse physically impossible samples (ccc_ros.io.validation): an error naming file, line (or variable
and sample), column and value, and no bag - or with skip_bad the sample is dropped and counted by reason, and
nothing impossible reaches the bag. The BSM gate judges with the same limits."""
from __future__ import annotations

import contextlib
import io
import json
import math
import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import scipy.io as sio

from road_mat import platoon_mat

from ccc_ros.bag.importers import (TOPIC_BSM, TOPIC_STATE, BagImportError, import_openacc, import_road_experiment,
                                   import_spmd)
from ccc_ros.bag.reader import read_messages
from ccc_ros.io.spmd import COLUMNS
from ccc_ros.io.records import DataError
from ccc_ros.io.validation import DERIVED_JUMP, LIMITS, Rejections, reject_jumps, value_problems
from ccc_ros.security.validation import BsmFields, BsmValidator, ValidationLimits

OPENACC = Path(__file__).resolve().parent / "data" / "openacc" / "short4_v1-4_45s.csv"
PART4 = Path("/work/shared/data/openacc/short_setting_dynamic_part4.csv")


def _messages(bag, topic):
    return [m for _, _, m in read_messages(bag, [topic])]


def _cli(*args) -> tuple[int, str, str]:
    """``ccc ARGS`` in this process: exit code, stdout, stderr."""
    from ccc_ros.cli.main import main
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(list(args))
        except SystemExit as exc:
            code = exc.code
    return code, out.getvalue(), err.getvalue()


# ---- OpenACC ---------------------------------------------------------------------------------------------------
def _openacc_with(tmp_path, column: str, row: int, value: str, rows: int = 60) -> Path:
    """The first ``rows`` data rows of the OpenACC excerpt with ``column`` of data row ``row`` set to ``value``
    (file line = row + 7)."""
    lines = OPENACC.read_text().splitlines()[:6 + rows]
    j = lines[5].split(",").index(column)
    cells = lines[6 + row].split(",")
    cells[j] = value
    lines[6 + row] = ",".join(cells)
    p = tmp_path / "acc.csv"
    p.write_text("\n".join(lines) + "\n")
    return p


def test_openacc_speed_1e300_is_an_error_naming_line_column_and_value(tmp_path):
    p = _openacc_with(tmp_path, "Speed2", 20, "1e300")
    out = tmp_path / "bag"
    with pytest.raises(BagImportError) as err:
        import_openacc(p, out, ego=4)
    text = str(err.value)
    assert "acc.csv, line 27, column Speed2" in text and "1e+300" in text and "0..70 m/s" in text
    assert not out.exists()
    code, _, stderr = _cli("bag", "import-openacc", str(p), "--ego", "4", "--out", str(out))
    assert code == 2 and "line 27, column Speed2" in stderr and not out.exists()


def test_openacc_skip_bad_drops_that_sample_and_counts_it(tmp_path):
    p = _openacc_with(tmp_path, "Speed2", 20, "1e300")
    out = tmp_path / "bag"
    code, stdout, stderr = _cli("bag", "import-openacc", str(p), "--ego", "4", "--out", str(out), "--skip-bad")
    summary = json.loads(stdout)
    assert code == 0 and summary["skipped"] == {"speed_range": 1}
    assert "skipped 1 sample(s) (speed_range 1)" in stderr and "line 27, column Speed2" in stderr
    bsm = _messages(out, TOPIC_BSM)
    assert summary["messages"][TOPIC_BSM] == len(bsm) == 3 * 60 - 1       # vehicle 2's row 20 only
    assert sum(m.temporary_id == 2 for m in bsm) == 59
    assert max(m.speed for m in bsm) < 10.0 and max(abs(m.accel_long) for m in bsm) < 5.0
    # the lost row shows as a msg_count skip of 2, like a lost packet
    counts = [m.msg_count for m in bsm if m.temporary_id == 2]
    assert counts[19:21] == [19, 21]


def test_openacc_repeated_time_row_is_a_duplicate(tmp_path):
    lines = OPENACC.read_text().splitlines()[:66]
    lines.insert(16, lines[15].replace(lines[15].split(",")[1], "7.0", 1))   # same Time, other data
    p = tmp_path / "dup.csv"
    p.write_text("\n".join(lines) + "\n")
    with pytest.raises(BagImportError, match=r"dup.csv, line 17, column Time: Time 1.0 does not increase"):
        import_openacc(p, tmp_path / "bag", ego=2)
    res = import_openacc(p, tmp_path / "bag", ego=2, skip_bad=True)
    assert res.skipped == {"duplicate": 1} and res.counts[TOPIC_STATE] == 60
    assert all(m.speed != 7.0 for m in _messages(tmp_path / "bag", TOPIC_BSM))


# ---- road experiments ------------------------------------------------------------------------------------------
def _mat_with(tmp_path, variable: str, vehicle: int, sample: int, value: float) -> str:
    """The synthetic 3-vehicle platoon (10 m/s, 101 samples) with ``variable{vehicle}`` (1-based, as in the error
    message) of 0-based ``sample`` set to ``value``."""
    p, _ = platoon_mat(tmp_path)
    m = {k: v for k, v in sio.loadmat(p, squeeze_me=True).items() if not k.startswith("__")}
    m[variable][vehicle - 1][sample] = value
    sio.savemat(p, m)
    return p


@pytest.mark.parametrize("value, reason, text", [(1e300, "speed_range", "speed 1e+300 is outside the physical "
                                                  "range 0..70 m/s"),
                                                 (math.inf, "non_finite_speed", "speed inf is not a finite number")])
def test_road_experiment_impossible_vel_is_an_error_or_a_counted_skip(tmp_path, value, reason, text):
    p = _mat_with(tmp_path, "vel", 3, 17, value)                          # the ego's own speed
    out = tmp_path / "bag"
    with pytest.raises(BagImportError) as err:
        import_road_experiment(p, out, ego=3)
    assert f"p.mat, variable vel{{3}}, sample 18: {text} (at time 1.7 s)" in str(err.value)
    assert not out.exists()
    res = import_road_experiment(p, out, ego=3, skip_bad=True)
    assert res.skipped == {reason: 1} and "sample 18" in res.errors[0]
    state = _messages(out, TOPIC_STATE)
    assert len(state) == res.counts[TOPIC_STATE] == 100 and all(m.speed == 10.0 for m in state)


def test_road_experiment_broadcaster_vel_and_the_cli(tmp_path):
    p = _mat_with(tmp_path, "vel", 1, 40, 1e300)
    out = tmp_path / "bag"
    code, _, stderr = _cli("bag", "import-road-experiment", p, "--ego", "3", "--out", str(out))
    assert code == 2 and "variable vel{1}, sample 41" in stderr and "1e+300" in stderr and not out.exists()
    code, stdout, _ = _cli("bag", "import-road-experiment", p, "--ego", "3", "--out", str(out), "--skip-bad")
    assert code == 0 and json.loads(stdout)["skipped"] == {"speed_range": 1}
    bsm = _messages(out, TOPIC_BSM)
    assert len(bsm) == 2 * 101 - 1 and max(m.speed for m in bsm) == 10.0


def test_road_experiment_arc_jump(tmp_path):
    p = _mat_with(tmp_path, "arc", 2, 50, 45.0)                          # 15 m ahead of where 10 m/s puts it
    with pytest.raises(BagImportError, match=r"variable arc\{2\}, sample 51: position jump: road_position 29.00 "
                                             r"-> 45.00 m is 16.00 m in 0.100 s"):
        import_road_experiment(p, tmp_path / "bag", ego=3)
    res = import_road_experiment(p, tmp_path / "bag", ego=3, skip_bad=True)
    assert res.skipped == {"position_jump": 1}
    rp = [m.road_position for m in _messages(tmp_path / "bag", TOPIC_BSM) if m.temporary_id == 2]
    assert len(rp) == 100 and np.allclose(np.diff(rp), [1.0] * 49 + [2.0] + [1.0] * 49)


# ---- SPMD ------------------------------------------------------------------------------------------------------
HEADER = ",".join(COLUMNS)


def _spmd_row(k: int, rx: int = 30, tx: int = 101, speed: float = 12.5) -> str:
    """Row k of a car driving north at 12.5 m/s, one BSM per 0.1 s (1.25 m = 0.0000112 deg of latitude)."""
    return (f"{rx},1,{tx},{277387259500000 + k * 100000},1,{k % 128},{(59500 + k * 100) % 60000},"
            f"{42.28 + k * 1.125e-5:.7f},-83.74,250,{speed},0,0,0,9.81,0,5,3276.7,95")


def _spmd(tmp_path, rows: list[str], name: str = "s.csv") -> Path:
    p = tmp_path / name
    p.write_text("\n".join([HEADER] + rows) + "\n")
    return p


def test_spmd_row_with_more_fields_than_the_header(tmp_path):
    rows = [_spmd_row(k) for k in range(10)]
    rows[4] += ",7"
    p = _spmd(tmp_path, rows)
    with pytest.raises(BagImportError) as err:
        import_spmd([p], tmp_path / "bag")
    assert "s.csv, line 6, column 20: expected 19 fields, found 20: extra field(s) '7'" in str(err.value)
    assert not (tmp_path / "bag").exists()
    res = import_spmd([p], tmp_path / "bag", skip_bad=True)
    assert res.skipped == {"field_count": 1} and res.counts == {TOPIC_BSM: 9} and res.rows == 9


def test_spmd_trailing_comma_is_not_an_extra_field(tmp_path):
    p = _spmd(tmp_path, [_spmd_row(k) + "," for k in range(3)])
    assert import_spmd([p], tmp_path / "bag").counts == {TOPIC_BSM: 3}


def test_spmd_duplicate_rows_same_or_different_data(tmp_path):
    rows = [_spmd_row(k) for k in range(10)]
    rows.insert(5, rows[3])                                       # the same row again
    rows.insert(8, _spmd_row(6, speed=13.0))                     # same TxDevice and Gentime, other data
    p = _spmd(tmp_path, rows)
    with pytest.raises(BagImportError) as err:
        import_spmd([p], tmp_path / "bag")
    assert ("s.csv, line 7, column Gentime: duplicate: RxDevice 30 logged TxDevice 101 at Gentime "
            "277387259800000 already on line 5") in str(err.value)
    res = import_spmd([p], tmp_path / "bag", skip_bad=True)
    assert res.skipped == {"duplicate": 2} and res.counts == {TOPIC_BSM: 10}
    bsm = _messages(tmp_path / "bag", TOPIC_BSM)
    times = [(m.header.stamp.sec, m.header.stamp.nanosec) for m in bsm]
    assert len(set(times)) == 10 and all(m.speed == 12.5 for m in bsm)   # the first of each kept


def test_spmd_same_message_heard_by_two_receivers_is_not_a_duplicate(tmp_path):
    p = _spmd(tmp_path, [_spmd_row(k, rx=rx) for k in range(5) for rx in (30, 31)])
    res = import_spmd([p], tmp_path / "bag")
    assert res.counts == {TOPIC_BSM: 10} and res.skipped == {}


@pytest.mark.parametrize("speed, column, reason", [("1e300", "Speed", "speed_range"), ("inf", "Speed",
                                                    "non_finite_speed"), ("-0.5", "Speed", "speed_range")])
def test_spmd_impossible_speed(tmp_path, speed, column, reason):
    rows = [_spmd_row(k) for k in range(5)]
    rows[2] = rows[2].replace(",12.5,", f",{speed},")
    p = _spmd(tmp_path, rows)
    with pytest.raises(BagImportError, match=re.escape(f"line 4, column {column}: speed {float(speed)!r} is ")):
        import_spmd([p], tmp_path / "bag")
    res = import_spmd([p], tmp_path / "bag", skip_bad=True)
    assert res.skipped == {reason: 1} and res.counts == {TOPIC_BSM: 4}


def test_spmd_gnss_jump(tmp_path):
    rows = [_spmd_row(k) for k in range(10)]
    rows[6] = rows[6].replace(f"{42.28 + 6 * 1.125e-5:.7f}", f"{42.28 + 6 * 1.125e-5 + 3e-4:.7f}")   # +33 m
    p = _spmd(tmp_path, rows)
    with pytest.raises(BagImportError, match=r"s.csv, line 8, column Latitude/Longitude: position jump"):
        import_spmd([p], tmp_path / "bag")
    res = import_spmd([p], tmp_path / "bag", skip_bad=True)
    assert res.skipped == {"position_jump": 1} and res.counts == {TOPIC_BSM: 9}


# ---- a jump of a value we derived (the tracker's road_position) is not the file's fault -------------------------
def _track(road_spike: float = 0.0, gnss_spike: float = 0.0):
    """10 samples of a car at 10 m/s (1 m per 0.1 s, north); sample 5's road_position / GNSS fix off by a spike."""
    t = np.arange(10) * 0.1
    speed = np.full(10, 10.0)
    road = np.arange(10, dtype=float)
    lat = 42.0 + np.arange(10) / 111_195.0
    road[5] += road_spike
    lat[5] += gnss_spike / 111_195.0
    return t, speed, road, lat, np.full(10, -83.0)


def _error_at(i, text):
    return DataError(text, "f.csv", i + 7, "Lat1/Lon1", kind="position_jump")


@pytest.mark.parametrize("skip_bad", [False, True])
def test_a_jump_of_the_derived_road_position_alone_is_dropped_and_counted(skip_bad):
    rej = Rejections(skip_bad)
    keep = reject_jumps(*_track(road_spike=15.0), _error_at, rej, road_derived=True)
    assert list(np.flatnonzero(~keep)) == [5] and dict(rej.counts) == {DERIVED_JUMP: 1} and rej.derived == 1
    assert rej.errors[0].startswith(f"{DERIVED_JUMP}: f.csv, line 12, column Lat1/Lon1: position jump")


def test_a_jump_the_files_fixes_make_too_stays_an_error():
    with pytest.raises(DataError, match="line 12, column Lat1/Lon1: position jump") as err:
        reject_jumps(*_track(road_spike=15.0, gnss_spike=15.0), _error_at, Rejections(), road_derived=True)
    assert err.value.kind == "position_jump"
    rej = Rejections(skip_bad=True)
    reject_jumps(*_track(road_spike=15.0, gnss_spike=15.0), _error_at, rej, road_derived=True)
    assert dict(rej.counts) == {"position_jump": 1}


def test_a_jump_of_a_road_position_the_file_holds_stays_an_error():
    """road_derived=False (a road experiment's arc): the same jump is the file's."""
    with pytest.raises(DataError, match="position jump"):
        reject_jumps(*_track(road_spike=15.0), _error_at, Rejections())


@pytest.mark.skipif(not PART4.exists(), reason="the OpenACC data set is not on this host")
def test_openacc_part4_far_senders_import_without_skip_bad(tmp_path):
    """part4's first 80 rows, ego 11, all 10 cars ahead as senders: the tracker's road_position jumps for 19 BSMs
    (the whole file has no more); they are dropped and counted, with a note, and the import succeeds."""
    p = tmp_path / "part4_80.csv"
    p.write_text("".join(PART4.read_text().splitlines(keepends=True)[:86]))
    code, stdout, stderr = _cli("bag", "import-openacc", str(p), "--ego", "11", "--out", str(tmp_path / "bag"))
    assert code == 0, stderr
    d = json.loads(stdout)
    assert d["skipped"] == {DERIVED_JUMP: 19} and d["messages"][TOPIC_BSM] == 80 * 10 - 19
    assert "dropped 19 sample(s) whose road_position jumps" in stderr and "tracker" in stderr
    assert "skipped" not in stderr                       # nothing else was dropped, no --skip-bad line


# ---- one set of limits -----------------------------------------------------------------------------------------
def test_the_gate_and_the_importers_share_the_limits():
    """The gate's limits are the importers' (not a copy), and both reject the same speeds and accelerations."""
    assert isinstance(ValidationLimits(), type(LIMITS)) and ValidationLimits().max_speed == LIMITS.max_speed
    good = BsmFields(temporary_id=2, msg_count=10, sec_mark=1000, generation_time=1.0, received=1.0,
                     latitude=42.0, longitude=-83.0, speed=20.0, heading=90.0, accel_long=0.0, length=4.5,
                     width=1.8, road_position=100.0)
    speeds = np.array([-0.1, 0.0, 35.0, 70.0, 70.01, 1e300, math.inf])
    accels = np.array([-15.01, -15.0, 0.0, 15.0, 15.01, -math.inf])
    importer_bad = {i for i, _ in value_problems(speeds, "speed")}
    gate_bad = {i for i, s in enumerate(speeds) if BsmValidator().check(replace(good, speed=float(s)))}
    assert importer_bad == gate_bad == {0, 4, 5, 6}
    importer_bad = {i for i, _ in value_problems(accels, "accel")}
    gate_bad = {i for i, a in enumerate(accels) if BsmValidator().check(replace(good, accel_long=float(a)))}
    assert importer_bad == gate_bad == {0, 4, 5}
