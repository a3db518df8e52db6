"""Reader for the JRC OpenACC platoon CSV files (../shared/data/openacc, README there) and observer-case builder.

File layout: five metadata rows (Date, Vehicle_order, Number_of_vehicles, ACC, Distance_setting), a header row, then
one row per 0.1 s with ``Time`` and per vehicle i (1 = leader) ``Speed{i}, E{i}, N{i}, Lon{i}, Lat{i}, Alt{i}`` and
``IVS{i}`` (bumper-to-bumper gap from i to i+1). A vehicle whose logger failed has no columns at all; a blank or NaN
cell is a missing sample. **Missing samples stay missing**: nothing is interpolated; a row where a vehicle has no
position/speed produces no BSM / no ego record for it (the gap in ``msg_count`` shows it like a lost packet), and the
radar reports ``valid=False``. **Impossible values** (:mod:`ccc_ros.io.validation`: infinite, Speed outside 0..70 m/s,
Lat/Lon out of range, a derived acceleration beyond 15 m/s^2, a position jump, a repeated or decreasing Time, a row
with more or fewer fields than the header) raise DataError naming line, column and value; ``skip_bad`` drops them.
A jump of the along-road tracker's road_position alone (ours, not the file's) is always dropped and counted as
``derived_position_jump``.

:func:`openacc_case` makes vehicle K the observer:

* ego records: ``Speed{K}`` and its GNSS fix (lat/lon/alt, heading as for the BSMs); acceleration by a
  Savitzky-Golay derivative of the speed (quadratic fit over 11 samples
  = 1.0 s, applied to each NaN-free run separately; runs shorter than that use a central difference; a single
  isolated sample gets nan). The same filter gives the broadcasters' ``accel_long``.
* radar: ``range = IVS{K-1}``, ``range_rate = Speed{K-1} - Speed{K}``, ``valid`` where both exist and range >= 0
  (the handling file has a few negative IVS: GNSS error, reported invalid). K = 1 or a missing K-1 -> all invalid.
* BSMs for broadcasters J (default: every present vehicle ahead of K): position ``Lat/Lon/Alt{J}``, speed
  ``Speed{J}``, heading from successive positions (central difference of the ENU positions, held through stops where
  the vehicle moves < 0.2 m in 0.2 s), yaw rate from the heading's Savitzky-Golay derivative, temporary id = J,
  ``msg_count`` = 0.1 s periods since the first row mod 128 (the row index in a file without dropped rows),
  length/width the stated defaults (4.8 m x 1.9 m; the file has none).
* times: the file's ``Time`` is a relative clock; it is anchored at 00:00:00 UTC of the Date row
  (``t_unix = t0 + Time``; pass ``t0=`` to override).
* ``along_road=True``: ``EgoRecord.road_position`` is the ego's odometer along its own GNSS trail and
  ``BsmRecord.road_position`` = that + the along-road gap from :class:`ccc_ros.road.AlongRoadTracker`.
"""
from __future__ import annotations

import calendar
import csv
import math
import os
import re
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import savgol_filter

from ..j2735 import BRAKES_UNAVAILABLE, VEHICLE_CLASS_PASSENGER
from .records import (DEFAULT_LENGTH_M, DEFAULT_WIDTH_M, NAN, BsmRecord, Case, DataError, EgoRecord, RadarRecord,
                      choose_broadcasters)
from .validation import (LIMITS, Rejections, describe_value, field_count_problem, reject_jumps, time_order_problems,
                         value_problems)

QUANTITIES = ("Speed", "E", "N", "Lon", "Lat", "Alt")
#: the physical quantity of each column of a vehicle (bounds in ccc_ros.io.validation; IVS is a range)
COLUMN_QUANTITY = {"Speed": "speed", "E": "position", "N": "position", "Lon": "longitude", "Lat": "latitude",
                   "Alt": "elevation", "IVS": "range"}
_COL_RE = re.compile(r"^(Speed|E|N|Lon|Lat|Alt|IVS)(\d+)$")
META_KEYS = ("Date", "Vehicle_order", "Number_of_vehicles", "ACC", "Distance_setting")
SG_WINDOW = 11
SG_ORDER = 2
DT_NOMINAL = 0.1
ACCEL_FILTER = (f"Savitzky-Golay derivative, polyorder {SG_ORDER}, window {SG_WINDOW} samples (1.0 s span), per "
                f"NaN-free run; shorter runs: central difference")


@dataclass
class OpenAccVehicle:
    """One vehicle's columns (arrays aligned with the file's ``time``; nan = missing sample)."""

    index: int
    name: str
    speed: np.ndarray
    E: np.ndarray
    N: np.ndarray
    lon: np.ndarray
    lat: np.ndarray
    alt: np.ndarray
    ivs: np.ndarray | None = None   # gap to vehicle index+1, None if that column is absent
    time: np.ndarray | None = None  # the file's Time column (the same array for every vehicle)

    @property
    def valid(self) -> np.ndarray:
        """Rows where position and speed exist."""
        return np.isfinite(self.speed) & np.isfinite(self.lat) & np.isfinite(self.lon)


@dataclass
class OpenAccFile:
    path: str
    date: tuple[int, int, int]            # (year, month, day)
    vehicle_order: list[str]
    n_vehicles: int
    acc: int
    distance_setting: str
    time: np.ndarray
    vehicles: dict[int, OpenAccVehicle] = field(default_factory=dict)
    lines: np.ndarray | None = None       # the file line of each row (for messages about a sample)
    rejections: Rejections = field(default_factory=Rejections)   # what skip_bad dropped while reading

    @property
    def present(self) -> list[int]:
        return sorted(self.vehicles)

    @property
    def t0_default(self) -> float:
        y, m, d = self.date
        return float(calendar.timegm((y, m, d, 0, 0, 0)))

    def vehicle(self, k: int) -> OpenAccVehicle:
        if k not in self.vehicles:
            raise DataError(f"vehicle {k} has no columns in this file (present: {_ranges(self.present)}; "
                            f"{self.n_vehicles} in the platoon)", self.path)
        return self.vehicles[k]

    def ivs(self, k: int) -> np.ndarray | None:
        v = self.vehicles.get(k)
        return None if v is None else v.ivs

    def pair_valid(self, k: int) -> np.ndarray:
        """Rows where the pair (k, k+1) is valid: Speed{k}, Speed{k+1} and IVS{k} all exist."""
        a, b = self.vehicles.get(k), self.vehicles.get(k + 1)
        if a is None or b is None or a.ivs is None:
            return np.zeros(self.time.shape, bool)
        return np.isfinite(a.speed) & np.isfinite(b.speed) & np.isfinite(a.ivs)


def _ranges(ks: list[int]) -> str:
    out, i = [], 0
    while i < len(ks):
        j = i
        while j + 1 < len(ks) and ks[j + 1] == ks[j] + 1:
            j += 1
        out.append(f"{ks[i]}" if i == j else f"{ks[i]}-{ks[j]}")
        i = j + 1
    return ",".join(out) or "none"


def _meta_row(rows, i, key, path):
    if len(rows) <= i:
        raise DataError(f"file ends before metadata row '{key}' (an OpenACC file has 5 metadata rows and a header)",
                        path, i + 1)
    r = rows[i]
    if not r or r[0].strip().lstrip("\ufeff") != key:
        raise DataError(f"expected metadata row '{key}', found {','.join(r)[:60]!r}", path, i + 1, 1)
    return [c.strip() for c in r[1:]]


def read_openacc(path: str | os.PathLike, max_rows: int | None = None, skip_bad: bool = False) -> OpenAccFile:
    """Parse one OpenACC CSV. Raises :class:`DataError` (file, line, column, value) on any format problem and on a
    physically impossible value (:mod:`ccc_ros.io.validation`). With ``skip_bad`` a malformed row (field count,
    unparsable cell, missing, repeated or decreasing Time) is dropped whole and an impossible value drops that
    vehicle's sample of the row (it becomes a missing sample, like a blank cell); each is counted by reason in
    ``rejections``."""
    path = os.fspath(path)
    rejections = Rejections(skip_bad)
    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            head = []
            for _ in range(6):
                try:
                    head.append(next(reader))
                except StopIteration:
                    break
            date = _meta_row(head, 0, "Date", path)
            order = [c for c in _meta_row(head, 1, "Vehicle_order", path) if c]
            nveh = _meta_row(head, 2, "Number_of_vehicles", path)
            acc = _meta_row(head, 3, "ACC", path)
            dist = _meta_row(head, 4, "Distance_setting", path)
            try:
                dd, mm, yyyy = (int(x) for x in date[:3])
                calendar.timegm((yyyy, mm, dd, 0, 0, 0))
                if not (1 <= mm <= 12 and 1 <= dd <= 31):
                    raise ValueError
            except (ValueError, TypeError):
                raise DataError(f"bad Date row {date!r} (expected DD,MM,YYYY)", path, 1, 2) from None
            try:
                n_vehicles = int(nveh[0])
            except (ValueError, IndexError):
                raise DataError(f"bad Number_of_vehicles {nveh!r}", path, 3, 2) from None
            try:
                acc_mode = int(acc[0]) if acc and acc[0] else -1
            except ValueError:
                raise DataError(f"bad ACC value {acc[0]!r}", path, 4, 2) from None
            if len(head) < 6:
                raise DataError("no header row after the metadata", path, 6)
            header = [c.strip() for c in head[5]]
            if not header or header[0] != "Time":
                raise DataError(f"header row must start with 'Time', found {header[0] if header else ''!r}",
                                path, 6, 1)
            cols: dict[str, int] = {}
            for j, name in enumerate(header[1:], start=1):
                if not name or name.startswith("Unnamed"):
                    continue
                if not _COL_RE.match(name):
                    raise DataError(f"unknown column {name!r}", path, 6, j + 1)
                if name in cols:
                    raise DataError(f"duplicate column {name!r}", path, 6, j + 1)
                cols[name] = j
            data, lines = [], []
            for row in reader:
                line = reader.line_num
                if not row or (len(row) == 1 and not row[0].strip()):
                    continue
                try:
                    data.append(_row_values(row, header, path, line))
                    lines.append(line)
                except DataError as err:
                    rejections.reject(err)
                if max_rows is not None and len(data) >= max_rows:
                    break
    except OSError as exc:
        raise DataError(f"cannot open: {exc.strerror or exc}", path) from None
    except UnicodeDecodeError as exc:
        raise DataError(f"not a text file ({exc.reason})", path) from None
    except csv.Error as exc:
        raise DataError(f"CSV syntax error: {exc}", path) from None
    if not data:
        raise DataError("no data rows", path, 7)
    arr, lines = _drop_time_problems(np.asarray(data, dtype=float), np.asarray(lines), path, rejections)
    _drop_impossible_values(arr, lines, header, path, rejections)
    f = OpenAccFile(path, (yyyy, mm, dd), order, n_vehicles, acc_mode, dist[0] if dist else "", arr[:, 0].copy(),
                    lines=lines, rejections=rejections)
    idx = sorted({int(_COL_RE.match(c).group(2)) for c in cols if not c.startswith("IVS")})
    for k in idx:
        missing = [f"{q}{k}" for q in QUANTITIES if f"{q}{k}" not in cols]
        if missing:
            raise DataError(f"vehicle {k} lacks column(s) {', '.join(missing)}", path, 6)
        if not 1 <= k <= max(n_vehicles, 1):
            raise DataError(f"vehicle {k} beyond Number_of_vehicles={n_vehicles}", path, 6)
        g = {q: arr[:, cols[f"{q}{k}"]].copy() for q in QUANTITIES}
        ivs = arr[:, cols[f"IVS{k}"]].copy() if f"IVS{k}" in cols else None
        name = order[k - 1] if k - 1 < len(order) else f"vehicle{k}"
        f.vehicles[k] = OpenAccVehicle(k, name, g["Speed"], g["E"], g["N"], g["Lon"], g["Lat"], g["Alt"], ivs, f.time)
    for c in cols:
        if c.startswith("IVS"):
            k = int(c[3:])
            if k not in f.vehicles or k + 1 not in f.vehicles:
                raise DataError(f"column {c} refers to a vehicle without columns", path, 6, c)
    return f


def _row_values(row: list[str], names: list[str], path: str, line: int) -> list[float]:
    """The numbers of one data row (blank = NaN, a missing sample). Raises DataError naming the column for a wrong
    field count, an unparsable cell or a missing Time."""
    problem = field_count_problem(row, names)
    if problem is not None:
        raise DataError(problem[0], path, line, problem[1], kind="field_count")
    vals = []
    for j, name in enumerate(names):
        c = row[j]
        if c == "" or c.isspace():
            vals.append(NAN)
            continue
        try:
            vals.append(float(c))
        except ValueError:
            raise DataError(f"bad value {c!r} (expected a number or blank)", path, line, name or j + 1) from None
    if not math.isfinite(vals[0]):
        raise DataError(f"missing Time ({row[0]!r})", path, line, "Time", kind="non_finite_time")
    return vals


def _drop_time_problems(arr: np.ndarray, lines: np.ndarray, path: str, rejections: Rejections):
    """Rows whose Time does not increase (a repeated row of the logger, or one out of order) are errors; with
    skip_bad they are dropped. Returns the remaining rows and their lines."""
    keep = np.ones(len(arr), dtype=bool)
    for i, reason in time_order_problems(arr[:, 0]):
        latest = float(np.max(arr[:i, 0]))              # what time_order_problems compared with
        rejections.reject(DataError(f"Time {float(arr[i, 0])!r} does not increase (previous {latest!r})", path,
                                    int(lines[i]), "Time", kind=reason))
        keep[i] = False
    return arr[keep], lines[keep]


def _drop_impossible_values(arr: np.ndarray, lines: np.ndarray, header: list[str], path: str,
                            rejections: Rejections) -> None:
    """Check every vehicle column against its physical quantity (in file order); with skip_bad an impossible value
    makes that vehicle's sample of the row missing (all its columns NaN; an IVS cell alone, which is the pair's
    gap), counted once per sample."""
    problems = []                                    # (row, column index, reason)
    for j, name in enumerate(header):
        m = _COL_RE.match(name)
        if m is not None:
            problems += [(i, j, reason) for i, reason in value_problems(arr[:, j], COLUMN_QUANTITY[m.group(1)])]
    dropped = set()
    for i, j, reason in sorted(problems):
        prefix, k = _COL_RE.match(header[j]).groups()
        sample = (i, prefix == "IVS", k)
        if sample in dropped:
            continue
        rejections.reject(DataError(describe_value(COLUMN_QUANTITY[prefix], float(arr[i, j]), LIMITS), path,
                                    int(lines[i]), header[j], kind=reason))
        cols = [j] if prefix == "IVS" else [c for c, h in enumerate(header) if h in {q + k for q in QUANTITIES}]
        arr[i, cols] = NAN
        dropped.add(sample)


def smooth_derivative(t: np.ndarray, x: np.ndarray, window: int = SG_WINDOW, order: int = SG_ORDER) -> np.ndarray:
    """d x / d t by Savitzky-Golay on each NaN-free run (see ACCEL_FILTER); nan where x is nan."""
    x = np.asarray(x, float)
    out = np.full(x.shape, NAN)
    ok = np.isfinite(x)
    if not ok.any():
        return out
    edges = np.flatnonzero(np.diff(np.r_[0, ok.astype(np.int8), 0]))
    for a, b in zip(edges[::2], edges[1::2]):
        n = b - a
        if n >= window:
            dt = float(np.median(np.diff(t[a:b])))
            out[a:b] = savgol_filter(x[a:b], window, order, deriv=1, delta=dt, mode="interp")
        elif n >= 2:
            out[a:b] = np.gradient(x[a:b], t[a:b])
    return out


def headings_from_positions(e: np.ndarray, n: np.ndarray, min_disp: float = 0.2) -> np.ndarray:
    """Compass heading [deg] from successive ENU positions (central difference; held where the vehicle is still)."""
    m = len(e)
    hd = np.full(m, NAN)
    pe = np.r_[e[1:], NAN]
    pn = np.r_[n[1:], NAN]
    me = np.r_[NAN, e[:-1]]
    mn = np.r_[NAN, n[:-1]]
    fwd_e = np.where(np.isfinite(pe), pe, e)
    fwd_n = np.where(np.isfinite(pn), pn, n)
    bwd_e = np.where(np.isfinite(me), me, e)
    bwd_n = np.where(np.isfinite(mn), mn, n)
    de, dn = fwd_e - bwd_e, fwd_n - bwd_n
    good = np.isfinite(de) & np.isfinite(dn) & (np.hypot(de, dn) >= min_disp)
    hd[good] = np.degrees(np.arctan2(de[good], dn[good])) % 360.0
    # hold the last good heading (first good one before it) where the vehicle stands still; nan stays where no fix
    idx = np.where(good, np.arange(m), -1)
    np.maximum.accumulate(idx, out=idx)
    first = np.flatnonzero(good)
    if first.size == 0:
        return hd
    idx[idx < 0] = first[0]
    held = hd[idx]
    return np.where(np.isfinite(e) & np.isfinite(n), held, NAN)


def yaw_rate_from_heading(t: np.ndarray, heading: np.ndarray) -> np.ndarray:
    """deg/s from a heading series (unwrapped per NaN-free run, then the Savitzky-Golay derivative)."""
    h = np.asarray(heading, float).copy()
    ok = np.isfinite(h)
    if ok.any():
        h[ok] = np.degrees(np.unwrap(np.radians(h[ok])))
    return smooth_derivative(t, h)


def openacc_case(path_or_file: str | os.PathLike | OpenAccFile, ego: int, broadcasters: list[int] | None = None,
                 *, t0: float | None = None, length: float = DEFAULT_LENGTH_M, width: float = DEFAULT_WIDTH_M,
                 along_road: bool = True, skip_bad: bool = False) -> Case:
    """Build the observer case of vehicle ``ego`` (see the module doc). Returns a :class:`Case`.

    A sample whose derived acceleration is impossible or whose position jumps (:mod:`ccc_ros.io.validation`, the
    rule of the BSM gate) makes no record: it raises DataError naming the file line, or with ``skip_bad`` it is
    counted by reason in ``meta['skipped']`` (with the reader's drops; first messages in ``meta['errors']``)."""
    f = path_or_file if isinstance(path_or_file, OpenAccFile) else read_openacc(path_or_file, skip_bad=skip_bad)
    rejections = Rejections(skip_bad)
    rejections.absorb(f.rejections.counts, f.rejections.errors)
    ev = f.vehicle(ego)
    broadcasters = choose_broadcasters(f.present, ego, broadcasters, f.path)
    bvs = [f.vehicle(k) for k in broadcasters]
    t0 = f.t0_default if t0 is None else float(t0)
    t = f.time
    tu = t0 + t
    from ..road.coordinate import LocalFrame  # local import keeps io light

    ok0 = np.flatnonzero(ev.valid)
    if ok0.size == 0:
        raise DataError(f"vehicle {ego} has no valid sample", f.path)
    frame = LocalFrame(float(ev.lat[ok0[0]]), float(ev.lon[ok0[0]]))

    # ego
    e_acc = smooth_derivative(t, ev.speed)
    ego_ok = np.isfinite(ev.speed)
    road_ego = np.full(t.shape, NAN)
    road_b = {k: np.full(t.shape, NAN) for k in broadcasters}
    if along_road:
        road_ego, road_b = _along_road(f, frame, ev, bvs, t)
    ee, en, _ = frame.to_enu(ev.lat, ev.lon)
    e_hd = headings_from_positions(ee, en)
    ego_rows = _plausible_rows(f, ego, np.flatnonzero(ego_ok), e_acc, road_ego, rejections)
    ego_recs = [EgoRecord(float(tu[i]), float(ev.speed[i]), float(e_acc[i]), float(road_ego[i]), float(ev.lat[i]),
                          float(ev.lon[i]), float(ev.alt[i]), float(e_hd[i]))
                for i in ego_rows]

    # radar
    pred = f.vehicles.get(ego - 1)
    radar: list[RadarRecord] = []
    if pred is not None and pred.ivs is not None:
        rng_, rr = pred.ivs, pred.speed - ev.speed
        valid = np.isfinite(rng_) & np.isfinite(rr) & (rng_ >= 0)
    else:
        rng_ = rr = np.full(t.shape, NAN)
        valid = np.zeros(t.shape, bool)
    for i in np.flatnonzero(ego_ok):
        v = bool(valid[i])
        radar.append(RadarRecord(float(tu[i]), float(rng_[i]) if v else NAN, float(rr[i]) if v else NAN, v))

    # BSMs
    bsm: list[BsmRecord] = []
    missing = {}
    for k, bv in zip(broadcasters, bvs):
        e, n, _ = frame.to_enu(bv.lat, bv.lon)
        hd = headings_from_positions(e, n)
        yr = yaw_rate_from_heading(t, hd)
        acc = smooth_derivative(t, bv.speed)
        ok = bv.valid
        missing[k] = int((~ok).sum())
        rp = road_b[k]
        for i in _plausible_rows(f, k, np.flatnonzero(ok), acc, rp, rejections):
            tg = float(tu[i])
            bsm.append(BsmRecord(tg, k, _msg_count(t, i), int(round((tg % 60.0) * 1000.0)) % 60000,
                                 float(bv.lat[i]), float(bv.lon[i]), float(bv.alt[i]), float(bv.speed[i]),
                                 float(hd[i]), float(acc[i]), float(yr[i]), length, width, BRAKES_UNAVAILABLE,
                                 float(rp[i]), vehicle_class=VEHICLE_CLASS_PASSENGER))
    bsm.sort(key=lambda r: (r.t_gen, r.temporary_id))
    meta = {"source": "openacc", "file": f.path, "ego": ego, "broadcasters": broadcasters,
            "names": {k: f.vehicles[k].name for k in [ego] + broadcasters}, "acc": f.acc,
            "distance_setting": f.distance_setting, "t0": t0, "date": f.date, "accel_filter": ACCEL_FILTER,
            "length_default": length, "ego_missing_samples": int((~ego_ok).sum()), "bsm_missing_samples": missing,
            "radar_invalid": int(len(radar) - sum(r.valid for r in radar)),
            "radar_source": f"IVS{ego - 1}" if pred is not None and pred.ivs is not None else None,
            "along_road": along_road, "frame_origin": (frame.lat0, frame.lon0),
            "skipped": dict(rejections.counts), "errors": rejections.errors}
    return Case(ego_recs, radar, bsm, meta)


def _msg_count(t: np.ndarray, i: int) -> int:
    """J2735 msg_count of row ``i``: the number of 0.1 s periods since the first row, mod 128 - from the time, so
    that a row dropped by skip_bad shows as a lost packet (a count skip), as a receiver would see it."""
    return int(round((t[i] - t[0]) / DT_NOMINAL)) % 128


def _plausible_rows(f: OpenAccFile, k: int, rows: np.ndarray, acc: np.ndarray, road: np.ndarray,
                    rejections: Rejections) -> np.ndarray:
    """The rows of vehicle ``k``'s samples that may become records: a derived acceleration (``acc``) within the
    physical bound and no position jump (along ``road`` where known, else GNSS: the gate's rule). The others go to
    ``rejections``, named by the file line and the column they come from; a jump of the tracker's ``road`` alone
    (the fixes do not jump) is always dropped, as ``derived_position_jump`` (not the file's fault)."""
    v = f.vehicles[k]

    def line(i):
        return None if f.lines is None else int(f.lines[i])
    keep = np.ones(len(rows), dtype=bool)
    for j, reason in value_problems(acc[rows], "accel"):
        i = rows[j]
        rejections.reject(DataError(f"{describe_value('accel', float(acc[i]))} (derived from Speed{k} = "
                                    f"{v.speed[i]!r} and its neighbours: {ACCEL_FILTER})", f.path, line(i),
                                    f"Speed{k}", kind=reason))
        keep[j] = False
    rows = rows[keep]

    def jump_error(j, text):
        derived = " (road_position: the along-road tracker's estimate from these fixes)" \
            if math.isfinite(road[rows[j]]) else ""
        return DataError(text + derived, f.path, line(rows[j]), f"Lat{k}/Lon{k}", kind="position_jump")
    keep = reject_jumps(f.time[rows], v.speed[rows], road[rows], v.lat[rows], v.lon[rows], jump_error, rejections,
                        road_derived=True)
    return rows[keep]


def _along_road(f: OpenAccFile, frame, ev: OpenAccVehicle, bvs: list[OpenAccVehicle], t: np.ndarray):
    from ..road.coordinate import AlongRoadTracker
    tr = AlongRoadTracker(frame)
    ee, en, _ = frame.to_enu(ev.lat, ev.lon)
    enu = {}
    for bv in bvs:
        be, bn, _ = frame.to_enu(bv.lat, bv.lon)
        enu[bv.index] = (be, bn)
    road_ego = np.full(t.shape, NAN)
    road_b = {bv.index: np.full(t.shape, NAN) for bv in bvs}
    for i in range(len(t)):
        if math.isfinite(ee[i]) and math.isfinite(en[i]):
            tr.update_ego_enu(t[i], ee[i], en[i], ev.speed[i])
        for bv in bvs:
            be, bn = enu[bv.index]
            if math.isfinite(be[i]) and math.isfinite(bn[i]):
                tr.update_sender_enu(bv.index, t[i], be[i], bn[i], bv.speed[i])
        if tr.ego.head is None:
            continue
        if math.isfinite(ee[i]):
            road_ego[i] = tr.ego_odometer
        for bv in bvs:
            if bv.valid[i] and math.isfinite(ee[i]):
                g = tr.estimate(bv.index, t[i]).gap
                road_b[bv.index][i] = tr.ego_odometer + g
    return road_ego, road_b
