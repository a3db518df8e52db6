"""Reader for the connected-vehicle road experiments (../shared/data/ccc-road-experiments/*.mat, README there).

Platoon files (``8vehicles_*.mat``, ``4vehicles_*.mat``): MATLAB cell arrays with one entry per vehicle (index 0 =
leader). We number vehicles from **1 = leader** (as for OpenACC); the BSM temporary id is that number.

* **Along-road positions** come from ``arc``. Where ``arc`` is NaN (a handful of samples, mostly a vehicle's last one)
  it is rebuilt from the headway: ``arc_k(t) = arc_{k-1}(t) - hdwy_k(t) - 5 m`` at the times ``tCom_k`` where both
  vehicles have data (the README defines hdwy as great-circle distance minus a 5 m vehicle length; on the files the
  identity holds to 1e-9 m wherever both arcs exist, vehicles rebuilt leader-first). Where that is impossible (the
  predecessor has no sample), ``arc`` is continued by integrating the vehicle's own speed (trapezoid) from the
  nearest recorded sample if that is at most ``max_integrate_gap`` (2 s) away; otherwise it stays nan. The source of
  every position is counted in ``Case.meta['arc_sources']``.
* **Missing samples stay missing**: a vehicle's ``time`` vector lacks the samples lost on the radio - no record is
  made for them (``msg_count = round(time/0.1) mod 128`` so the loss shows as a skip, as a receiver would see it).
  A NaN ``vel`` is a missing sample too. **Impossible values** (:mod:`ccc_ros.io.validation`: infinite, ``vel``
  outside 0..70 m/s, |``acc``| > 15 m/s^2, a time that does not increase, a jump of ``arc``) raise DataError naming
  the variable (``vel{2}``) and 1-based sample; with ``skip_bad`` that sample is dropped, like a lost one.
* Ego records: ``vel``, the recorded ``acc`` and ``arc`` of vehicle K at its own sample times.
* Radar to K-1 from ``hdwy_K`` at ``tCom_K`` (``range_rate = vel_{K-1} - vel_K`` at the same instant); at the ego's
  other samples the radar record is ``valid=False`` (no data of the vehicle ahead at that time). K = 1 -> all invalid.
* BSMs of broadcasters J (default: all vehicles ahead of K): speed, acceleration (``acc``), ``road_position = arc``,
  length 5 m (the experiments' own convention). The files carry **no GNSS**: latitude/longitude/heading/elevation
  are nan unless ``synthetic_road="straight"``, which places every vehicle on a straight road from ``origin`` with
  compass heading ``road_heading`` at distance ``arc`` (so the GNSS -> road module sees exactly the recorded gaps).

Truck file (``truck_1.mat``, plain vectors ``t, v, v1, a, a1, h``): vehicle 1 = the human-driven lead car (v1, a1),
vehicle 2 = the automated truck (v, a); ``h`` is taken as the truck's bumper-to-bumper headway (its radar range).
There is no ``arc``: the truck's position is the trapezoid integral of ``v`` from 0, the lead car's is
``arc_truck + h + 5 m`` (5 m car length, as in the platoon files).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from ..j2735 import BRAKES_UNAVAILABLE
from .records import DEFAULT_WIDTH_M, NAN, BsmRecord, Case, DataError, EgoRecord, RadarRecord, choose_broadcasters
from .validation import Rejections, describe_value, reject_jumps, time_order_problems, value_problems

HDWY_LENGTH_M = 5.0
PLATOON_VARS = ("time", "arc", "vel", "acc", "tCom", "hdwy")
TRUCK_VARS = ("t", "v", "v1", "a", "a1", "h")
#: ARC source codes
ARC_RECORDED, ARC_FROM_HEADWAY, ARC_INTEGRATED, ARC_MISSING = 0, 1, 2, 3
ARC_SOURCE_NAMES = {ARC_RECORDED: "recorded", ARC_FROM_HEADWAY: "from_headway", ARC_INTEGRATED: "integrated_speed",
                    ARC_MISSING: "missing"}
#: Where synthetic straight-road positions start (Ann Arbor, MI - arbitrary but on land).
DEFAULT_ORIGIN = (42.2936, -83.7166)


@dataclass
class RoadVehicle:
    index: int                    # 1 = leader
    time: np.ndarray
    arc: np.ndarray               # rebuilt where possible (see arc_source)
    vel: np.ndarray
    acc: np.ndarray
    tcom: np.ndarray              # times with data of this vehicle and its predecessor
    hdwy: np.ndarray              # distance to the predecessor at tcom (minus 5 m)
    arc_source: np.ndarray        # ARC_* code per sample
    encons: np.ndarray | None = None
    sample: np.ndarray | None = None   # 1-based index of each sample in the file's vectors (for messages)


@dataclass
class RoadExperimentFile:
    path: str
    kind: str                     # 'platoon' or 'truck'
    vehicles: dict[int, RoadVehicle] = field(default_factory=dict)
    rejections: Rejections = field(default_factory=Rejections)   # what skip_bad dropped while reading

    @property
    def present(self) -> list[int]:
        return sorted(self.vehicles)

    def vehicle(self, k: int) -> RoadVehicle:
        if k not in self.vehicles:
            raise DataError(f"no vehicle {k} in this file (vehicles 1-{max(self.vehicles)}, 1 = leader)", self.path)
        return self.vehicles[k]


def _vec(x, path, name, k=None) -> np.ndarray:
    try:
        a = np.atleast_1d(np.asarray(x, dtype=float)).ravel()
    except (TypeError, ValueError):
        where = name if k is None else f"{name}{{{k + 1}}}"
        raise DataError(f"variable {where} is not numeric", path) from None
    return a


def match_times(t_from: np.ndarray, t_at: np.ndarray, tol: float = 1e-6) -> np.ndarray:
    """Index into t_from of each t_at (both increasing); -1 where no sample within tol."""
    if len(t_from) == 0:
        return np.full(len(t_at), -1)
    j = np.searchsorted(t_from, t_at)
    j = np.clip(j, 0, len(t_from) - 1)
    jm = np.clip(j - 1, 0, len(t_from) - 1)
    best = np.where(np.abs(t_from[jm] - t_at) < np.abs(t_from[j] - t_at), jm, j)
    return np.where(np.abs(t_from[best] - t_at) <= tol, best, -1)


def _cumtrapz(t, v):
    out = np.zeros(len(t))
    if len(t) > 1:
        out[1:] = np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))
    return out


def _valid_samples(path: str, series: list[tuple[str, np.ndarray, str, bool]], cell: int | None,
                   rejections: Rejections) -> np.ndarray:
    """The mask of the samples of parallel vectors that may be used: ``series`` is ``(variable, values, quantity,
    required)`` with the time vector first. An impossible value (:mod:`ccc_ros.io.validation`) or a time that does
    not increase goes to ``rejections``, named by variable (``vel{2}``) and 1-based sample; its sample is dropped
    from every vector, as the files' own lost samples are absent from them."""
    label = (lambda name: name) if cell is None else (lambda name: f"{name}{{{cell}}}")
    time = series[0][1]
    keep = np.ones(len(time), dtype=bool)
    problems = sorted((i, order, reason) for order, (_, values, quantity, required) in enumerate(series)
                      for i, reason in value_problems(values, quantity, required=required))
    for i, order, reason in problems:
        if keep[i]:
            name, values, quantity, _ = series[order]
            text = f"{describe_value(quantity, float(values[i]))} (at time {float(time[i])!r} s)"
            rejections.reject(DataError(text, path, variable=label(name), sample=i + 1, kind=reason))
            keep[i] = False
    kept = np.flatnonzero(keep)
    for j, reason in time_order_problems(time[kept]):
        i = kept[j]
        latest = float(np.max(time[kept[:j]]))          # what time_order_problems compared with
        rejections.reject(DataError(f"time {float(time[i])!r} s does not increase (previous {latest!r} s)", path,
                                    variable=label(series[0][0]), sample=i + 1, kind=reason))
        keep[i] = False
    return keep


def read_road_experiment(path: str | os.PathLike, max_integrate_gap: float = 2.0,
                         skip_bad: bool = False) -> RoadExperimentFile:
    """Load one road-experiment .mat file (see module doc). Raises :class:`DataError` on format problems and on
    impossible values (``vel`` 0..70 m/s, |``acc``| <= 15 m/s^2, no infinite value, times increasing); with
    ``skip_bad`` such a sample is dropped instead and counted by reason in ``rejections``."""
    path = os.fspath(path)
    rejections = Rejections(skip_bad)
    try:
        from scipy.io import loadmat
        m = loadmat(path, squeeze_me=True)
    except FileNotFoundError:
        raise DataError("cannot open: No such file or directory", path) from None
    except Exception as exc:  # scipy raises ValueError/MatReadError/... for non-MAT data
        raise DataError(f"not a readable MATLAB .mat file ({type(exc).__name__}: {exc})", path) from None
    keys = {k for k in m if not k.startswith("__")}
    if set(TRUCK_VARS) <= keys:
        return _read_truck(path, m, rejections)
    missing = [v for v in PLATOON_VARS if v not in keys]
    if missing:
        raise DataError(f"missing variable(s) {', '.join(missing)} (has: {', '.join(sorted(keys))}); expected a "
                        f"platoon file ({', '.join(PLATOON_VARS)}) or a truck file ({', '.join(TRUCK_VARS)})", path)
    cells = {}
    for v in PLATOON_VARS + ("encons",):
        if v not in m:
            continue
        c = m[v]
        if not (isinstance(c, np.ndarray) and c.dtype == object):
            c = np.array([c], dtype=object) if v != "encons" else None
        cells[v] = c
    n = len(cells["time"])
    for v, c in cells.items():
        if c is not None and len(c) != n:
            raise DataError(f"cell array {v} has {len(c)} entries, time has {n}", path)
    f = RoadExperimentFile(path, "platoon", rejections=rejections)
    for k in range(n):
        t = _vec(cells["time"][k], path, "time", k)
        arrs = {}
        for v in ("arc", "vel", "acc"):
            arrs[v] = _vec(cells[v][k], path, v, k)
            if len(arrs[v]) != len(t):
                raise DataError(f"{v}{{{k + 1}}} has {len(arrs[v])} samples, time{{{k + 1}}} has {len(t)}", path)
        tc = _vec(cells["tCom"][k], path, "tCom", k)
        hd = _vec(cells["hdwy"][k], path, "hdwy", k)
        if len(tc) != len(hd):
            raise DataError(f"tCom{{{k + 1}}} has {len(tc)} samples, hdwy{{{k + 1}}} has {len(hd)}", path)
        keep = _valid_samples(path, [("time", t, "time", True), ("arc", arrs["arc"], "position", False),
                                     ("vel", arrs["vel"], "speed", False), ("acc", arrs["acc"], "accel", False)],
                              k + 1, rejections)
        keep_c = _valid_samples(path, [("tCom", tc, "time", True), ("hdwy", hd, "range", False)], k + 1, rejections)
        t, tc, hd = t[keep], tc[keep_c], hd[keep_c]
        arrs = {v: a[keep] for v, a in arrs.items()}
        enc = None
        if cells.get("encons") is not None:
            enc = _vec(cells["encons"][k], path, "encons", k)
            enc = enc[keep] if len(enc) == len(keep) else enc
        src = np.where(np.isfinite(arrs["arc"]), ARC_RECORDED, ARC_MISSING).astype(np.int8)
        f.vehicles[k + 1] = RoadVehicle(k + 1, t, arrs["arc"].copy(), arrs["vel"], arrs["acc"], tc, hd, src, enc,
                                        np.flatnonzero(keep) + 1)
    # rebuild NaN arcs, leader first
    for k in range(1, n + 1):
        v = f.vehicles[k]
        bad = ~np.isfinite(v.arc)
        if not bad.any():
            continue
        if k > 1:
            p = f.vehicles[k - 1]
            jc = match_times(v.tcom, v.time)         # this vehicle's sample -> its tCom/hdwy entry
            jp = np.full(len(v.time), -1)
            ok = jc >= 0
            jp[ok] = match_times(p.time, v.tcom[jc[ok]])
            use = bad & (jc >= 0) & (jp >= 0)
            if use.any():
                rebuilt = p.arc[jp[use]] - v.hdwy[jc[use]] - HDWY_LENGTH_M
                fin = np.isfinite(rebuilt)
                idx = np.flatnonzero(use)[fin]
                v.arc[idx] = rebuilt[fin]
                v.arc_source[idx] = ARC_FROM_HEADWAY
        _integrate_gaps(v, max_integrate_gap)
    return f


def _integrate_gaps(v: RoadVehicle, max_gap: float) -> None:
    bad = np.flatnonzero(~np.isfinite(v.arc))
    if bad.size == 0:
        return
    good = np.flatnonzero(np.isfinite(v.arc))
    if good.size == 0:
        return
    S = _cumtrapz(v.time, np.where(np.isfinite(v.vel), v.vel, 0.0))
    for i in bad:
        # nearest recorded/rebuilt sample in time
        j = np.searchsorted(good, i)
        cands = [good[x] for x in (j - 1, j) if 0 <= x < good.size]
        g = min(cands, key=lambda c: abs(v.time[c] - v.time[i]))
        if abs(v.time[g] - v.time[i]) > max_gap:
            continue
        lo, hi = min(g, i), max(g, i)
        if not np.all(np.isfinite(v.vel[lo: hi + 1])):
            continue
        v.arc[i] = v.arc[g] + (S[i] - S[g])
        v.arc_source[i] = ARC_INTEGRATED


def _read_truck(path, m, rejections: Rejections) -> RoadExperimentFile:
    """The truck file: its vectors share one time base, so a bad value in any of them drops that sample of all."""
    t = _vec(m["t"], path, "t")
    vals = {k: _vec(m[k], path, k) for k in TRUCK_VARS}
    for k, a in vals.items():
        if len(a) != len(t):
            raise DataError(f"{k} has {len(a)} samples, t has {len(t)}", path)
    keep = _valid_samples(path, [("t", t, "time", True), ("v", vals["v"], "speed", False),
                                 ("v1", vals["v1"], "speed", False), ("a", vals["a"], "accel", False),
                                 ("a1", vals["a1"], "accel", False), ("h", vals["h"], "range", False)], None,
                          rejections)
    t = t[keep]
    vals = {k: a[keep] for k, a in vals.items()}
    sample = np.flatnonzero(keep) + 1
    arc_truck = _cumtrapz(t, np.where(np.isfinite(vals["v"]), vals["v"], 0.0))
    arc_lead = arc_truck + vals["h"] + HDWY_LENGTH_M
    f = RoadExperimentFile(path, "truck", rejections=rejections)
    zero = np.zeros(len(t))
    f.vehicles[1] = RoadVehicle(1, t, arc_lead, vals["v1"], vals["a1"], t.copy(), zero,
                                np.where(np.isfinite(arc_lead), ARC_FROM_HEADWAY, ARC_MISSING).astype(np.int8),
                                sample=sample)
    # the truck-file h is the bumper-to-bumper range itself: stored as hdwy (the platoon convention is the same)
    f.vehicles[2] = RoadVehicle(2, t, arc_truck, vals["v"], vals["a"], t.copy(), vals["h"].copy(),
                                np.full(len(t), ARC_INTEGRATED, np.int8), sample=sample)
    return f


def road_experiment_case(path_or_file, ego: int, broadcasters: list[int] | None = None, *, t0: float = 0.0,
                         length: float = HDWY_LENGTH_M, width: float = DEFAULT_WIDTH_M,
                         synthetic_road: str | None = None, origin: tuple[float, float] = DEFAULT_ORIGIN,
                         road_heading: float = 90.0, skip_bad: bool = False) -> Case:
    """Observer case of vehicle ``ego`` (1 = leader). ``t0`` is added to the files' relative times.

    A sample whose position jumps (along ``arc``, the BSM gate's rule of :mod:`ccc_ros.io.validation`) makes no
    record: it raises DataError naming the variable and sample, or with ``skip_bad`` it is counted by reason in
    ``meta['skipped']`` (with the reader's drops; first messages in ``meta['errors']``)."""
    f = (path_or_file if isinstance(path_or_file, RoadExperimentFile)
         else read_road_experiment(path_or_file, skip_bad=skip_bad))
    rejections = Rejections(skip_bad)
    rejections.absorb(f.rejections.counts, f.rejections.errors)
    ev = f.vehicle(ego)
    broadcasters = choose_broadcasters(f.present, ego, broadcasters, f.path)
    bvs = [f.vehicle(k) for k in broadcasters]
    if synthetic_road not in (None, "straight"):
        raise ValueError(f"synthetic_road must be None or 'straight', not {synthetic_road!r}")
    ego_recs = [EgoRecord(t0 + float(ev.time[i]), float(ev.vel[i]), float(ev.acc[i]), float(ev.arc[i]))
                for i in _plausible_samples(f.path, ev, rejections)]
    if synthetic_road == "straight":
        from ..road.coordinate import LocalFrame
        fr = LocalFrame(*origin)
        ue, un = math.sin(math.radians(road_heading)), math.cos(math.radians(road_heading))
        for r in ego_recs:
            if math.isfinite(r.road_position):
                la, lo, _ = fr.to_geodetic(r.road_position * ue, r.road_position * un, 0.0)
                r.latitude, r.longitude, r.elevation, r.heading = float(la), float(lo), 0.0, road_heading % 360.0
    radar: list[RadarRecord] = []
    pred = f.vehicles.get(ego - 1)
    if pred is not None:
        jc = match_times(ev.tcom, ev.time)
        jp = np.full(len(ev.time), -1)
        ok = jc >= 0
        jp[ok] = match_times(pred.time, ev.tcom[jc[ok]])
    for i in range(len(ev.time)):
        if not math.isfinite(ev.vel[i]):
            continue
        t = t0 + float(ev.time[i])
        if pred is not None and jc[i] >= 0 and jp[i] >= 0:
            rng_ = float(ev.hdwy[jc[i]])
            rr = float(pred.vel[jp[i]] - ev.vel[i])
            if math.isfinite(rng_) and math.isfinite(rr) and rng_ >= 0:
                radar.append(RadarRecord(t, rng_, rr, True))
                continue
        radar.append(RadarRecord(t, NAN, NAN, False))
    frame = None
    if synthetic_road == "straight":
        from ..road.coordinate import LocalFrame
        frame = LocalFrame(*origin)
        ue, un = math.sin(math.radians(road_heading)), math.cos(math.radians(road_heading))
    bsm: list[BsmRecord] = []
    for bv in bvs:
        if frame is not None:
            lat, lon, _ = frame.to_geodetic(bv.arc * ue, bv.arc * un, 0.0)
            hd, yr, el = road_heading % 360.0, 0.0, 0.0
        for i in _plausible_samples(f.path, bv, rejections):
            tg = t0 + float(bv.time[i])
            mc = int(round(bv.time[i] / 0.1)) % 128
            sm = int(round((tg % 60.0) * 1000.0)) % 60000
            if frame is not None and math.isfinite(bv.arc[i]):
                la, lo, h, y, e = float(lat[i]), float(lon[i]), hd, yr, el
            else:
                la = lo = h = y = e = NAN
            bsm.append(BsmRecord(tg, bv.index, mc, sm, la, lo, e, float(bv.vel[i]), h, float(bv.acc[i]), y,
                                 length, width, BRAKES_UNAVAILABLE, float(bv.arc[i])))
    bsm.sort(key=lambda r: (r.t_gen, r.temporary_id))
    srcs = {}
    for k in [ego] + broadcasters:
        v = f.vehicles[k]
        srcs[k] = {name: int((v.arc_source == code).sum()) for code, name in ARC_SOURCE_NAMES.items()}
    meta = {"source": "road_experiment", "file": f.path, "kind": f.kind, "ego": ego, "broadcasters": broadcasters,
            "t0": t0, "length_default": length, "arc_sources": srcs, "synthetic_road": synthetic_road,
            "radar_invalid": int(sum(not r.valid for r in radar)),
            "samples": {k: int(len(f.vehicles[k].time)) for k in [ego] + broadcasters},
            "skipped": dict(rejections.counts), "errors": rejections.errors}
    return Case(ego_recs, radar, bsm, meta)


def _plausible_samples(path: str, v: RoadVehicle, rejections: Rejections) -> np.ndarray:
    """Indices of the samples of ``v`` that become records: a speed (no speed, no record) and no position jump along
    ``arc`` (recorded or rebuilt); a jump goes to ``rejections`` named by ``arc{k}`` and the file's sample."""
    idx = np.flatnonzero(np.isfinite(v.vel))
    nan = np.full(len(idx), NAN)                  # no GNSS in these files: the jump is judged along the road
    sample = v.sample if v.sample is not None else np.arange(len(v.time)) + 1
    keep = reject_jumps(v.time[idx], v.vel[idx], v.arc[idx], nan, nan,
                        lambda j, text: DataError(text, path, variable=f"arc{{{v.index}}}",
                                                  sample=int(sample[idx[j]]), kind="position_jump"), rejections)
    return idx[keep]
