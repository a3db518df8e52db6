"""Real V2V / platoon logs -> rosbag2 bags, without rclpy: records (:mod:`ccc_ros.io`) -> messages -> bag.

* :func:`import_spmd`: UMTRI Safety Pilot BSM CSV files -> one ``ccc_msgs/BasicSafetyMessage`` per row on /v2x/bsm.
* :func:`import_openacc`: an OpenACC platoon CSV, observer K -> /vehicle/state (K's own speed/acceleration),
  /radar/lead (to K-1 from IVS{K-1}) and /v2x/bsm (the broadcasters, from their GNSS).
* :func:`import_road_experiment`: a ccc road-experiment .mat, observer K -> the same three topics.

Conventions (docs/bags.md):

* **message time = log time**: every message is written with ``log_time = publish_time = header.stamp``. For a BSM
  the stamp (reception time) is the generation time (the logs carry no separate reception time), so the
  message's ``generation_time`` equals its ``header.stamp``. Times are rounded to the microsecond (SPMD's Gentime
  resolution; float seconds since 1970 carry no finer digits).
* messages are written in log-time order; for equal times /vehicle/state, then /radar/lead, then /v2x/bsm (by
  temporary id). The QoS offered in the metadata is the topic contract's (:mod:`ccc_ros.topics`): /v2x/bsm best effort
  depth 200, /vehicle/state and /radar/lead reliable depth 1000 - so ``ccc bag play`` republishes them the same way.
* quantities a source does not have are NaN (VehicleState engine_speed/engine_torque/brake_force/grade, gear 0 =
  unknown), never invented; a BSM field no file carries is J2735's "unavailable" (NaN, or the enumeration's code:
  brakes 0x10, transmission 7...; docs/bsm.md), and SPMD's Ay/Az/PathCount/RadiusOfCurve/Confidence are kept;
  BSMs are unsigned (empty certificate/signature).
* ``road_position``: along-road position from :class:`ccc_ros.road.AlongRoadTracker` where GNSS exists (the
  reference point is documented per source below and in docs/bags.md).
* every sample is checked against the physical limits and rules of :mod:`ccc_ros.io.validation` (finite, speed
  0..70 m/s, |acceleration| <= 15 m/s^2, latitude/longitude in range, no position jump, no duplicate, no extra or
  missing field) - the ones the BSM gate applies, so a bag holds nothing the gate rejects for them. An impossible
  sample is an error, or with ``skip_bad`` it is dropped and counted by reason in ``ImportResult.skipped``.
  Exception: a jump of the tracker's road_position (derived here, not in the file) where the file's GNSS fixes do
  not jump is always dropped and counted as ``derived_position_jump``; ``ImportResult.notes`` says so.
* any failure (bad input, unknown type, value out of a field's range) raises :class:`BagImportError` naming the file
  (and line/column or variable/sample where known) and removes the partly written bag (``BagWriter.abort``).
"""
from __future__ import annotations

import math
import os
import time
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Iterable, Sequence

import numpy as np

from .. import topics
from ..io.records import BsmRecord, Case, DataError, EgoRecord, RadarRecord
from ..io.validation import Rejections, reject_jumps
from .types import typestore
from ..topics import TOPIC_BSM, TOPIC_RADAR, TOPIC_STATE
from .writer import BagError, BagWriter, qos_dict

# a recording is one truck's: the single (un-namespaced) truck's topics of the contract
BSM_TYPE = topics.TYPES[topics.BSM]
STATE_TYPE = topics.TYPES[topics.STATE]
RADAR_TYPE = topics.TYPES[topics.RADAR]
# the topic contract's QoS, written as the offered QoS of each imported topic
QOS = {t: [qos_dict(spec.reliability, spec.durability, spec.history, spec.depth)]
       for t, spec in ((t, topics.publisher_qos(t)) for t in (TOPIC_BSM, TOPIC_STATE, TOPIC_RADAR))}
_TOPIC_ORDER = {TOPIC_STATE: 0, TOPIC_RADAR: 1, TOPIC_BSM: 2}
NAN = float("nan")


class BagImportError(BagError):
    """An import that failed; the message names the file (line/column where known). No bag is left behind."""


@dataclass
class ImportResult:
    """What an import wrote."""

    bag: str
    counts: dict[str, int] = field(default_factory=dict)
    start_ns: int = 0
    end_ns: int = 0
    rows: int = 0                 # input rows / samples turned into messages
    skipped: dict[str, int] = field(default_factory=dict)   # samples dropped by skip_bad, per reason
    filtered: int = 0             # rows excluded by a filter
    road_position: dict = field(default_factory=dict)   # messages with / without a road_position, per topic
    errors: list[str] = field(default_factory=list)
    seconds: float = 0.0
    notes: list[str] = field(default_factory=list)   # one line each for stderr (derived values dropped)

    def note_derived(self) -> None:
        """Add the note of the samples dropped for a jump of the tracker's road_position (if any)."""
        from ..io.validation import DERIVED_JUMP
        n = self.skipped.get(DERIVED_JUMP, 0)
        if n:
            self.notes.append(f"dropped {n} sample(s) whose road_position jumps ({DERIVED_JUMP}): that value is "
                              "the along-road tracker's estimate from the GNSS fixes, not the file's; the fixes "
                              "do not jump and the BSM gate would reject these samples too")

    def as_dict(self) -> dict:
        return {"bag": self.bag, "messages": self.counts, "start_s": self.start_ns / 1e9, "end_s": self.end_ns / 1e9,
                "rows": self.rows, "skipped": self.skipped, "filtered": self.filtered,
                "road_position": self.road_position, "errors": self.errors, "seconds": round(self.seconds, 3)}


# ---- records -> messages ---------------------------------------------------------------------------------------
def time_ns(t: float) -> int:
    """Integer nanoseconds of a time in seconds, rounded to the microsecond (see the module doc)."""
    if not math.isfinite(t):
        raise ValueError(f"time {t} is not finite")
    return int(round(t * 1e6)) * 1000


def _stamp(ns: int):
    T = typestore().types["builtin_interfaces/msg/Time"]
    return T(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _header(ns: int, frame_id: str):
    H = typestore().types["std_msgs/msg/Header"]
    return H(stamp=_stamp(ns), frame_id=frame_id)


_EMPTY = np.zeros(0, dtype=np.uint8)


def _extension(r: BsmRecord) -> tuple:
    """The message fields after road_position of a record, in message order (the logs carry no path history
    points, so path_history is empty; path_history_count keeps a logged count)."""
    return (float(r.semi_major_accuracy), float(r.semi_minor_accuracy), float(r.semi_major_orientation),
            int(r.transmission_state), float(r.steering_wheel_angle), float(r.accel_lat), float(r.accel_vert),
            int(r.traction_control), int(r.abs_status), int(r.stability_control), int(r.brake_boost),
            int(r.auxiliary_brakes), int(r.path_count), float(r.radius_of_curve), float(r.confidence),
            int(r.vehicle_class), float(r.mass), float(r.height))


_EXT_NAMES = ("semi_major_accuracy", "semi_minor_accuracy", "semi_major_orientation", "transmission_state",
              "steering_wheel_angle", "accel_lat", "accel_vert", "traction_control", "abs_status",
              "stability_control", "brake_boost", "auxiliary_brakes", "path_history_count", "radius_of_curvature",
              "path_confidence", "vehicle_class", "mass", "height")


def bsm_message(r: BsmRecord, frame_id: str = ""):
    """A BasicSafetyMessage (rosbags object) of a record; stamp = generation time."""
    ns = time_ns(r.t_gen)
    B = typestore().types[BSM_TYPE]
    heading = r.heading % 360.0 if math.isfinite(r.heading) else NAN
    return B(header=_header(ns, frame_id), generation_time=_stamp(ns), temporary_id=int(r.temporary_id),
             msg_count=int(r.msg_count), sec_mark=int(r.sec_mark), latitude=float(r.latitude),
             longitude=float(r.longitude), elevation=float(r.elevation), speed=float(r.speed), heading=heading,
             accel_long=float(r.accel_long), yaw_rate=float(r.yaw_rate), length=float(r.length),
             width=float(r.width), brake_status=int(r.brake_status), road_position=float(r.road_position),
             path_history=[], **dict(zip(_EXT_NAMES, _extension(r))), certificate=_EMPTY, signature=_EMPTY)


def state_message(r: EgoRecord, frame_id: str = ""):
    """A VehicleState of an ego record (position = road_position; what the logs lack is NaN, gear 0)."""
    V = typestore().types[STATE_TYPE]
    return V(header=_header(time_ns(r.t), frame_id), position=float(r.road_position), speed=float(r.speed),
             acceleration=float(r.accel), gear=0, engine_speed=NAN, engine_torque=NAN, brake_force=NAN, grade=NAN)


def radar_message(r: RadarRecord, frame_id: str = "radar"):
    """A RadarTrack (range/range_rate NaN when not valid)."""
    R = typestore().types[RADAR_TYPE]
    return R(header=_header(time_ns(r.t), frame_id), range=float(r.range) if r.valid else NAN,
             range_rate=float(r.range_rate) if r.valid else NAN, valid=bool(r.valid))


def _check_ranges(r: BsmRecord) -> str | None:
    if not 0 <= int(r.temporary_id) <= 0xFFFFFFFF:
        return f"TxDevice/temporary id {r.temporary_id} outside the 4-octet range 0..4294967295"
    if not 0 <= int(r.msg_count) <= 255:
        return f"MsgCount {r.msg_count} outside 0..255"
    if not 0 <= int(r.sec_mark) <= 65535:
        return f"DSecond {r.sec_mark} outside 0..65535"
    return None


@dataclass(slots=True)
class PendingBsm:
    """A BSM record waiting to be serialised (see :func:`encode_bsm`), with its receiver frame id."""

    rec: BsmRecord
    frame_id: str

    @property
    def temporary_id(self) -> int:
        return self.rec.temporary_id

    @property
    def road_position(self) -> float:
        return self.rec.road_position


_CDR_LE = b"\x00\x01\x00\x00"


def bsm_cdr(r: BsmRecord, frame_id: str = "") -> bytes:
    """The CDR (little endian) of :func:`bsm_message` ``(r, frame_id)`` packed directly (≈ 10x faster than
    building the rosbags object and serialising it; :func:`encode_bsm` checks it against rosbags once)."""
    ns = time_ns(r.t_gen)
    sec, nsec = divmod(ns, 1_000_000_000)
    fid = frame_id.encode() + b"\0"
    out = bytearray(_CDR_LE)
    out += _pack("<iII", sec, nsec, len(fid))
    out += fid
    out += b"\0" * (-(len(out) - 4) % 4)
    out += _pack("<iIIB", sec, nsec, int(r.temporary_id), int(r.msg_count))
    out += b"\0" * (-(len(out) - 4) % 2)
    out += _pack("<H", int(r.sec_mark))
    out += b"\0" * (-(len(out) - 4) % 8)
    heading = r.heading % 360.0 if math.isfinite(r.heading) else NAN
    out += _pack("<9dB", r.latitude, r.longitude, r.elevation, r.speed, heading, r.accel_long, r.yaw_rate,
                 r.length, r.width, int(r.brake_status))
    out += b"\0" * (-(len(out) - 4) % 8)
    (semi_major, semi_minor, orientation, transmission, steering, accel_lat, accel_vert, traction, abs_, stability,
     boost, aux, path_count, radius, confidence, vehicle_class, mass, height) = _extension(r)
    out += _pack("<4dB", r.road_position, semi_major, semi_minor, orientation, transmission)
    out += b"\0" * (-(len(out) - 4) % 8)
    out += _pack("<3d5B", steering, accel_lat, accel_vert, traction, abs_, stability, boost, aux)
    out += b"\0" * (-(len(out) - 4) % 4)
    out += _pack("<Ii", 0, path_count)               # empty path_history, its count
    out += b"\0" * (-(len(out) - 4) % 8)
    out += _pack("<2dB", radius, confidence, vehicle_class)
    out += b"\0" * (-(len(out) - 4) % 8)
    out += _pack("<2dII", mass, height, 0, 0)        # ..., empty certificate, empty signature
    return bytes(out)


def _pack(fmt, *values):
    import struct
    return struct.pack(fmt, *values)


_FAST_BSM: bool | None = None


def _fast_bsm_ok() -> bool:
    """True when :func:`bsm_cdr` gives exactly rosbags' bytes (checked once on a few records)."""
    global _FAST_BSM
    if _FAST_BSM is None:
        store = typestore()
        samples = [BsmRecord(1350302459.5, 101, 17, 59500, 42.28, -83.74, 250.5, 12.5, 90.25, 0.1, 0.5),
                   BsmRecord(1.25, 4294967295, 127, 65535, NAN, NAN, NAN, 0.0, 359.9, -3.0, NAN, 4.8, 1.9, 3, 12.5),
                   BsmRecord(2.5, 7, 3, 2500, 42.0, -83.0, 1.0, 5.0, 10.0, 0.5, 1.0, 4.8, 1.9, 0x10, 3.0, 0.25,
                             9.81, 30, 500, 9101, 5, 3276.7, 95.0, 1.5, 0.75, 45.0, 2, -30.0, 1, 2, 3, 1, 2, 25,
                             15876.0, 3.9)]
        try:
            _FAST_BSM = all(bsm_cdr(r, f) == bytes(store.serialize_cdr(bsm_message(r, f), BSM_TYPE))
                            for r in samples for f in ("", "a", "rx30", "vehicle12", "abcdefgh"))
        except Exception:  # noqa: BLE001 - any doubt: use rosbags
            _FAST_BSM = False
    return _FAST_BSM


def encode_bsm(r: BsmRecord, frame_id: str = "") -> bytes:
    """CDR bytes of the BSM of ``r`` (fast packer when it matches rosbags, else rosbags)."""
    if _fast_bsm_ok():
        return bsm_cdr(r, frame_id)
    return bytes(typestore().serialize_cdr(bsm_message(r, frame_id), BSM_TYPE))


# ---- writing ---------------------------------------------------------------------------------------------------
PROGRESS_EVERY = 2000   # messages between two progress calls of write_messages (the bulk of an import's time)


def write_messages(out: str | Path, items: Iterable[tuple[str, int, object]], source: str,
                   progress: Callable[[int, int], None] | None = None) -> ImportResult:
    """Write ``(topic, log_time_ns, message)`` (any order; sorted here) to a new bag; abort on any error.

    ``message`` is a rosbags message object or a :class:`PendingBsm` (serialised by :func:`encode_bsm`).
    ``progress(written, total)`` is called every PROGRESS_EVERY messages and at the end."""
    t0 = time.perf_counter()
    store = typestore()
    types = {TOPIC_BSM: BSM_TYPE, TOPIC_STATE: STATE_TYPE, TOPIC_RADAR: RADAR_TYPE}
    rows = sorted(items, key=lambda x: (x[1], _TOPIC_ORDER.get(x[0], 9), getattr(x[2], "temporary_id", 0)))
    if not rows:
        raise BagImportError(f"{source}: nothing to import (no message survived reading and filtering)")
    writer = BagWriter(out)
    try:
        for topic in sorted({r[0] for r in rows}, key=lambda t: _TOPIC_ORDER.get(t, 9)):
            writer.add_topic(topic, types[topic], QOS[topic])
        res = ImportResult(str(out))
        for k, (topic, ns, msg) in enumerate(rows):
            if progress is not None and k % PROGRESS_EVERY == 0:
                progress(k, len(rows))
            try:
                if isinstance(msg, PendingBsm):
                    data = encode_bsm(msg.rec, msg.frame_id)
                else:
                    data = store.serialize_cdr(msg, types[topic])
            except Exception as exc:  # noqa: BLE001 - a value that does not fit its field
                raise BagImportError(f"{source}: cannot serialise a {types[topic]} at t={ns / 1e9:.6f} s ({exc})") \
                    from None
            writer.write(topic, ns, data)
        writer.close()
        if progress is not None:
            progress(len(rows), len(rows))
    except BaseException:
        writer.abort()
        raise
    res.counts = {t: i["count"] for t, i in writer.topics.items()}
    res.start_ns, res.end_ns = writer.t_min or 0, writer.t_max or 0
    for topic, _, msg in rows:
        rp = getattr(msg, "road_position", getattr(msg, "position", None))
        if rp is not None and topic != TOPIC_RADAR:
            c = res.road_position.setdefault(topic, {"known": 0, "nan": 0})
            c["known" if math.isfinite(rp) else "nan"] += 1
    res.seconds = time.perf_counter() - t0
    return res


def case_messages(case: Case, frame_id: str) -> list[tuple[str, int, object]]:
    """The messages of an observer case: ego state, radar, BSMs."""
    out: list[tuple[str, int, object]] = []
    for r in case.ego:
        m = state_message(r, frame_id)
        out.append((TOPIC_STATE, time_ns(r.t), m))
    for r in case.radar:
        out.append((TOPIC_RADAR, time_ns(r.t), radar_message(r)))
    for r in case.bsm:
        bad = _check_ranges(r)
        if bad:
            raise BagImportError(f"{case.meta.get('file', '?')}: vehicle {r.temporary_id}: {bad}")
        out.append((TOPIC_BSM, time_ns(r.t_gen), PendingBsm(r, frame_id)))
    return out


def _guard_out(out: str | Path) -> None:
    """The output must be a new or empty folder: a failed import removes it (BagWriter.abort)."""
    out = Path(out)
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise BagImportError(f"{out}: exists and is not an empty folder; choose another --out")


def _data_error(exc: DataError) -> BagImportError:
    return BagImportError(str(exc))


# ---- SPMD ------------------------------------------------------------------------------------------------------
def spmd_road_positions(records: list[BsmRecord], ego_tx: int | None = None) -> dict:
    """Fill ``road_position`` of SPMD records in place where the receiver's own BSMs are in the file.

    Per trip (RxDevice, FileId), the ego is ``ego_tx`` if given, else the TxDevice equal to the RxDevice (a host
    vehicle's own transmissions, as SPMD logs them) - if there is none the trip's records stay NaN. The ego's
    road_position is its odometer along its own GNSS trail (0 at its first fix of the trip); a sender's is that
    odometer + the along-road gap from :class:`AlongRoadTracker` at the sender's generation time (the tracker's
    reference point is the GNSS antenna of each vehicle: no lever arm is known for SPMD).
    Returns per trip the ego used (or None).
    """
    from ..road.coordinate import AlongRoadTracker
    trips: dict[tuple[int, int], list[BsmRecord]] = {}
    for r in records:
        trips.setdefault((r.rx_device, r.file_id), []).append(r)
    used = {}
    for (rx, fid), recs in trips.items():
        ego = ego_tx if ego_tx is not None else (rx if any(r.temporary_id == rx for r in recs) else None)
        used[f"{rx}/{fid}"] = ego
        if ego is None or not any(r.temporary_id == ego for r in recs):
            continue
        tr = AlongRoadTracker()
        for r in recs:  # time order (read_spmd sorts)
            if r.temporary_id == ego:
                tr.update_ego(r.t_gen, r.latitude, r.longitude, r.speed)
                r.road_position = tr.ego_odometer if tr.ego.head is not None else NAN
            else:
                tr.update_sender(r.temporary_id, r.t_gen, r.latitude, r.longitude, r.speed)
                if tr.ego.head is not None:
                    g = tr.estimate(r.temporary_id, r.t_gen).gap
                    r.road_position = tr.ego_odometer + g if math.isfinite(g) else NAN
    return used


def spmd_without_jumps(records: list[BsmRecord], origins: list[tuple[str, int]],
                       rejections: Rejections) -> list[BsmRecord]:
    """The records (time order) without the position jumps of a sender as one receiver logged it (along
    road_position where known, else GNSS: the gate's rule); each jump goes to ``rejections`` by file and line."""
    by_link: dict[tuple[int, int], list[int]] = {}
    for i, r in enumerate(records):
        by_link.setdefault((r.rx_device, r.temporary_id), []).append(i)
    drop = set()
    for idx in by_link.values():
        recs = [records[i] for i in idx]
        cols = [np.array([getattr(r, a) for r in recs], dtype=float)
                for a in ("t_gen", "speed", "road_position", "latitude", "longitude")]
        keep = reject_jumps(*cols, lambda j, text: DataError(text, origins[idx[j]][0], origins[idx[j]][1],
                                                              "Latitude/Longitude", kind="position_jump"),
                            rejections, road_derived=True)
        drop.update(idx[j] for j in np.flatnonzero(~keep))
    return [r for i, r in enumerate(records) if i not in drop] if drop else records


def import_spmd(paths: Sequence[str | os.PathLike], out: str | Path, rx_device: int | Sequence[int] | None = None,
                file_id: int | Sequence[int] | None = None, skip_bad: bool = False,
                ego_tx: int | None = None, progress: Callable[[int, int], None] | None = None) -> ImportResult:
    """SPMD CSV file(s) -> bag at ``out`` (see :func:`spmd_road_positions` for road_position); ``progress``:
    :func:`write_messages`."""
    from ..io.spmd import read_spmd
    t0 = time.perf_counter()
    _guard_out(out)
    try:
        records, stats = read_spmd(list(paths), rx_device=rx_device, file_id=file_id, skip_bad=skip_bad)
    except DataError as exc:
        raise _data_error(exc) from None
    for r in records:
        bad = _check_ranges(r)
        if bad:
            raise BagImportError(f"{', '.join(stats.files)}: {bad}")
    egos = spmd_road_positions(records, ego_tx)
    rejections = Rejections(skip_bad)
    rejections.absorb(stats.skipped, stats.errors)
    try:
        records = spmd_without_jumps(records, stats.origins, rejections)
    except DataError as exc:
        raise _data_error(exc) from None
    items = [(TOPIC_BSM, time_ns(r.t_gen), PendingBsm(r, f"rx{r.rx_device}")) for r in records]
    res = write_messages(out, items, ", ".join(stats.files), progress)
    res.rows, res.filtered = len(records), stats.rows_filtered
    res.skipped, res.errors = dict(rejections.counts), rejections.errors
    res.road_position["ego_per_trip"] = egos
    res.road_position["per_tx"] = dict(Counter(r.temporary_id for r in records))
    res.note_derived()
    res.seconds = time.perf_counter() - t0
    return res


# ---- OpenACC and road experiments ------------------------------------------------------------------------------
def import_openacc(path: str | os.PathLike, out: str | Path, ego: int,
                   broadcasters: Sequence[int] | None = None, skip_bad: bool = False,
                   progress: Callable[[int, int], None] | None = None) -> ImportResult:
    """OpenACC CSV, observer ``ego`` -> bag. road_position: the ego's odometer along its own GNSS trail (0 at its
    first fix; /vehicle/state position) and, for a BSM, that + the tracker's along-road gap (GNSS antenna to GNSS
    antenna; the same reference as the IVS-based validation in docs/road_coordinate.md)."""
    from ..io.openacc import openacc_case
    return _import_case(path, out, ego, lambda b: openacc_case(path, ego=ego, broadcasters=b, along_road=True,
                                                               skip_bad=skip_bad), broadcasters, progress)


def _import_case(path, out, ego: int, build, broadcasters, progress=None) -> ImportResult:
    """Build an observer case with ``build(broadcasters)`` and write it as a bag (timed, errors named)."""
    t0 = time.perf_counter()
    _guard_out(out)
    try:
        case = build(list(broadcasters) if broadcasters is not None else None)
    except DataError as exc:
        raise _data_error(exc) from None
    res = write_messages(out, case_messages(case, f"vehicle{ego}"), os.fspath(path), progress)
    res.rows = len(case.ego)
    res.skipped, res.errors = case.meta["skipped"], case.meta["errors"]
    res.note_derived()
    res.seconds = time.perf_counter() - t0
    return res


def import_road_experiment(path: str | os.PathLike, out: str | Path, ego: int,
                           broadcasters: Sequence[int] | None = None, skip_bad: bool = False,
                           progress: Callable[[int, int], None] | None = None) -> ImportResult:
    """Road-experiment .mat, observer ``ego`` (1 = leader) -> bag. road_position = the file's ``arc`` (rebuilt from
    the headways where NaN; see :mod:`ccc_ros.io.road_experiment`); the files have no GNSS, so latitude/longitude/
    heading are NaN and the tracker is not used."""
    from ..io.road_experiment import road_experiment_case
    return _import_case(path, out, ego, lambda b: road_experiment_case(path, ego=ego, broadcasters=b,
                                                                       skip_bad=skip_bad), broadcasters, progress)
