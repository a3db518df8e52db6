"""What a vehicle can physically do: the one set of limits and checks shared by the log importers and the BSM gate.

The readers of :mod:`ccc_ros.io`, the bag importers (:mod:`ccc_ros.bag.importers`) and the runtime gate
(:class:`ccc_ros.security.validation.BsmValidator`) all judge samples with the functions here, so a bag never holds
a sample that the gate would reject for one of these reasons, and the two cannot drift apart.

* **finite values**: NaN only where a source marks a value as missing or unknown; infinity never.
* **physical ranges** (:class:`PhysicalLimits`): speed 0..70 m/s, |acceleration| <= 15 m/s^2, latitude -90..90 deg,
  longitude -180..180 deg, length 0..30 m, width 0..4 m.
* **position jumps** (:func:`jump_excess`): between two samples of one vehicle, the distance moved (along the road
  when both have a road_position, else over the ground when both have a GNSS fix) may differ from what the two
  speeds explain by at most 5 m (GNSS noise) + 50 % of that distance (speed error) + the 1/2 a_max dt^2 an
  acceleration adds.
* **time order**: a second sample of one sender at the same time is a ``duplicate``; an earlier one ``out_of_order``.
* **layout**: a row with more or fewer fields than its header is a ``field_count`` error; trailing blank fields
  are an export artefact (a trailing comma) and do not count.

An importer either raises the :class:`~ccc_ros.io.records.DataError` that names the file, line (or variable and
sample), column and value, or - with ``skip_bad`` - drops the sample and counts it by reason (:class:`Rejections`).
The reasons are the keys of those counts and of the gate's rejections: ``non_finite_<quantity>``, ``speed_range``,
``accel_range``, ``position_range``, ``length_range``, ``width_range``, ``position_jump``, ``duplicate``,
``out_of_order``, ``field_count``, ``bad_value``.

One exception: a jump of a value the importer derived itself - the along-road tracker's road_position of OpenACC
and SPMD, estimated from the file's GNSS - while the file's own fixes of those samples do not jump is not the
file's fault. Such a sample is always dropped (the gate would reject it too) and counted as
``derived_position_jump``, never raised (:func:`reject_jumps` with ``road_derived``). A jump in a value the file
holds (road-experiment ``arc``, GNSS fixes) stays an error unless ``skip_bad``.
"""
from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .records import DataError

EARTH_RADIUS_M = 6_371_000.0
DERIVED_JUMP = "derived_position_jump"   # a jump of a value we derived (the tracker's road_position), not the file's


@dataclass(frozen=True)
class PhysicalLimits:
    """Bounds no real road vehicle exceeds (the gate's :class:`ValidationLimits` extends these)."""

    max_speed: float = 70.0      # m/s (252 km/h), above any vehicle on a public road
    max_accel: float = 15.0      # m/s^2 (1.5 g), above what tyres transmit in braking or traction
    max_length: float = 30.0     # m, a long truck combination
    max_width: float = 4.0       # m, an oversize load
    jump_margin: float = 5.0     # m of position noise (GNSS) between two samples
    jump_factor: float = 1.5     # moved distance may be off by 50 % of what the speeds explain


LIMITS = PhysicalLimits()


@dataclass(frozen=True)
class Bound:
    """The physically possible values of one quantity and the reason a value outside them is rejected with."""

    reason: str
    low: float
    high: float
    unit: str
    low_open: bool = False       # True: the low end itself is impossible (a length of 0 m)

    def holds(self, value):
        """True where ``value`` (a number or an array) is inside the bound; False for NaN."""
        above = value > self.low if self.low_open else value >= self.low
        return above & (value <= self.high)

    def text(self) -> str:
        """The bound as a reader sees it, e.g. ``0..70 m/s``."""
        return f"{'(' if self.low_open else ''}{self.low:g}..{self.high:g} {self.unit}".rstrip()


def bound(quantity: str, limits: PhysicalLimits = LIMITS) -> Bound | None:
    """The physical bound of ``quantity`` (speed, accel, latitude, longitude, length, width); None for a quantity
    that only has to be finite (position, elevation, range, time, heading, yaw_rate...)."""
    return {"speed": Bound("speed_range", 0.0, limits.max_speed, "m/s"),
            "accel": Bound("accel_range", -limits.max_accel, limits.max_accel, "m/s²"),
            "latitude": Bound("position_range", -90.0, 90.0, "deg"),
            "longitude": Bound("position_range", -180.0, 180.0, "deg"),
            "length": Bound("length_range", 0.0, limits.max_length, "m", low_open=True),
            "width": Bound("width_range", 0.0, limits.max_width, "m", low_open=True)}.get(quantity)


def range_reason(quantity: str, value: float, limits: PhysicalLimits = LIMITS) -> str | None:
    """The reason a finite ``value`` of ``quantity`` is impossible (e.g. ``speed_range``), or None."""
    b = bound(quantity, limits)
    return None if b is None or b.holds(value) else b.reason


def value_problems(values: np.ndarray, quantity: str, limits: PhysicalLimits = LIMITS,
                   required: bool = False) -> list[tuple[int, str]]:
    """``(index, reason)`` of every impossible value in ``values``: not finite (``non_finite_<quantity>``) or outside
    the quantity's bound. NaN is a missing value, not a problem - the sources mark gaps that way - unless
    ``required`` (a sample's time: without it the sample cannot be placed)."""
    v = np.asarray(values, dtype=float)
    b = bound(quantity, limits)
    finite = np.isfinite(v)
    with np.errstate(invalid="ignore"):
        bad = (~finite if required else np.isinf(v)) | (finite & ~b.holds(v) if b is not None else False)
    return [(int(i), b.reason if finite[i] else f"non_finite_{quantity}") for i in np.flatnonzero(bad)]


def describe_value(quantity: str, value: float, limits: PhysicalLimits = LIMITS) -> str:
    """Why ``value`` is not a possible ``quantity``, for an error message (names the value and the bound)."""
    if not np.isfinite(value):
        return f"{quantity} {value!r} is not a finite number"
    return f"{quantity} {value!r} is outside the physical range {bound(quantity, limits).text()}"


def time_order_problems(t: np.ndarray) -> list[tuple[int, str]]:
    """``(index, reason)`` of the samples of one sender that do not come after every sample before them:
    ``duplicate`` (the same time again) or ``out_of_order`` (earlier). Dropping exactly these leaves a strictly
    increasing series (each is compared with the latest time kept so far, which is the running maximum)."""
    t = np.asarray(t, dtype=float)
    if len(t) < 2:
        return []
    latest = np.maximum.accumulate(t)[:-1]
    bad = np.flatnonzero(t[1:] <= latest) + 1
    return [(int(i), "duplicate" if t[i] == latest[i - 1] else "out_of_order") for i in bad]


def field_count_problem(row: Sequence[str], names: Sequence[str]) -> tuple[str, str] | None:
    """``(message, column)`` when a CSV row has more or fewer fields than ``names`` (its header, or the documented
    columns), else None. The column is the first missing one's name, or the 1-based index of the first extra
    field (which has no name); the message shows the extra values."""
    n = len(row)
    while n > len(names) and not row[n - 1].strip():
        n -= 1                            # trailing blank fields: a trailing comma, no data
    if n == len(names):
        return None
    if n < len(names):
        return (f"expected {len(names)} fields, found {n}: missing {', '.join(names[n:])}", names[n])
    extra = ", ".join(repr(c) for c in row[len(names):n])
    return f"expected {len(names)} fields, found {n}: extra field(s) {extra}", str(len(names) + 1)


# ---- position jumps --------------------------------------------------------------------------------------------
def ground_distance(lat1, lon1, lat2, lon2):
    """Great-circle distance [m] between fixes in degrees (numbers or arrays; NaN where a fix is missing)."""
    p1, p2 = np.radians(lat1), np.radians(lat2)
    a = np.sin((p2 - p1) / 2) ** 2 + np.cos(p1) * np.cos(p2) * np.sin(np.radians(np.subtract(lon2, lon1)) / 2) ** 2
    return 2 * EARTH_RADIUS_M * np.arcsin(np.minimum(1.0, np.sqrt(a)))


def moved_distance(road0, lat0, lon0, road1, lat1, lon1):
    """How far a vehicle moved between two samples: along the road when both have a road_position (the frame the
    receivers use), else over the ground between the GNSS fixes; NaN when neither is known (nothing to check)."""
    with np.errstate(invalid="ignore"):
        along = np.abs(np.subtract(road1, road0))
        return np.where(np.isfinite(along), along, ground_distance(lat0, lon0, lat1, lon1))


def jump_excess(moved, speed0, speed1, dt, limits: PhysicalLimits = LIMITS):
    """Metres by which ``moved`` in ``dt`` exceeds what the two speeds explain plus the allowance (GNSS noise, speed
    error, acceleration); > 0 is a jump no vehicle makes. NaN where ``moved`` is NaN."""
    explained = 0.5 * (speed0 + speed1) * dt
    allowed = limits.jump_margin + (limits.jump_factor - 1.0) * explained + 0.5 * limits.max_accel * dt * dt
    return np.abs(moved - explained) - allowed


def position_jumps(t, speed, road, lat, lon, limits: PhysicalLimits = LIMITS) -> list[tuple[int, int]]:
    """``(index, reference)`` of the samples of ONE vehicle (strictly increasing ``t``, finite speeds) that jump from
    the latest sample kept before them - the gate's rule, which never takes a rejected sample as the reference."""
    t, speed, road, lat, lon = (np.asarray(a, dtype=float) for a in (t, speed, road, lat, lon))
    if len(t) < 2:
        return []
    # every consecutive pair plausible: nothing is dropped, so each sample's reference is the one before it
    step = jump_excess(moved_distance(road[:-1], lat[:-1], lon[:-1], road[1:], lat[1:], lon[1:]),
                       speed[:-1], speed[1:], np.diff(t), limits)
    first = np.flatnonzero(step > 0)
    if first.size == 0:
        return []
    out, ref = [], int(first[0])
    for i in range(int(first[0]) + 1, len(t)):
        m = moved_distance(road[ref], lat[ref], lon[ref], road[i], lat[i], lon[i])
        if jump_excess(m, speed[ref], speed[i], t[i] - t[ref], limits) > 0:
            out.append((i, ref))
        else:
            ref = i
    return out


def describe_jump(i: int, ref: int, t, speed, road, lat, lon, limits: PhysicalLimits = LIMITS) -> str:
    """The error text of a jump of sample ``i`` from sample ``ref`` (what moved, in what time, what is allowed)."""
    dt = float(t[i] - t[ref])
    m = float(moved_distance(road[ref], lat[ref], lon[ref], road[i], lat[i], lon[i]))
    where = (f"road_position {road[ref]:.2f} -> {road[i]:.2f} m" if np.isfinite(road[i]) and np.isfinite(road[ref])
             else f"position ({lat[ref]:.7f}, {lon[ref]:.7f}) -> ({lat[i]:.7f}, {lon[i]:.7f})")
    explained = 0.5 * (speed[ref] + speed[i]) * dt
    excess = float(jump_excess(m, speed[ref], speed[i], dt, limits))
    return (f"position jump: {where} is {m:.2f} m in {dt:.3f} s where the speeds ({speed[ref]:.2f}, "
            f"{speed[i]:.2f} m/s) explain {explained:.2f} m; {abs(m - explained):.2f} m off, at most "
            f"{abs(m - explained) - excess:.2f} m is possible")


# ---- what an importer does with an impossible sample -----------------------------------------------------------
class Rejections:
    """The impossible samples of one import: raised (default) as the DataError that names them, or, with
    ``skip_bad``, counted by reason and dropped; the first ``keep`` messages are kept for the summary."""

    def __init__(self, skip_bad: bool = False, keep: int = 20) -> None:
        self.skip_bad = skip_bad
        self.keep = keep
        self.counts: Counter = Counter()
        self.errors: list[str] = []

    def reject(self, error: DataError) -> None:
        """Raise ``error``, or (skip_bad) count the sample under its ``kind``; the caller drops it."""
        if not self.skip_bad:
            raise error
        self.counts[error.kind] += 1
        if len(self.errors) < self.keep:
            self.errors.append(str(error))

    def drop(self, error: DataError) -> None:
        """Count and drop the sample of ``error`` whatever ``skip_bad`` says: a value we derived ourselves, not the
        file's (``derived_position_jump``); :meth:`derived` says how many. Its message is kept prefixed with the
        reason, so a reader of ``errors`` tells it from what ``skip_bad`` dropped."""
        self.counts[error.kind] += 1
        if len(self.errors) < self.keep:
            self.errors.append(f"{error.kind}: {error}")

    @property
    def derived(self) -> int:
        """Samples dropped for a jump of a derived value (see :meth:`drop`)."""
        return self.counts.get(DERIVED_JUMP, 0)

    def absorb(self, counts: dict[str, int], errors: list[str]) -> None:
        """Add the counts and messages of an earlier stage of the same import (the reader's, in a case builder)."""
        self.counts.update(counts)
        self.errors.extend(errors[: max(0, self.keep - len(self.errors))])

    @property
    def total(self) -> int:
        """Samples dropped so far."""
        return sum(self.counts.values())


def reject_jumps(t, speed, road, lat, lon, error_at: Callable[[int, str], DataError], rejections: Rejections,
                 limits: PhysicalLimits = LIMITS, road_derived: bool = False) -> np.ndarray:
    """Pass every position jump of one vehicle's samples to ``rejections`` (``error_at(index, text)`` builds the
    DataError, of kind ``position_jump``, that names its file, line and column) and return the mask of the samples
    to keep.

    ``road_derived``: ``road`` is not a value of the file but ours (the along-road tracker's estimate from the
    file's GNSS). A jump along it where the file's own GNSS fixes of the same two samples do not jump (or are
    unknown) is then not the file's fault: it is dropped whatever ``skip_bad`` says and counted as
    ``derived_position_jump`` (:meth:`Rejections.drop`). A jump the fixes make too stays a ``position_jump``."""
    keep = np.ones(len(t), dtype=bool)
    for i, ref in position_jumps(t, speed, road, lat, lon, limits):
        error = error_at(i, describe_jump(i, ref, t, speed, road, lat, lon, limits))
        if road_derived and np.isfinite(road[i]) and np.isfinite(road[ref]) and not (
                jump_excess(ground_distance(lat[ref], lon[ref], lat[i], lon[i]), speed[ref], speed[i],
                            t[i] - t[ref], limits) > 0):
            error.kind = DERIVED_JUMP
            rejections.drop(error)
        else:
            rejections.reject(error)
        keep[i] = False
    return keep
