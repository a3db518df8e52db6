"""Reader for UMTRI Safety Pilot Model Deployment (SPMD) BSM CSV files.

Columns (in this order when a file has no header row; in any order when it has one):
RxDevice, FileId, TxDevice, Gentime, TxRandom, MsgCount, DSecond, Latitude, Longitude, Elevation, Speed, Heading,
Ax, Ay, Az, Yawrate, PathCount, RadiusOfCurve, Confidence.

* ``Gentime`` is microseconds since 2004-01-01 00:00:00 UTC. **Leap seconds - our choice:** by default it is read as
  POSIX-style UTC (86400 s per day, no leap seconds), i.e. ``unix = 1072915200 + Gentime/1e6``, because the SPMD data
  dictionary calls it a UTC time and ``DSecond`` (the J2735 ms-in-minute of the same message) is the field that a
  receiver actually sees. ``time_scale="tai"`` reads it as elapsed SI seconds (IEEE 1609.2 Time64 style) and removes
  the leap seconds inserted since 2004 (5 up to 2017). ``stats.dsecond_offset_s`` tells which convention a file
  follows: the most common offset in whole seconds between the Gentime-derived second-of-minute and DSecond (0 for
  POSIX, 3 for 2012-2013 data that counts leap seconds).
* One record per row; TxDevice becomes the temporary id, DSecond the sec_mark, MsgCount the msg_count, Ax the
  longitudinal acceleration, Ay/Az the lateral/vertical acceleration (Az as the sensor reads it, gravity
  included), PathCount the path_history_count (the points themselves are not in the file), RadiusOfCurve the
  radius_of_curvature [m] (3276.7 = straight) and Confidence the path_confidence [%]. SPMD has no size or brake
  fields: length/width take the defaults given to :func:`read_spmd`, brake_status is J2735's "unavailable"
  (0x10); every other J2735 field is unavailable too (docs/bsm.md).
* A row with more or fewer fields than the header (or, without a header, than the 19 columns), a non-numeric value,
  a physically impossible one (:mod:`ccc_ros.io.validation`: Speed 0..70 m/s, |Ax| <= 15 m/s^2, Latitude/Longitude
  in range, no infinite value in any column), an out-of-range field (MsgCount 0..127, DSecond 0..65535, Heading
  -360..360) or a duplicate (the same RxDevice, TxDevice and Gentime as an earlier row: one receiver logs a
  message once; other receivers hearing the same message are not duplicates) raises
  :class:`~ccc_ros.io.records.DataError` naming the file, line (1-based, physical), column and value, unless
  ``skip_bad``: then it is skipped and counted in ``stats.rows_bad`` and by reason in ``stats.skipped`` (first 20
  messages kept in ``stats.errors``). Rows excluded by the RxDevice/FileId filter are counted and NOT validated
  beyond those two fields (a damaged row of another trip does not stop the import of this one).
"""
from __future__ import annotations

import csv
import math
import os
from collections import Counter
from dataclasses import dataclass, field
from typing import Iterable, Sequence

from ..j2735 import BRAKES_UNAVAILABLE
from .records import DEFAULT_LENGTH_M, DEFAULT_WIDTH_M, NAN, BsmRecord, DataError
from .validation import LIMITS, Rejections, bound, describe_value, field_count_problem

COLUMNS = ("RxDevice", "FileId", "TxDevice", "Gentime", "TxRandom", "MsgCount", "DSecond", "Latitude", "Longitude",
           "Elevation", "Speed", "Heading", "Ax", "Ay", "Az", "Yawrate", "PathCount", "RadiusOfCurve", "Confidence")

#: UNIX time of 2004-01-01T00:00:00Z.
GENTIME_EPOCH_UNIX = 1072915200
#: UNIX times at which a leap second had just been inserted, after 2004-01-01 (IERS Bulletin C).
LEAP_SECONDS_AFTER_2004 = (1136073600, 1230768000, 1341100800, 1435708800, 1483228800)

# kinds: 'i' required int, 'f' required finite float, 'o' optional float (blank/nan -> nan), 'j' optional int
_KIND = {"RxDevice": "i", "FileId": "i", "TxDevice": "i", "Gentime": "i", "TxRandom": "j", "MsgCount": "i",
         "DSecond": "i", "Latitude": "f", "Longitude": "f", "Elevation": "o", "Speed": "f", "Heading": "f",
         "Ax": "o", "Ay": "o", "Az": "o", "Yawrate": "o", "PathCount": "j", "RadiusOfCurve": "o", "Confidence": "o"}
#: the physical quantity of a column (its bound, if any, is in ccc_ros.io.validation; all must be finite)
_QUANTITY = {"Latitude": "latitude", "Longitude": "longitude", "Speed": "speed", "Ax": "accel",
             "Elevation": "elevation", "Heading": "heading", "Ay": "accel_lat", "Az": "accel_vert",
             "Yawrate": "yaw_rate", "RadiusOfCurve": "radius_of_curve", "Confidence": "confidence"}
#: the ranges of the message format (not physics): reason, low, high
_FORMAT_RANGE = {"MsgCount": ("msg_count_range", 0, 127), "DSecond": ("sec_mark_range", 0, 65535),
                 "Gentime": ("gentime_range", 0, 2**63 - 1), "Heading": ("heading_range", -360.0, 360.0)}


def gentime_to_unix(gentime_us: int | float, time_scale: str = "utc") -> float:
    """SPMD Gentime [us since 2004-01-01 UTC] -> UNIX seconds (see module doc for ``time_scale``)."""
    t = GENTIME_EPOCH_UNIX + gentime_us / 1e6
    if time_scale == "utc":
        return t
    if time_scale != "tai":
        raise ValueError(f"time_scale must be 'utc' or 'tai', not {time_scale!r}")
    n = 0
    for i, leap in enumerate(LEAP_SECONDS_AFTER_2004):
        if t - i >= leap + 1:  # elapsed count includes the i earlier leaps and the inserted second itself
            n = i + 1
    return t - n


@dataclass
class SpmdStats:
    """What :func:`read_spmd` saw."""

    files: list[str] = field(default_factory=list)
    header: dict[str, bool] = field(default_factory=dict)
    rows_read: int = 0          # data rows (non-blank, non-header)
    rows_ok: int = 0            # returned as records
    rows_bad: int = 0           # malformed or impossible, skipped (skip_bad=True)
    skipped: dict[str, int] = field(default_factory=dict)   # rows_bad by reason (ccc_ros.io.validation)
    rows_filtered: int = 0      # excluded by rx_device / file_id
    blank_lines: int = 0
    per_tx: Counter = field(default_factory=Counter)
    t_first: float = NAN
    t_last: float = NAN
    errors: list[str] = field(default_factory=list)
    origins: list[tuple[str, int]] = field(default_factory=list, repr=False)  # (file, line) of each record
    dsecond_offset_s: int | None = None
    _offsets: Counter = field(default_factory=Counter, repr=False)


def _as_set(x) -> set[int] | None:
    if x is None:
        return None
    if isinstance(x, (int, str)):
        return {int(x)}
    return {int(v) for v in x}


def _parse_int(text: str) -> int:
    try:
        return int(text)
    except ValueError:
        v = float(text)
        if not math.isfinite(v) or v != int(v):
            raise ValueError(f"not an integer: {text!r}") from None
        return int(v)


def _parse(kind: str, text: str):
    """The value of one field of kind ``kind`` (see _KIND); a blank optional field is NaN (float) or -1 (int).
    Non-finite numbers are returned as they are: :func:`_field_problem` names them."""
    text = text.strip()
    if kind == "i":
        return _parse_int(text)
    if kind == "f":
        return float(text)
    if text == "" or text.lower() in ("nan", "na", "null"):
        return NAN if kind == "o" else -1
    return float(text) if kind == "o" else _parse_int(text)


def _field_problem(name: str, kind: str, value) -> tuple[str, str] | None:
    """``(reason, message)`` when the parsed ``value`` of column ``name`` is impossible, else None."""
    quantity = _QUANTITY.get(name)
    if kind in "fo" and math.isnan(value):
        return None if kind == "o" else ("bad_value", f"{name} is required, found {value!r}")
    if kind in "fo" and math.isinf(value):
        return f"non_finite_{quantity}", describe_value(quantity, value)
    b = bound(quantity, LIMITS) if quantity else None
    if b is not None and not b.holds(value):
        return b.reason, describe_value(quantity, value)
    if name in _FORMAT_RANGE:
        reason, lo, hi = _FORMAT_RANGE[name]
        if not lo <= value <= hi:
            return reason, f"{name} {value!r} outside [{lo}, {hi}]"
    return None


def _fast_values(fields: list[str]) -> list | None:
    """The 19 values of a well-formed plausible row, or None (then :func:`_row_values` finds what is wrong).
    Most rows take this path: one conversion per field and one comparison per bound."""
    try:
        vals = [int(fields[0]), int(fields[1]), int(fields[2]), int(fields[3]), int(fields[4]), int(fields[5]),
                int(fields[6]), float(fields[7]), float(fields[8]), float(fields[9]), float(fields[10]),
                float(fields[11]), float(fields[12]), float(fields[13]), float(fields[14]), float(fields[15]),
                int(fields[16]), float(fields[17]), float(fields[18])]
    except ValueError:
        return None
    # a finite sum means every value is finite (an overflow to inf only sends the row to the exact slow path)
    ok = (math.isfinite(sum(vals[7:16]) + vals[17] + vals[18])
          and -90.0 <= vals[7] <= 90.0 and -180.0 <= vals[8] <= 180.0 and 0 <= vals[5] <= 127
          and 0 <= vals[6] <= 65535 and vals[3] >= 0 and 0.0 <= vals[10] <= LIMITS.max_speed
          and -360.0 <= vals[11] <= 360.0 and abs(vals[12]) <= LIMITS.max_accel)
    return vals if ok else None


def _row_values(fields: list[str], path: str, line: int) -> list:
    """The 19 values of one row (in COLUMNS order). Raises DataError naming the first bad column and its value."""
    vals = _fast_values(fields)
    if vals is not None:
        return vals
    vals = []
    for name, text in zip(COLUMNS, fields):
        kind = _KIND[name]
        try:
            v = _parse(kind, text)
        except ValueError:
            raise DataError(f"bad value {text!r} (expected {'an integer' if kind in 'ij' else 'a number'})",
                            path, line, name) from None
        problem = _field_problem(name, kind, v)
        if problem is not None:
            raise DataError(problem[1], path, line, name, kind=problem[0])
        vals.append(v)
    return vals


def _looks_numeric(text: str) -> bool:
    try:
        float(text.strip().strip('"').lstrip("\ufeff"))
        return True
    except ValueError:
        return False


def _header_index(row: list[str], path: str) -> list[int]:
    names = [c.strip().strip('"').lstrip("\ufeff").lower() for c in row]
    idx = []
    missing = []
    for col in COLUMNS:
        try:
            idx.append(names.index(col.lower()))
        except ValueError:
            missing.append(col)
    if missing:
        raise DataError(f"header row lacks column(s) {', '.join(missing)} (has: {', '.join(row)})", path, 1)
    return idx


def _iter_paths(paths) -> list[str]:
    if isinstance(paths, (str, os.PathLike)):
        return [os.fspath(paths)]
    return [os.fspath(p) for p in paths]


def _filtered_out(row: list[str], idx: list[int] | None, rx_set, fid_set, path: str, line: int) -> bool:
    """True when the row belongs to a receiver or trip the caller did not ask for (only those two fields are read:
    a damaged row of another trip must not stop the import of this one)."""
    if rx_set is None and fid_set is None:
        return False
    irx, ifid = (0, 1) if idx is None else (idx[0], idx[1])
    try:
        rx = _parse_int(row[irx].strip())
        fid = _parse_int(row[ifid].strip())
    except (ValueError, IndexError):
        raise DataError(f"bad RxDevice/FileId in {row[:2]!r}", path, line, "RxDevice/FileId") from None
    return (rx_set is not None and rx not in rx_set) or (fid_set is not None and fid not in fid_set)


def _row_fields(row: list[str], idx: list[int] | None, names: list[str], path: str, line: int) -> list[str]:
    """The row's fields in COLUMNS order. Raises DataError (kind field_count) when the row has more or fewer
    fields than the header row (without a header: than COLUMNS)."""
    problem = field_count_problem(row, names)
    if problem is not None:
        raise DataError(problem[0], path, line, problem[1], kind="field_count")
    return row if idx is None else [row[i] for i in idx]


def _check_duplicate(seen: dict, vals: list, path: str, line: int) -> None:
    """Raise DataError (kind duplicate) when this receiver already logged this sender's message of this Gentime;
    else remember the row. The same message heard by another receiver is a row of its own, not a duplicate."""
    key = (vals[0], vals[2], vals[3])
    first = seen.setdefault(key, (path, line))
    if first != (path, line):
        where = f"line {first[1]}" if first[0] == path else f"{first[0]} line {first[1]}"
        raise DataError(f"duplicate: RxDevice {key[0]} logged TxDevice {key[1]} at Gentime {key[2]} already on "
                        f"{where}", path, line, "Gentime", kind="duplicate")


def read_spmd(paths: str | os.PathLike | Iterable[str | os.PathLike], rx_device: int | Sequence[int] | None = None,
              file_id: int | Sequence[int] | None = None, skip_bad: bool = False, *, time_scale: str = "utc",
              sort: bool = True, length: float = DEFAULT_LENGTH_M, width: float = DEFAULT_WIDTH_M,
              max_errors_kept: int = 20) -> tuple[list[BsmRecord], SpmdStats]:
    """Read SPMD BSM CSV file(s) into :class:`BsmRecord` s.

    ``rx_device`` / ``file_id``: keep only rows of these receivers / trips (an int or a collection of ints).
    Returns ``(records, stats)``; records are sorted by ``t_gen`` (stable: file and line order break ties) unless
    ``sort=False``. Raises :class:`DataError` for unreadable files, bad headers and (unless ``skip_bad``) bad rows.
    """
    gentime_to_unix(0, time_scale)  # validates time_scale
    rx_set, fid_set = _as_set(rx_device), _as_set(file_id)
    stats = SpmdStats()
    rejections = Rejections(skip_bad, max_errors_kept)
    seen: dict[tuple[int, int, int], tuple[str, int]] = {}   # (RxDevice, TxDevice, Gentime) -> first (file, line)
    out: list[BsmRecord] = []
    epoch = GENTIME_EPOCH_UNIX
    utc = time_scale == "utc"
    for path in _iter_paths(paths):
        stats.files.append(path)
        try:
            fh = open(path, newline="", encoding="utf-8-sig")
        except OSError as exc:
            raise DataError(f"cannot open: {exc.strerror or exc}", path) from None
        with fh:
            reader = csv.reader(fh)
            idx: list[int] | None = None
            names: list[str] = list(COLUMNS)
            first = True
            try:
                for row in reader:
                    line = reader.line_num
                    if not row or (len(row) == 1 and not row[0].strip()):
                        stats.blank_lines += 1
                        continue
                    if first:
                        first = False
                        if not _looks_numeric(row[0]):
                            idx = _header_index(row, path)
                            names = [c.strip().strip('"').lstrip("\ufeff") for c in row]
                            stats.header[path] = True
                            continue
                        stats.header[path] = False
                    stats.rows_read += 1
                    try:
                        if _filtered_out(row, idx, rx_set, fid_set, path, line):
                            stats.rows_filtered += 1
                            continue
                        vals = _row_values(_row_fields(row, idx, names, path, line), path, line)
                        _check_duplicate(seen, vals, path, line)
                    except DataError as err:
                        rejections.reject(err)
                        continue
                    (rx, fid, tx, gen, txr, mc, dsec, lat, lon, elev, spd, hdg, ax, ay, az, yaw, pc, roc,
                     conf) = vals
                    t = epoch + gen / 1e6 if utc else gentime_to_unix(gen, time_scale)
                    sm = int((t % 60.0) * 1000.0 + 0.5) % 60000
                    stats._offsets[int(round(((sm - dsec) % 60000) / 1000.0)) % 60] += 1
                    out.append(BsmRecord(t, tx, mc, dsec, lat, lon, elev, spd, hdg % 360.0, ax, yaw, length, width,
                                         BRAKES_UNAVAILABLE, NAN, ay, az, rx, fid, txr, pc, roc, conf))
                    stats.origins.append((path, line))
                    stats.per_tx[tx] += 1
            except csv.Error as exc:
                raise DataError(f"CSV syntax error: {exc}", path, reader.line_num) from None
            except UnicodeDecodeError as exc:
                raise DataError(f"not a text file ({exc.reason})", path, reader.line_num + 1) from None
            if first:
                stats.header[path] = False
    stats.rows_bad, stats.skipped, stats.errors = rejections.total, dict(rejections.counts), rejections.errors
    if sort:
        order = sorted(range(len(out)), key=lambda i: out[i].t_gen)
        out = [out[i] for i in order]
        stats.origins = [stats.origins[i] for i in order]
    stats.rows_ok = len(out)
    if out:
        stats.t_first = min(r.t_gen for r in out) if not sort else out[0].t_gen
        stats.t_last = max(r.t_gen for r in out) if not sort else out[-1].t_gen
    if stats._offsets:
        stats.dsecond_offset_s = stats._offsets.most_common(1)[0][0]
    return out, stats
