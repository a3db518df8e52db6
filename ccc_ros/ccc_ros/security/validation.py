"""Plausibility checks on every received BSM and radar message, before any algorithm sees it.

A rejected message is counted by reason and never reaches the planner or perception. The physical bounds and the
position-jump rule are those of :mod:`ccc_ros.io.validation`, which the log importers apply too (so an imported
bag holds nothing this gate rejects for them): speed 0..70 m/s, |longitudinal acceleration| <= 15 m/s^2,
length 0..30 m, width 0..4 m, latitude/longitude in range, position consistent with the previous message of the
sender (jump <= 5 m + 1.5 x the distance the reported speeds explain + 1/2 a_max dt^2). The gate adds what only a
receiver can check: heading 0..360 deg, msg_count 0..127, sec_mark 0..59999 (65535 = unknown), generation time not
after reception (+50 ms clock tolerance) and not older than 1 s, the same (id, msg_count, generation time) only
once, msg_count consistent with the previous message. NaN is J2735's "unavailable" and allowed wherever J2735 has
that code or the field means "unknown" (speed, heading, longitudinal acceleration, road_position, lat/lon/
elevation, yaw): unavailable is not invalid. Infinity is never allowed; length, width and the times must be known.
The position-jump rule needs both speeds: with one unavailable it cannot judge the move and lets it pass.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

from ..io.validation import PhysicalLimits, jump_excess, moved_distance, range_reason


@dataclass(frozen=True)
class BsmFields:
    """The BSM fields the checks look at (SI units, times in seconds)."""

    temporary_id: int
    msg_count: int
    sec_mark: int
    generation_time: float
    received: float
    latitude: float
    longitude: float
    speed: float
    heading: float
    accel_long: float
    length: float
    width: float
    road_position: float


@dataclass(frozen=True)
class ValidationLimits(PhysicalLimits):
    """The physical bounds (:class:`ccc_ros.io.validation.PhysicalLimits`) and the gate's timing bounds."""

    max_age: float = 1.0
    future_tolerance: float = 0.05


class BsmValidator:
    """Stateful validator of one receiver: ``check`` returns None (accepted) or the reason of rejection."""

    def __init__(self, limits: ValidationLimits = ValidationLimits(), memory: int = 50) -> None:
        self.limits = limits
        self.rejected: Counter = Counter()
        self.accepted = 0
        self._last: dict[int, BsmFields] = {}
        self._seen: dict[int, dict] = {}
        self._memory = memory

    def check(self, b: BsmFields) -> str | None:
        """Validate one BSM; counts the outcome."""
        reason = self._reason(b)
        if reason is None:
            self.accepted += 1
            self._last[b.temporary_id] = b
            seen = self._seen.setdefault(b.temporary_id, {})
            seen[(b.msg_count, round(b.generation_time, 4))] = None
            if len(seen) > self._memory:
                del seen[next(iter(seen))]        # forget the oldest (dicts keep insertion order)
        else:
            self.rejected[reason] += 1
        return reason

    def _reason(self, b: BsmFields) -> str | None:
        L = self.limits
        for name in ("generation_time", "received", "length", "width"):
            if not math.isfinite(getattr(b, name)):
                return f"non_finite_{name}"
        # NaN is J2735's "unavailable" (speed 8191, heading 28800, acceleration 2001): a valid message that says
        # less, not an invalid one; the planner and perception skip a BSM without the speed they need
        for name in ("speed", "heading", "accel_long", "latitude", "longitude", "road_position"):
            if math.isinf(getattr(b, name)):
                return f"non_finite_{name}"
        if not 0 <= b.msg_count <= 127:
            return "msg_count_range"
        if not (0 <= b.sec_mark <= 59999 or b.sec_mark == 65535):
            return "sec_mark_range"
        for quantity, name in (("speed", "speed"), ("accel", "accel_long"), ("length", "length"),
                               ("width", "width")):
            value = getattr(b, name)
            reason = None if math.isnan(value) else range_reason(quantity, value, L)
            if reason is not None:
                return reason
        if not (math.isnan(b.heading) or 0.0 <= b.heading < 360.0):
            return "heading_range"
        for quantity in ("latitude", "longitude"):
            value = getattr(b, quantity)
            if not math.isnan(value) and range_reason(quantity, value, L) is not None:
                return "position_range"
        if b.generation_time > b.received + L.future_tolerance:
            return "from_the_future"
        if b.received - b.generation_time > L.max_age:
            return "too_old"
        if (b.msg_count, round(b.generation_time, 4)) in self._seen.get(b.temporary_id, ()):
            return "duplicate"
        prev = self._last.get(b.temporary_id)
        if prev is not None:
            dt = b.generation_time - prev.generation_time
            if dt <= 0:
                return "out_of_order"
            if dt < 1.2:
                periods = round(dt / 0.1)
                if periods >= 1 and (b.msg_count - prev.msg_count - periods) % 128 != 0:
                    return "msg_count_discontinuity"
            moved = moved_distance(prev.road_position, prev.latitude, prev.longitude, b.road_position, b.latitude,
                                   b.longitude)
            if jump_excess(moved, prev.speed, b.speed, dt, L) > 0:
                return "position_jump"
        return None


class RadarValidator:
    """Radar plausibility: finite values when valid, range within [0, max_range], |range rate| <= 70 m/s,
    time never going back."""

    def __init__(self, max_range: float = 300.0, max_range_rate: float = 70.0) -> None:
        self.max_range = max_range
        self.max_range_rate = max_range_rate
        self.rejected: Counter = Counter()
        self.accepted = 0
        self._last_t = -math.inf

    def check(self, t: float, rng: float, range_rate: float, valid: bool) -> str | None:
        """Validate one radar message; counts the outcome (an honest 'no target' is accepted)."""
        reason = None
        if not math.isfinite(t):
            reason = "non_finite_stamp"
        elif t < self._last_t:
            reason = "out_of_order"
        elif valid and not (math.isfinite(rng) and math.isfinite(range_rate)):
            reason = "non_finite_value"
        elif valid and not 0.0 <= rng <= self.max_range:
            reason = "range_range"
        elif valid and abs(range_rate) > self.max_range_rate:
            reason = "range_rate_range"
        if reason is None:
            self.accepted += 1
            self._last_t = t
        else:
            self.rejected[reason] += 1
        return reason
