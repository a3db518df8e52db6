"""GNSS (WGS84 latitude/longitude) -> along-road coordinate relative to the ego.

The planning law needs along-road gaps ``s_j - s_ego``; BSMs carry latitude/longitude. On a curved road (the ZalaZONE
circle, R ~ 143 m) the straight-line distance is not the gap, and the road ahead of the ego is not known from the ego's
own path. The method (class :class:`AlongRoadTracker`):

1. **Local frame.** Every position goes WGS84 -> ECEF -> local ENU (exact ellipsoid formulas, :class:`LocalFrame`),
   origin = the first ego fix (or a given point). Within a few km the ENU plane distorts lengths by < 1e-6.
2. **Trails.** Each vehicle (the ego and every sender) keeps a *trail*: the polyline of its own past positions,
   decimated to one vertex per ``min_spacing`` (1 m) of travel so that stops and GNSS jitter do not add length, and
   parametrised by its odometer ``s``: by default the polyline length, but the speed integral over any segment that
   disagrees with the reported speed by more than 0.1 m + 10 % (a GNSS jump; see :class:`Trail` for the ``param``
   choices). A trail is kept for ``trail_length`` metres.
3. **Sender ahead** (the normal case): the ego's own path does not reach the sender - but the sender's trail passes
   through the ego's current position (the sender was there gap/v seconds ago). So the ego's position is projected on
   the *sender's* trail, searching backwards from the sender's head for the **most recent passage** within
   ``lateral_tol`` of the ego and with a direction within 60 deg of the ego's heading (this picks the current lap on a
   circuit and rejects the other leg of a hairpin); ``gap = s_sender_head - s_projection``.
4. **Sender behind**: the sender's position is projected on the ego's trail the same way; ``gap = -(s_ego - s_proj)``.
   If both succeed (a circuit), the smaller ``|gap|`` wins (the ego-trail check is skipped when the sender's trail
   already gives a gap <= ``max_gap``/2, which is then necessarily the shorter way).
5. **Chain** (the sender's trail does not yet reach back to the ego: it just came into range, its first BSMs were
   lost...): ``gap(e, j) = gap(e, i) + gap_on_trail_j(i)`` through any vehicle i between them whose trail covers the
   ego and whose position lies on j's trail - i.e. the road ahead is stitched from the previous vehicles' paths.
6. **Dead reckoning** (nothing above works but a good estimate is at most ``dead_reckoning`` = 10 s old, e.g. the
   ego's GNSS jumped and its apparent heading is wrong): the last good gap moved on by the difference of the two
   odometers since then.
7. **Arc fallback** (no trail covers the pair, e.g. the first second of a log): the road between the two is taken as a
   circular arc tangent to both headings: ``gap = c * (dpsi/2) / sin(dpsi/2)`` with chord c and heading change dpsi;
   sign from the ego's heading. Exact on a circle, the chord on a straight road - but wrong on a winding course
   (a handling track): treat ``method == 'arc'`` as low confidence.
8. **Time alignment**: the sender's and the ego's last fixes may be of different times (latency, lost packets); each
   is moved along the road by its speed times its age to the query time.

Each estimate reports which method produced it and the lateral offset of the projection (a quality indicator).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Hashable

import numpy as np

WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


def geodetic_to_ecef(lat_deg, lon_deg, h=0.0):
    """WGS84 geodetic (deg, deg, m) -> ECEF (m). Accepts scalars or arrays."""
    lat = np.radians(lat_deg)
    lon = np.radians(lon_deg)
    h = np.asarray(h, dtype=float)
    sl, cl = np.sin(lat), np.cos(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    return ((n + h) * cl * np.cos(lon), (n + h) * cl * np.sin(lon), (n * (1.0 - WGS84_E2) + h) * sl)


def ecef_to_geodetic(x, y, z):
    """ECEF (m) -> WGS84 geodetic (deg, deg, m), Bowring's method with two refinements (< 1 mm near the surface)."""
    x, y, z = (np.asarray(v, dtype=float) for v in (x, y, z))
    b = WGS84_A * (1.0 - WGS84_F)
    ep2 = (WGS84_A**2 - b**2) / b**2
    p = np.hypot(x, y)
    lon = np.arctan2(y, x)
    beta = np.arctan2(z * WGS84_A, p * b)
    for _ in range(3):
        lat = np.arctan2(z + ep2 * b * np.sin(beta) ** 3, p - WGS84_E2 * WGS84_A * np.cos(beta) ** 3)
        beta = np.arctan2((1.0 - WGS84_F) * np.sin(lat), np.cos(lat))
    sl = np.sin(lat)
    n = WGS84_A / np.sqrt(1.0 - WGS84_E2 * sl * sl)
    h = p * np.cos(lat) + (z + WGS84_E2 * n * sl) * sl - n
    return np.degrees(lat), np.degrees(lon), h


class LocalFrame:
    """A local East-North-Up frame tangent to the WGS84 ellipsoid at (lat0, lon0, h0)."""

    def __init__(self, lat0: float, lon0: float, h0: float = 0.0):
        if not (math.isfinite(lat0) and math.isfinite(lon0)) or abs(lat0) > 90 or abs(lon0) > 180:
            raise ValueError(f"bad frame origin lat={lat0} lon={lon0}")
        self.lat0, self.lon0, self.h0 = float(lat0), float(lon0), float(h0 if math.isfinite(h0) else 0.0)
        self._o = np.array(geodetic_to_ecef(self.lat0, self.lon0, self.h0))
        la, lo = math.radians(self.lat0), math.radians(self.lon0)
        sla, cla, slo, clo = math.sin(la), math.cos(la), math.sin(lo), math.cos(lo)
        self._r = np.array([[-slo, clo, 0.0],
                            [-sla * clo, -sla * slo, cla],
                            [cla * clo, cla * slo, sla]])

    def to_enu(self, lat, lon, h=None):
        """(lat, lon[, h]) deg/m -> (e, n, u) m. ``h`` None or nan -> the origin height (2-D use)."""
        lat = np.asarray(lat, dtype=float)
        if h is None:
            h = np.full(lat.shape, self.h0)
        else:
            h = np.where(np.isfinite(h), h, self.h0)
        x, y, z = geodetic_to_ecef(lat, lon, h)
        d = np.stack([x - self._o[0], y - self._o[1], z - self._o[2]])
        e, n, u = np.tensordot(self._r, d, axes=1)
        return e, n, u

    def to_geodetic(self, e, n, u=0.0):
        """(e, n, u) m -> (lat, lon, h)."""
        e, n, u = np.broadcast_arrays(np.asarray(e, float), np.asarray(n, float), np.asarray(u, float))
        d = np.tensordot(self._r.T, np.stack([e, n, u]), axes=1)
        return ecef_to_geodetic(d[0] + self._o[0], d[1] + self._o[1], d[2] + self._o[2])


def heading_deg(de: float, dn: float) -> float:
    """Compass heading (deg clockwise from north, [0, 360)) of an ENU displacement."""
    return math.degrees(math.atan2(de, dn)) % 360.0


class Trail:
    """Arc-length-parametrised polyline of one vehicle's past positions in the local frame.

    Vertices are kept one per ``min_spacing`` metres of movement (so GNSS jitter, worst at crawling speed, does not
    add length). Their coordinate ``s`` is the vehicle's odometer:

    * ``param="hybrid"`` (default): the polyline length between vertices, except where a segment disagrees with the
      speed integral over the same stretch by more than ``jump_abs + jump_rel * distance`` (0.1 m + 10 %): then the
      segment is a GNSS jump (RTK fix losses of several metres occur in the OpenACC data) and the speed integral is
      used for it instead.
    * ``param="speed"``: always the integral of the reported speed (trapezoid); positions then only locate *where*
      on the path a point is. Immune to position jumps and wander, but inherits the speedometer's scale error.
    * ``param="geometry"``: the length of the decimated polyline itself (no speed needed).

    In the speed-based modes a vehicle whose speed is below ``stop_speed`` is standing (Doppler/GNSS noise at stops
    does not accumulate); where a speed is missing or fixes are more than ``max_dt`` apart, the straight-line step
    is used.
    """

    PARAMS = ("hybrid", "speed", "geometry")

    def __init__(self, min_spacing: float = 1.0, max_length: float = 1500.0, param: str = "hybrid",
                 stop_speed: float = 0.1, max_dt: float = 2.0, jump_abs: float = 0.1, jump_rel: float = 0.1):
        if param not in self.PARAMS:
            raise ValueError(f"param must be one of {self.PARAMS}, not {param!r}")
        self.jump_abs, self.jump_rel = jump_abs, jump_rel
        self.jumps = 0
        self._odo_v = self._odo_v_vertex = 0.0
        self._hole_s = -math.inf    # odometer of the last vertex before the latest outage (> max_dt without fixes)
        self.min_spacing = float(min_spacing)
        self.max_length = float(max_length)
        self.param = param
        self.stop_speed = stop_speed
        self.max_dt = max_dt
        self._cap = 256
        self._p = np.empty((self._cap, 2))
        self._s = np.empty(self._cap)
        self._n = 0
        self.head = None          # latest raw position (np.array([e, n]))
        self.head_t = math.nan
        self.head_s = 0.0         # odometer at the head
        self.head_speed = math.nan
        self._last_v = math.nan   # speed reported with the last fix

    def __len__(self):
        return self._n

    @property
    def points(self) -> np.ndarray:
        return self._p[: self._n]

    @property
    def s(self) -> np.ndarray:
        return self._s[: self._n]

    def add(self, t: float, e: float, n: float, speed: float = math.nan) -> None:
        if not (math.isfinite(e) and math.isfinite(n)):
            return
        p = np.array((e, n))
        if self._n == 0:
            self._append(p, 0.0)
            self.head_s = 0.0
            self._odo_v = self._odo_v_vertex = 0.0
        else:
            # speed odometer (trapezoid, dead band at stops; the straight step where speeds are missing)
            dt = t - self.head_t
            v0, v1 = self._last_v, speed
            step = math.hypot(p[0] - self.head[0], p[1] - self.head[1])
            if math.isfinite(v0) and math.isfinite(v1) and 0.0 < dt <= self.max_dt:
                v0 = 0.0 if v0 < self.stop_speed else v0
                v1 = 0.0 if v1 < self.stop_speed else v1
                self._odo_v += 0.5 * (v0 + v1) * dt
            else:
                # an outage: the path is at least the chord; with both speeds known, the mean speed times the gap
                if math.isfinite(v0) and math.isfinite(v1) and dt > 0.0:
                    step = max(step, 0.5 * (v0 + v1) * dt)
                self._odo_v += step
                self._hole_s = self._s[self._n - 1]   # the last vertex before the outage
            last = self._p[self._n - 1]
            d = math.hypot(p[0] - last[0], p[1] - last[1])
            if self.param == "geometry":
                s = self._s[self._n - 1] + d
            elif self.param == "speed":
                s = self._odo_v
            else:
                ds_speed = self._odo_v - self._odo_v_vertex
                if abs(d - ds_speed) > self.jump_abs + self.jump_rel * ds_speed:
                    s = self._s[self._n - 1] + ds_speed   # a GNSS jump: trust the speed over this stretch
                    if d >= self.min_spacing:
                        self.jumps += 1
                else:
                    s = self._s[self._n - 1] + d
            if d >= self.min_spacing:
                self._append(p, max(s, self._s[self._n - 1]))
                self._odo_v_vertex = self._odo_v
            self.head_s = s
        if math.isfinite(speed):
            self.head_speed = float(speed)
        elif self.head is not None and math.isfinite(self.head_t) and t > self.head_t:
            self.head_speed = float(np.hypot(*(p - self.head))) / (t - self.head_t)
        self._last_v = float(speed) if math.isfinite(speed) else math.nan
        self.head = p
        self.head_t = float(t)

    def _append(self, p, s):
        if self._n == self._cap:
            keep_from = int(np.searchsorted(self._s[: self._n], self._s[self._n - 1] - self.max_length))
            if keep_from > self._n // 2:  # trim the old half
                m = self._n - keep_from
                self._p[:m] = self._p[keep_from: self._n]
                self._s[:m] = self._s[keep_from: self._n]
                self._n = m
            else:
                self._cap *= 2
                p2, s2 = np.empty((self._cap, 2)), np.empty(self._cap)
                p2[: self._n], s2[: self._n] = self._p[: self._n], self._s[: self._n]
                self._p, self._s = p2, s2
        self._p[self._n] = p
        self._s[self._n] = s
        self._n += 1

    def direction(self, back: float = 3.0) -> np.ndarray | None:
        """Unit travel direction at the head, from the vertex about ``back`` m behind it (None if unknown)."""
        if self.head is None or self._n == 0:
            return None
        k = int(np.searchsorted(self._s[: self._n], self.head_s - back, side="right")) - 1
        k = max(0, min(k, self._n - 1))
        if self._s[k] <= self._hole_s < self.head_s:
            return None  # the stretch to the head spans an outage: its chord is no heading
        d = self.head - self._p[k]
        nd = math.hypot(d[0], d[1])
        if nd < 0.5:
            if k == 0 or self._s[0] <= self._hole_s:
                return None
            d = self.head - self._p[0]
            nd = math.hypot(d[0], d[1])
            if nd < 0.5:
                return None
        return d / nd

    def locate(self, p: np.ndarray, max_back: float, lateral_tol: float, direction: np.ndarray | None = None,
               min_cos: float = 0.5):
        """Project ``p`` on the most recent stretch of this trail that passes within ``lateral_tol``.

        Searches the last ``max_back`` metres (head included), nearest-to-the-head first (windows of 64 and 512
        vertices, then all). Returns ``(s, lateral)`` or None when the trail does not pass by ``p`` (or ``p`` lies
        beyond the head / before the start of the trail).
        """
        if self.head is None or self._n == 0:
            return None
        k_min = int(np.searchsorted(self._s[: self._n], self.head_s - max_back, side="left"))
        k_min = max(0, k_min - 1)
        for w in (64, 512, None):
            k0 = k_min if w is None else max(k_min, self._n - w)
            r = self._locate_from(k0, p, lateral_tol, direction, min_cos, k0 == 0)
            if r == "edge" and k0 > k_min:
                continue  # the nearby run may continue further back: widen the window
            if r == "none" and k0 > k_min:
                continue
            return None if isinstance(r, str) else r
        return None

    def _locate_from(self, k0, p, lateral_tol, direction, min_cos, at_start):
        a = self._p[k0: self._n]
        sa = self._s[k0: self._n]
        if sa[-1] < self.head_s - 1e-9:  # a head segment from the last vertex to the latest fix
            b = np.empty_like(a)
            b[:-1] = a[1:]
            b[-1] = self.head
            sb = np.empty_like(sa)
            sb[:-1] = sa[1:]
            sb[-1] = self.head_s
        else:
            a, sa = a[:-1], sa[:-1]
            b, sb = self._p[k0 + 1: self._n], self._s[k0 + 1: self._n]
            if len(a) == 0:
                return "none"
        ab = b - a
        l2 = ab[:, 0] * ab[:, 0] + ab[:, 1] * ab[:, 1]
        ok = l2 > 1e-12
        l2s = np.where(ok, l2, 1.0)
        apx = p[0] - a[:, 0]
        apy = p[1] - a[:, 1]
        u_raw = np.where(ok, (apx * ab[:, 0] + apy * ab[:, 1]) / l2s, 0.0)
        u = np.clip(u_raw, 0.0, 1.0)
        dist = np.hypot(apx - u * ab[:, 0], apy - u * ab[:, 1])
        near = dist <= lateral_tol
        if direction is not None:
            cosang = (ab[:, 0] * direction[0] + ab[:, 1] * direction[1]) / np.sqrt(l2s)
            near &= (cosang >= min_cos) | ~ok
        idx = np.flatnonzero(near)
        if idx.size == 0:
            return "none"
        last = idx[-1]
        # the most recent contiguous run of near segments
        start = last
        while start - 1 >= 0 and near[start - 1]:
            start -= 1
        if start == 0 and not at_start:
            return "edge"
        j = start + int(np.argmin(dist[start: last + 1]))
        if j == len(u) - 1 and u_raw[j] > 1.0 + 1e-9:
            return "ahead"  # p is ahead of the head
        if at_start and j == 0 and u_raw[j] < -1e-9:
            return "before"  # p is before the start of the trail
        s = sa[j] + u[j] * (sb[j] - sa[j])
        return float(s), float(dist[j])


@dataclass(frozen=True)
class GapEstimate:
    """Along-road gap ``s_sender - s_ego`` [m] (positive: sender ahead) and how it was obtained.

    ``method``: 'sender-trail', 'ego-trail', 'chain', 'dead-reckoning', 'arc' or 'none' (gap nan). ``lateral``: distance of the
    projected point from the trail [m] (nan for 'arc'). ``t``: the time the gap refers to.
    """

    gap: float
    method: str
    lateral: float
    t: float


class AlongRoadTracker:
    """Turns the GNSS streams of the ego and of senders into along-road gaps (see the module doc)."""

    def __init__(self, frame: LocalFrame | None = None, *, min_spacing: float = 1.0, lateral_tol: float = 4.0,
                 max_gap: float = 400.0, trail_length: float = 1500.0, chain: bool = True, param: str = "hybrid",
                 dead_reckoning: float = 10.0):
        self.frame = frame
        self.param = param
        self.min_spacing = min_spacing
        self.lateral_tol = lateral_tol
        self.max_gap = max_gap
        self.trail_length = max(trail_length, max_gap + 50.0)
        self.chain = chain
        self.ego = Trail(min_spacing, self.trail_length, param)
        self.senders: dict[Hashable, Trail] = {}
        self._version = 0
        self._memo: dict = {}
        self.dead_reckoning = dead_reckoning
        self._last_good: dict = {}   # sid -> (gap at the heads, sender odometer, ego odometer, time)

    # ---- input ---------------------------------------------------------------------------------------------
    def _enu(self, lat, lon):
        if self.frame is None:
            self.frame = LocalFrame(lat, lon)
        e, n, _ = self.frame.to_enu(lat, lon)
        return float(e), float(n)

    def update_ego(self, t: float, lat: float, lon: float, speed: float = math.nan) -> None:
        self._version += 1
        if math.isfinite(lat) and math.isfinite(lon):
            self.ego.add(t, *self._enu(lat, lon), speed)

    def update_sender(self, sid: Hashable, t: float, lat: float, lon: float, speed: float = math.nan) -> None:
        self._version += 1
        if math.isfinite(lat) and math.isfinite(lon):
            self._trail(sid).add(t, *self._enu(lat, lon), speed)

    def update_ego_enu(self, t: float, e: float, n: float, speed: float = math.nan) -> None:
        self._version += 1
        self.ego.add(t, e, n, speed)

    def update_sender_enu(self, sid: Hashable, t: float, e: float, n: float, speed: float = math.nan) -> None:
        self._version += 1
        self._trail(sid).add(t, e, n, speed)

    def _trail(self, sid):
        tr = self.senders.get(sid)
        if tr is None:
            tr = self.senders[sid] = Trail(self.min_spacing, self.trail_length, self.param)
        return tr

    def forget(self, sid: Hashable) -> None:
        self.senders.pop(sid, None)

    @property
    def ego_odometer(self) -> float:
        """Distance the ego has travelled along its own trail [m] (its along-road position)."""
        return self.ego.head_s

    # ---- output --------------------------------------------------------------------------------------------
    @staticmethod
    def _advance(tr: Trail, t: float) -> float:
        dt = t - tr.head_t
        if dt <= 0 or not math.isfinite(tr.head_speed):
            return 0.0
        return tr.head_speed * dt

    def _direct(self, tr: Trail, ego_dir):
        """Gap of trail ``tr``'s head ahead of (>0) or behind (<0) the ego head, ignoring time alignment
        (memoised until the next update)."""
        key = id(tr)
        m = self._memo.get(key)
        if m is not None and m[0] == self._version:
            return m[1]
        r = self._direct_uncached(tr, ego_dir)
        if len(self._memo) > 4 * len(self.senders) + 8:
            self._memo.clear()
        self._memo[key] = (self._version, r)
        return r

    def _direct_uncached(self, tr: Trail, ego_dir):
        best = None
        loc = tr.locate(self.ego.head, self.max_gap, self.lateral_tol, ego_dir)
        if loc is not None:
            best = (tr.head_s - loc[0], "sender-trail", loc[1])
            if best[0] <= 0.5 * self.max_gap:
                # the ego's trail can only give the way round a circuit (> max_gap/2 here): skip it
                return best
        sdir = tr.direction()
        loc = self.ego.locate(tr.head, self.max_gap, self.lateral_tol, sdir)
        if loc is not None:
            g = -(self.ego.head_s - loc[0])
            if best is None or abs(g) < abs(best[0]):
                best = (g, "ego-trail", loc[1])
        return best

    def estimate(self, sid: Hashable, t: float | None = None) -> GapEstimate:
        """Along-road gap of sender ``sid`` ahead of the ego at time ``t`` (default: the later of the two fixes)."""
        tr = self.senders.get(sid)
        if tr is None or tr.head is None or self.ego.head is None:
            return GapEstimate(math.nan, "none", math.nan, math.nan if t is None else t)
        if t is None:
            t = max(tr.head_t, self.ego.head_t)
        shift = self._advance(tr, t) - self._advance(self.ego, t)
        ego_dir = self.ego.direction()
        d = self._direct(tr, ego_dir)
        if d is not None:
            self._last_good[sid] = (d[0], tr.head_s, self.ego.head_s, t)
            return GapEstimate(d[0] + shift, d[1], d[2], t)
        if self.chain:
            best = None
            for oid, other in self.senders.items():
                if oid == sid or other.head is None:
                    continue
                d_ei = self._direct(other, ego_dir)
                if d_ei is None or d_ei[1] != "sender-trail":
                    continue
                if best is not None and d_ei[0] <= best[1]:
                    continue      # prefer the intermediate closest to j (the shortest unknown stretch)
                loc_i = tr.locate(other.head, self.max_gap, self.lateral_tol, other.direction())
                if loc_i is None:
                    continue
                g_ei = d_ei[0]
                best = (g_ei + (tr.head_s - loc_i[0]), g_ei, max(d_ei[2], loc_i[1]))
            if best is not None:
                self._last_good[sid] = (best[0], tr.head_s, self.ego.head_s, t)
                return GapEstimate(best[0] + shift, "chain", best[2], t)
        lg = self._last_good.get(sid)
        if lg is not None and 0.0 <= t - lg[3] <= self.dead_reckoning:
            # dead reckoning: the last good gap moved on by both odometers (which ride through GNSS jumps)
            g = lg[0] + (tr.head_s - lg[1]) - (self.ego.head_s - lg[2])
            return GapEstimate(g + shift, "dead-reckoning", math.nan, t)
        g = self._arc_gap(tr, ego_dir)
        return GapEstimate(g + shift if math.isfinite(g) else g, "arc" if math.isfinite(g) else "none", math.nan, t)

    def gap(self, sid: Hashable, t: float | None = None) -> float:
        return self.estimate(sid, t).gap

    def _arc_gap(self, tr: Trail, ego_dir) -> float:
        d = tr.head - self.ego.head
        c = math.hypot(d[0], d[1])
        if c < 1e-6:
            return 0.0
        sdir = tr.direction()
        ref = ego_dir if ego_dir is not None else sdir
        if ref is None:
            return math.nan
        if sdir is None or ego_dir is None:
            dpsi = 0.0
        else:
            dpsi = math.atan2(ego_dir[0] * sdir[1] - ego_dir[1] * sdir[0], float(ego_dir @ sdir))
        ahead = float(d @ (ref if sdir is None or ego_dir is None else ego_dir + sdir)) >= 0.0
        half = 0.5 * abs(dpsi)
        s = c if half < 1e-6 else c * half / math.sin(half)
        return s if ahead else -s


def arc_from_chord(chord, radius):
    """Arc length of a circle of ``radius`` subtending ``chord`` (vectorised; chord > 2R -> nan)."""
    chord = np.asarray(chord, dtype=float)
    with np.errstate(invalid="ignore"):
        return 2.0 * radius * np.arcsin(chord / (2.0 * radius))
