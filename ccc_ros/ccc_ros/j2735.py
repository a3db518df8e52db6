"""SAE J2735 BSM codes and the part II path history, in the SI form ``ccc_msgs/BasicSafetyMessage`` carries.

The message keeps floats in SI units with NaN for J2735's "unavailable" code, and enumerations as J2735's own
integer codes (the constants below); docs/bsm.md has the full mapping table. :class:`PathHistory` builds the
breadcrumbs of J2735's PathHistory the way SAE J2945/1 asks a sender to: a new point whenever the straight chord
from the last point to the newest position would leave a past position more than 1 m away, so a receiver that
joins the points by straight lines is never more than 1 m off the driven path.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

# ---- enumerations (J2735 integer codes, unchanged) ---------------------------------------------------------------
TRANSMISSION_NEUTRAL = 0
TRANSMISSION_PARK = 1
TRANSMISSION_FORWARD = 2
TRANSMISSION_REVERSE = 3
TRANSMISSION_UNAVAILABLE = 7

#: TractionControlStatus, AntiLockBrakeStatus, StabilityControlStatus (BrakeBoostApplied and AuxiliaryBrakeStatus
#: use the first three)
STATUS_UNAVAILABLE = 0
STATUS_OFF = 1
STATUS_ON = 2
STATUS_ENGAGED = 3

#: BrakeAppliedStatus as the message's uint8: one bit per wheel, and J2735's "unavailable" bit
BRAKES_NONE = 0x00
BRAKES_ALL_WHEELS = 0x0F
BRAKES_UNAVAILABLE = 0x10

#: BasicVehicleClass
VEHICLE_CLASS_UNKNOWN = 0
VEHICLE_CLASS_PASSENGER = 10
VEHICLE_CLASS_TRUCK = 25

#: RadiusOfCurvature 32767 (x 0.1 m): the sender predicts a straight path
RADIUS_STRAIGHT_M = 3276.7
#: path_history_count when nothing is known about the sender's path history
PATH_COUNT_UNAVAILABLE = -1

# ---- path history ------------------------------------------------------------------------------------------------
PH_ALLOWABLE_ERROR_M = 1.0     # J2945/1: chord error of the concise path history
PH_MAX_POINTS = 15             # J2945/1: points sent
PH_TOTAL_DISTANCE_M = 300.0    # J2945/1: the history covers (at most) this distance behind the vehicle
#: longest chord between two points. J2945/1 allows up to 210 m, so on a straight road two points would span the
#: history; ccc sets one at least every 300 m / 15 = 20 m of travel, so the 15 points reach the 300 m and a
#: receiver gets the sender's speed and time along all of it (ccc's choice, within J2945/1's bound).
PH_MAX_SPACING_M = PH_TOTAL_DISTANCE_M / PH_MAX_POINTS
PH_MAX_TIME_OFFSET_S = 655.34  # J2735 TimeOffset 65534 x 10 ms: an older point cannot be encoded
_EARTH_RADIUS_M = 6_378_137.0


@dataclass(frozen=True, slots=True)
class PathPoint:
    """A past position of a sender: time [s], WGS84 fix [deg], elevation [m], speed [m/s], heading [deg]."""

    t: float
    latitude: float
    longitude: float
    elevation: float
    speed: float
    heading: float


class PathHistoryPoint(NamedTuple):
    """One point of a BSM's path history, relative to the BSM (the fields of ``ccc_msgs/PathHistoryPoint``).
    Immutable; a named tuple since every BSM of every sender builds up to PH_MAX_POINTS of them and a frozen
    dataclass's constructor costs several times more."""

    latitude_offset: float
    longitude_offset: float
    elevation_offset: float
    time_offset: float
    speed: float
    heading: float


def local_xy(lat0: float, lon0: float, lat: float, lon: float) -> tuple[float, float]:
    """East, north [m] of (lat, lon) from (lat0, lon0) on the tangent plane (the few hundred metres of a path
    history: the error of this equirectangular projection is far below a centimetre)."""
    east = math.radians(lon - lon0) * _EARTH_RADIUS_M * math.cos(math.radians(lat0))
    north = math.radians(lat - lat0) * _EARTH_RADIUS_M
    return east, north


def chord_error(a: PathPoint, b: PathPoint, between) -> float:
    """Largest distance [m] of the points ``between`` from the segment a-b (0 when there are none)."""
    bx, by = local_xy(a.latitude, a.longitude, b.latitude, b.longitude)
    length2 = bx * bx + by * by
    worst = 0.0
    for p in between:
        px, py = local_xy(a.latitude, a.longitude, p.latitude, p.longitude)
        u = 0.0 if length2 == 0.0 else min(1.0, max(0.0, (px * bx + py * by) / length2))
        worst = max(worst, math.hypot(px - u * bx, py - u * by))
    return worst


class PathHistory:
    """The concise path history of one sender, fed with its positions in time order (:meth:`update`).

    Points are kept where the chord rule (:data:`PH_ALLOWABLE_ERROR_M`) or the spacing cap
    (:data:`PH_MAX_SPACING_M`) sets them; :meth:`points` gives the J2735 list for a BSM of the newest position:
    newest first, at most :data:`PH_MAX_POINTS`, no further back than :data:`PH_TOTAL_DISTANCE_M` along the
    points and :data:`PH_MAX_TIME_OFFSET_S` in time.
    """

    def __init__(self, allowable_error: float = PH_ALLOWABLE_ERROR_M, max_points: int = PH_MAX_POINTS,
                 total_distance: float = PH_TOTAL_DISTANCE_M, max_spacing: float = PH_MAX_SPACING_M) -> None:
        for name, value in (("allowable_error", allowable_error), ("total_distance", total_distance),
                            ("max_spacing", max_spacing)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"path history {name}: {value!r} must be a positive number of metres")
        if int(max_points) < 1:
            raise ValueError(f"path history max_points: {max_points!r} must be at least 1")
        self.allowable_error = allowable_error
        self.max_points = int(max_points)
        self.total_distance = total_distance
        self.max_spacing = max_spacing
        self._crumbs: deque[PathPoint] = deque()     # kept points, oldest first
        self._since: list[PathPoint] = []             # positions after the newest crumb, up to the newest one
        # per kept point (by its time): (time of the next newer kept point, distance to it); every BSM walks the
        # same hops between kept points, only the first one (from the BSM's own position) is new
        self._hops: dict[float, tuple[float, float]] = {}

    def update(self, p: PathPoint) -> None:
        """Add the sender's position ``p`` (later than every position before it)."""
        if not (math.isfinite(p.latitude) and math.isfinite(p.longitude)):
            return                                    # no fix, nothing to draw the path with
        if not self._crumbs:
            self._crumbs.append(p)
            return
        last = self._crumbs[-1]
        if self._since:
            prev = self._since[-1]
            chord = math.hypot(*local_xy(last.latitude, last.longitude, p.latitude, p.longitude))
            if chord > self.max_spacing or chord_error(last, p, self._since) > self.allowable_error:
                self._crumbs.append(prev)             # the chord to p would cut the path: prev becomes a point
                self._since = [q for q in self._since if q.t > prev.t]
                self._trim(p)
        self._since.append(p)

    def _trim(self, newest: PathPoint) -> None:
        """Forget points that :meth:`points` can no longer send (beyond the count, distance or time)."""
        while len(self._crumbs) > self.max_points + 1 or (
                self._crumbs and newest.t - self._crumbs[0].t > PH_MAX_TIME_OFFSET_S):
            self._hops.pop(self._crumbs.popleft().t, None)

    def points(self, now: PathPoint) -> list[PathHistoryPoint]:
        """The path history of a BSM sent at ``now`` (the position last given to :meth:`update`)."""
        out: list[PathHistoryPoint] = []
        ref = now
        travelled = 0.0
        # every BSM of every sender walks the kept points: the loop's invariants bound once
        hops, max_points, total_distance = self._hops, self.max_points, self.total_distance
        now_t, now_lat, now_lon, now_el = now.t, now.latitude, now.longitude, now.elevation
        for c in reversed(self._crumbs):
            if c.t >= now_t:
                continue
            if ref is now:
                travelled += math.hypot(*local_xy(ref.latitude, ref.longitude, c.latitude, c.longitude))
            else:
                hop = hops.get(c.t)
                if hop is None or hop[0] != ref.t:
                    hop = hops[c.t] = (ref.t, math.hypot(*local_xy(ref.latitude, ref.longitude, c.latitude,
                                                                    c.longitude)))
                travelled += hop[1]
            if len(out) == max_points or travelled > total_distance or now_t - c.t > PH_MAX_TIME_OFFSET_S:
                break
            out.append(PathHistoryPoint(c.latitude - now_lat, c.longitude - now_lon, c.elevation - now_el,
                                        now_t - c.t, c.speed, c.heading))
            ref = c
        return out


def transmission_state(gear: int) -> int:
    """TransmissionState of a forward-only gearbox's engaged gear (1..n forward, 0 neutral)."""
    return TRANSMISSION_FORWARD if gear >= 1 else TRANSMISSION_NEUTRAL
