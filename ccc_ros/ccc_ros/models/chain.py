"""Fixed-step integration of a delayed vehicle chain (2.8)/(2.17) with true delays (history buffers)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Mapping

import numpy as np

from ..network import Network
from .ccc_law import law_acceleration, link_term, link_terms
from .equilibrium import uniform_flow_gaps

ExternalAccel = Callable[[float, np.ndarray, np.ndarray], float]
# up to this many links the law is summed one link at a time on floats (cheaper than numpy's per-call cost
# on a few elements); more links, vectorised
PER_LINK_MAX = 8
# up to this many vehicles (and with at most PER_LINK_MAX links, all in one lane) a step runs on floats
FLOAT_CHAIN_MAX = 8


@dataclass
class Collision:
    """First time a vehicle's front bumper reached the rear bumper of the one ahead."""

    time: float
    follower: int
    gap: float


class ChainSimulator:
    """Heun (RK2) integration of the chain: head on a profile, law-driven followers, external vehicles.

    Delays are true delays: positions and speeds are kept in a ring buffer and read at t - xi by linear
    interpolation between steps, for any xi >= 0 (xi < dt reads the predictor). History before t = 0 is
    the constant-speed motion through the initial state (constant initial history). Speeds are kept >= 0.
    Scenario lane changes: a vehicle with ``cut_in`` is outside the lane until its time (its follower follows
    the vehicle ahead of it); ``maneuvers`` replace a vehicle's law by a constant acceleration for a while.

    Args:
        network: the chain; vehicles of kind 'human' and 'ccc' follow (2.12) with their links.
        head_speed: v0(t) of the head vehicle.
        dt: step [s].
        s0, v0: initial positions and speeds (default: uniform flow at v0(0), head at s = 0).
        external: index -> a(t, s, v) for vehicles driven from outside (the truck plant); it is called
            at both Heun stages with the full position and speed arrays.
        stop_on_collision: stop advancing at the first collision (``collision`` says where).
    """

    def __init__(self, network: Network, head_speed: Callable[[float], float], dt: float = 0.01,
                 s0: np.ndarray | None = None, v0: np.ndarray | None = None,
                 external: Mapping[int, ExternalAccel] | None = None, stop_on_collision: bool = True) -> None:
        self.network = network
        self.head_speed = head_speed
        self.dt = float(dt)
        self.external = dict(external or {})
        self.stop_on_collision = stop_on_collision
        n = len(network.vehicles)
        self.lengths = np.array([v.length for v in network.vehicles])
        self._lengths_ahead = self.lengths[:-1].copy()
        self._lengths_list = self.lengths.tolist()
        self._gaps = np.empty(max(n - 1, 0))
        if s0 is None or v0 is None:
            s0, v0 = self.initial_state(network, float(head_speed(0.0)))
        self.s = np.array(s0, dtype=float)
        self.v = np.array(v0, dtype=float)
        law = [veh for veh in network.vehicles[1:] if veh.index not in self.external]
        self._links = [(veh, lk) for veh in law for lk in veh.links]
        # lane changes (Fig. 5.6) and driver overrides, from the scenario
        self.in_lane = np.array([veh.cut_in is None for veh in network.vehicles], dtype=bool)
        self._cut_ins = sorted((veh.cut_in.time, veh.index)
                               for veh in network.vehicles if veh.cut_in is not None)
        self._cut_in_speed = {veh.index: veh.cut_in.speed for veh in network.vehicles if veh.cut_in is not None}
        self._maneuvers = [(veh.index, m) for veh in law for m in veh.maneuvers]
        self._set_links()
        self._place_out_of_lane(self.s, self.v)
        self._law_mask = np.zeros(n, dtype=bool)
        self._law_mask[[veh.index for veh in law]] = True
        max_delay = max((lk.delay for _, lk in self._links), default=0.0)
        self._size = int(np.ceil(max_delay / self.dt)) + 3
        # one ring buffer row per step, [s_0..s_(n-1), v_0..v_(n-1)]; slot of step k is k % size. Steps
        # 0, -1, ..., -(size-1) hold the constant-speed history.
        back = np.arange(self._size)[:, None] * self.dt
        steps = -np.arange(self._size)
        self._hist = np.empty((self._size, 2 * n))
        self._hist[steps % self._size, :n] = self.s[None, :] - back * self.v[None, :]
        self._hist[steps % self._size, n:] = self.v[None, :]
        self._flat = self._hist.reshape(-1)
        # per slot, views of its positions and speeds (the float step hands the predictor's to the external
        # vehicles at every substep)
        self._row_views = [(row[:n], row[n:]) for row in self._hist]
        self.k = 0
        self.collision: Collision | None = None

    @staticmethod
    def initial_state(network: Network, v_head: float) -> tuple[np.ndarray, np.ndarray]:
        """Uniform flow at the head's speed (Theorem 1), or each vehicle's initial_gap / initial_speed."""
        n = len(network.vehicles)
        v_eq = min(v_head, min((veh.range_policy.v_max for veh in network.vehicles[1:]), default=v_head))
        gaps = uniform_flow_gaps(network, v_eq) if n > 1 else np.array([np.nan])
        s, v = np.zeros(n), np.zeros(n)
        v[0] = v_head
        ahead = 0
        for veh in network.vehicles[1:]:
            i = veh.index
            if veh.cut_in is not None:      # placed in its gap by _place_out_of_lane
                continue
            gap = veh.initial_gap if veh.initial_gap is not None else gaps[i]
            s[i] = s[ahead] - network.vehicles[ahead].length - gap
            v[i] = veh.initial_speed if veh.initial_speed is not None else veh.range_policy.speed(gap)
            ahead = i
        return s, v

    def _set_links(self) -> None:
        """The law's link arrays for the vehicles now in the lane: a link whose source has not cut in yet points
        to the nearest vehicle in the lane ahead of it (dropped if the follower already has a link from that
        one); n and the length sum of (2.15) count only vehicles in the lane. Also the lane neighbours: for
        every vehicle the one in the lane ahead (``_ahead``) and, for one not in the lane, the one behind."""
        n = len(self.in_lane)
        last_in = np.maximum.accumulate(np.where(self.in_lane, np.arange(n), 0))    # in the lane, at or ahead
        self._ahead = np.r_[0, last_in[:-1]]
        self._all_in_lane = bool(self.in_lane.all())
        self._behind = {int(i): next(k for k in range(int(i) + 1, n) if self.in_lane[k])
                        for i in np.flatnonzero(~self.in_lane)}
        rows, seen = [], set()
        for veh, lk in self._links:
            src = int(last_in[lk.source])
            if (veh.index, src) not in seen:
                seen.add((veh.index, src))
                rows.append((veh, lk, src))
        self._follower = np.array([veh.index for veh, _, _ in rows], dtype=int)
        self._source = np.array([src for _, _, src in rows], dtype=int)
        self._alpha = np.array([lk.alpha for _, lk, _ in rows])
        self._beta = np.array([lk.beta for _, lk, _ in rows])
        self._delay = np.array([lk.delay for _, lk, _ in rows])
        count = np.concatenate([[0], np.cumsum(self.in_lane)])
        cum = np.concatenate([[0.0], np.cumsum(self.lengths * self.in_lane)])
        # vehicles in the lane in (source, follower), plus the follower itself
        self._n = (count[self._follower] - count[self._source + 1] + 1).astype(float)
        self._lsum = cum[self._follower] - cum[self._source]
        rps = [veh.range_policy for veh, _, _ in rows]
        self._vmax = np.array([rp.v_max for rp in rps])
        self._hst = np.array([rp.h_st for rp in rps])
        self._hgo = np.array([rp.h_go for rp in rps])
        self._linear = np.array([rp.shape == "linear" for rp in rps], dtype=bool)
        sensing = np.array([veh.sensing_range for veh, _, _ in rows])
        # scalar stand-ins when no link needs the per-link arrays (the common case: fewer array operations)
        self._sensing = sensing if np.isfinite(sensing).any() else np.inf
        self._linear_arg = self._linear if self._linear.any() else False
        self._history_taps()
        self._per_link = None
        if len(rows) <= PER_LINK_MAX:
            # per link: follower, its two buffer taps (step offset, weight of the step above) and the
            # columns of s_i, v_i, s_j, v_j, then the law's arguments
            self._per_link = [(int(f), int(bk), float(fr), (int(f), n + int(f), int(j), n + int(j)),
                               (float(a), float(b), float(n_), float(ls), float(vm), float(hs), float(hg),
                                bool(lin), float(sr)))
                              for f, j, bk, fr, a, b, n_, ls, vm, hs, hg, lin, sr in zip(
                                  self._follower, self._source, self._back, self._frac, self._alpha, self._beta,
                                  self._n, self._lsum, self._vmax, self._hst, self._hgo, self._linear, sensing)]
        self._vector_law_plan()
        # a short chain in one lane steps on floats (numpy's per-call cost exceeds its arithmetic there)
        self._floats = self._per_link is not None and n <= FLOAT_CHAIN_MAX and self._all_in_lane \
            and not self._cut_ins
        self._law_cache = None

    def _vector_law_plan(self) -> None:
        """Arguments of the vectorised law that do not change between steps: a per-link parameter that is the
        same on every link becomes one number (numpy's scalar operand instead of an array), the follower and
        source columns that are runs of consecutive vehicles become slices (views of the buffer row, no
        gather), and the links' two work arrays are allocated once."""
        def one(a):
            return float(a[0]) if len(a) and np.all(a == a[0]) else a
        m = len(self._follower)
        self._law_args = tuple(one(a) for a in (self._alpha, self._beta, self._n, self._lsum, self._vmax,
                                                self._hst, self._hgo))
        self._terms = np.empty(m)
        self._scratch = np.empty(m)
        self._unique_followers = len(set(self._follower.tolist())) == m

        def run(idx):
            return slice(int(idx[0]), int(idx[0]) + m) if m and np.array_equal(idx, np.arange(idx[0], idx[0] + m)) \
                else None
        self._follower_run, self._source_run = run(self._follower), run(self._source)

    def predecessor(self, i: int) -> int:
        """The vehicle in the lane right ahead of vehicle i (the one its radar sees)."""
        return int(self._ahead[i])

    def _place_out_of_lane(self, s: np.ndarray, v: np.ndarray) -> None:
        """A vehicle that has not cut in yet rides in the next lane beside the middle of the gap it will take
        (equal gaps to the vehicles in the lane ahead, a, and behind, b: s = (s_a - l_a + s_b + l_i) / 2) at its
        cut-in speed, so that its history is that speed when it enters (a cut-in vehicle always has someone
        behind it: the scenario check). Its position and speed are not kinematically consistent there."""
        for i, b in self._behind.items():
            a = self._ahead[i]
            s[i] = 0.5 * (s[a] - self.lengths[a] + s[b] + self.lengths[i])
            v[i] = self._cut_in_speed[i]

    def _lane_changes(self) -> None:
        """Vehicles whose cut-in time has come enter the lane (at their cut-in speed); the links are rebuilt."""
        changed = False
        while self._cut_ins and self._cut_ins[0][0] <= self.t + 1e-9:
            self.in_lane[self._cut_ins.pop(0)[1]] = True
            changed = True
        if changed:
            self._set_links()

    @property
    def t(self) -> float:
        """Current time [s]."""
        return self.k * self.dt

    def gaps(self) -> np.ndarray:
        """Bumper-to-bumper gaps s_j - l_j - s_i of vehicles i = 1..n-1 to the vehicle j in the lane ahead
        (j = i - 1 unless a vehicle has not cut in yet); NaN for a vehicle not in the lane."""
        if self.in_lane.all():
            return self.s[:-1] - self.lengths[:-1] - self.s[1:]
        j = self._ahead[1:]
        return np.where(self.in_lane[1:], self.s[j] - self.lengths[j] - self.s[1:], np.nan)

    def _history_taps(self) -> None:
        """Where each link reads the ring buffer (the delayed-history convention of :meth:`link_history`).

        The state of stage K (step k or the predictor of step k+1) delayed by xi is read at the fractional
        step K - xi/dt: below it at step K + back (back = floor(-xi/dt), an integer <= 0) and above it at
        K + back + 1, weight ``frac`` in [0, 1) on the one above. Both depend only on xi and dt, so they are
        computed once per link set; a delay on the grid (frac 0) reads one stored step exactly."""
        n = len(self.lengths)
        pos = -self._delay / self.dt
        back = np.floor(pos + 1e-9)
        self._frac = np.clip(pos - back, 0.0, 1.0)
        self._back = back.astype(int)
        self._interpolate = bool(np.any(self._frac > 0.0))
        # columns of the buffer row per link: s_i, s_j, v_i, v_j (i the follower, j the source)
        self._cols = np.concatenate([self._follower, self._source, self._follower + n, self._source + n])
        self._back4 = np.tile(self._back, 4)
        self._frac4 = np.tile(self._frac, 4)
        self._one_back = int(self._back[0]) if len(self._back) and np.all(self._back == self._back[0]) else None
        # the corrector stage of step k reads steps k + 1 + back (and the one above it where frac > 0); when
        # none of them is the predictor's slot k + 1, it reads only accepted steps: exactly what the predictor
        # stage of step k + 1 reads, so the law is evaluated once per step and the predictor state is needed
        # only by the external vehicles and those outside the lane
        self._corrector_is_next_predictor = not len(self._back) or bool(
            np.max(self._back + (self._frac > 0.0)) <= -1)

    def link_history(self, stage: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Delayed states of every link of the law at t_(k+stage) - xi: (s_i, v_i, s_j, v_j), one entry per link.

        Convention (the history the Heun stages see): the ring buffer holds the accepted state of every step
        (and, while a step is in progress, the predictor at slot k+1); a delayed state between two stored
        steps is their linear interpolation; a delay shorter than dt at the corrector stage reads the
        predictor; before t = 0 the history is the constant-speed motion through the initial state. Cost:
        four gathers of one element per link, O(links), independent of the chain's length."""
        return self._delayed_links(self.k + stage)

    def _delayed_links(self, base: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """:meth:`link_history` of the stage at step ``base``."""
        size, width, m = self._size, self._hist.shape[1], len(self._follower)
        if self._one_back is not None:
            lo_slot = (base + self._one_back) % size
            lo = self._hist[lo_slot].take(self._cols)
            if self._interpolate:
                hi = self._hist[(lo_slot + 1) % size].take(self._cols)
                lo = (1 - self._frac4) * lo + self._frac4 * hi
        else:
            slots = (base + self._back4) % size
            lo = self._flat.take(slots * width + self._cols)
            if self._interpolate:
                hi = self._flat.take(((slots + 1) % size) * width + self._cols)
                lo = (1 - self._frac4) * lo + self._frac4 * hi
        return lo[:m], lo[2 * m:3 * m], lo[m:2 * m], lo[3 * m:]

    def delayed(self, delays: np.ndarray, stage: int) -> tuple[np.ndarray, np.ndarray]:
        """Positions and speeds of all vehicles at t_(k+stage) - delay (rows: one per delay), by the convention
        of :meth:`link_history`; O(len(delays) * n), for callers that need a few delays of whole rows."""
        n = len(self.lengths)
        pos = (self.k + stage) - np.asarray(delays, dtype=float) / self.dt
        lo = np.floor(pos + 1e-9)
        frac = np.clip(pos - lo, 0.0, 1.0)[:, None]
        lo = lo.astype(int)
        a, b = self._hist[lo % self._size], self._hist[(lo + 1) % self._size]
        row = (1 - frac) * a + frac * b
        return row[:, :n], row[:, n:]

    def _law(self, base: int) -> np.ndarray:
        """(2.12) of every law vehicle from the states delayed back from step ``base`` (0 for the others)."""
        cache = self._law_cache
        if cache is not None and cache[0] == base:
            return cache[1]
        n = len(self.s)
        m = len(self._follower)
        if not m:
            acc = [0.0] * n if self._floats else np.zeros(n)
        elif self._per_link is not None:
            acc = self._law_per_link(base)
            if not self._floats:
                acc = np.array(acc)
        else:
            if self._one_back is not None and not self._interpolate and self._follower_run is not None \
                    and self._source_run is not None:
                row = self._hist[(base + self._one_back) % self._size]
                fr, sr = self._follower_run, self._source_run
                s_i, s_j = row[fr], row[sr]
                v_i, v_j = row[n + fr.start:n + fr.stop], row[n + sr.start:n + sr.stop]
            else:
                s_i, v_i, s_j, v_j = self._delayed_links(base)
            acc = np.zeros(n)
            alpha, beta, n_, lsum, vmax, hst, hgo = self._law_args
            if self._unique_followers:
                out = acc[self._follower_run] if self._follower_run is not None else self._terms
                link_terms(alpha, beta, s_i, v_i, s_j, v_j, n_, lsum, vmax, hst, hgo, self._linear_arg,
                           self._sensing, out=out, scratch=self._scratch)
                if self._follower_run is None:
                    acc[self._follower] = out
            else:
                terms = link_terms(alpha, beta, s_i, v_i, s_j, v_j, n_, lsum, vmax, hst, hgo, self._linear_arg,
                                   self._sensing, out=self._terms, scratch=self._scratch)
                acc = law_acceleration(self._follower, n, terms)
        if self._corrector_is_next_predictor:
            self._law_cache = (base, acc)
        return acc

    def _law_per_link(self, base: int) -> list[float]:
        """(2.12) one link at a time on floats (a handful of links: cheaper than numpy's per-call overhead),
        each delayed state read from the buffer by the convention of :meth:`link_history`; a list of floats."""
        acc = [0.0] * len(self.s)
        size, width, flat = self._size, self._hist.shape[1], self._flat
        item = flat.item
        for i, back, frac, (c_si, c_vi, c_sj, c_vj), (a, b, n_, ls, vm, hs, hg, lin, sr) in self._per_link:
            lo = ((base + back) % size) * width
            if frac > 0.0:
                hi = ((base + back + 1) % size) * width
                keep = 1 - frac
                si = keep * item(lo + c_si) + frac * item(hi + c_si)
                vi = keep * item(lo + c_vi) + frac * item(hi + c_vi)
                sj = keep * item(lo + c_sj) + frac * item(hi + c_sj)
                vj = keep * item(lo + c_vj) + frac * item(hi + c_vj)
            else:
                si, vi, sj, vj = item(lo + c_si), item(lo + c_vi), item(lo + c_sj), item(lo + c_vj)
            acc[i] += link_term(a, b, si, vi, sj, vj, n_, ls, vm, hs, hg, lin, sr)
        return acc

    def _accel(self, stage: int, s_now: np.ndarray, v_now: np.ndarray) -> np.ndarray:
        """Accelerations at stage ``stage`` of the step: the law, then the maneuvers and external vehicles."""
        acc = self._law(self.k + stage)
        if not self._maneuvers and not self.external:
            return acc
        acc = acc.copy()        # the law array may be kept for the next step
        t = (self.k + stage) * self.dt
        for idx, m in self._maneuvers:
            if m.start <= t + 1e-9 < m.end:
                acc[idx] = m.accel
        for idx, fn in self.external.items():
            acc[idx] = fn(t, s_now, v_now)
        return acc

    def step(self) -> None:
        """Advance one step of dt (no-op after a collision when stop_on_collision)."""
        if self.collision is not None and self.stop_on_collision:
            return
        if self._cut_ins:
            self._lane_changes()
        dt, k1 = self.dt, (self.k + 1) % self._size
        t1 = self.t + dt
        half_dt = 0.5 * dt
        n = len(self.s)
        outside = not self._all_in_lane
        a0 = self._accel(0, self.s, self.v)
        row = self._hist[k1]
        if self._floats:
            self._heun_floats(a0, row, t1)
            return
        if self.external or outside or not self._corrector_is_next_predictor:
            # the corrector needs the predictor state: the external vehicles' models take it, a vehicle outside
            # the lane is placed from it, a delay shorter than dt reads it from slot k + 1
            v_pred = self.v + dt * a0
            np.maximum(v_pred, 0.0, out=v_pred)
            s_pred = self.s + dt * self.v
            v_head = v_pred[0] = self.head_speed(t1)
            s_pred[0] = self.s[0] + half_dt * (self.v[0] + v_pred[0])
            if outside:
                self._place_out_of_lane(s_pred, v_pred)
            row[:n], row[n:] = s_pred, v_pred
            a1 = self._accel(1, s_pred, v_pred)
        else:
            v_head = self.head_speed(t1)
            a1 = self._accel(1, None, None)
        v_new = a0 + a1
        v_new *= half_dt
        v_new += self.v
        np.maximum(v_new, 0.0, out=v_new)
        v_new[0] = v_head
        s_new = self.v + v_new
        s_new *= half_dt
        s_new += self.s
        if outside:
            self._place_out_of_lane(s_new, v_new)
        self.s, self.v = s_new, v_new
        row[:n], row[n:] = s_new, v_new
        self.k += 1
        if self.collision is not None or n < 2:
            return
        if outside:
            gaps = self.gaps()
            collided = np.nanmin(gaps, initial=np.inf) < 0.0
        else:
            gaps = np.subtract(s_new[:-1], self._lengths_ahead, out=self._gaps)
            gaps -= s_new[1:]
            collided = gaps.min() < 0.0
        if collided:
            i = int(np.nanargmin(gaps)) + 1
            self.collision = Collision(time=t1, follower=i, gap=float(gaps[i - 1]))

    def _heun_floats(self, a0: list[float], row: np.ndarray, t1: float) -> None:
        """The rest of :meth:`step` for a short chain in one lane: the same Heun arithmetic on floats, operation
        for operation (the speeds and positions are bit-identical to the array step)."""
        dt, n = self.dt, len(self.s)
        half_dt = 0.5 * dt
        s, v = self.s.tolist(), self.v.tolist()
        if self.external or not self._corrector_is_next_predictor:
            v_pred = [max(vi + dt * ai, 0.0) for vi, ai in zip(v, a0)]
            s_pred = [si + dt * vi for si, vi in zip(s, v)]
            v_head = v_pred[0] = float(self.head_speed(t1))
            s_pred[0] = s[0] + half_dt * (v[0] + v_head)
            row[:] = s_pred + v_pred
            a1 = self._accel(1, *self._row_views[(self.k + 1) % self._size])
        else:
            v_head = float(self.head_speed(t1))
            a1 = self._accel(1, None, None)
        v_new = [max(vi + half_dt * (p + c), 0.0) for vi, p, c in zip(v, a0, a1)]
        v_new[0] = v_head
        s_new = [si + half_dt * (vi + wi) for si, vi, wi in zip(s, v, v_new)]
        self.s, self.v = np.array(s_new), np.array(v_new)
        row[:] = s_new + v_new
        self.k += 1
        if self.collision is not None or n < 2:
            return
        lengths = self._lengths_list
        gaps = [s_new[i - 1] - lengths[i - 1] - s_new[i] for i in range(1, n)]
        smallest = min(gaps)
        if smallest < 0.0:
            self.collision = Collision(time=t1, follower=gaps.index(smallest) + 1, gap=smallest)

    def run(self, duration: float, record_every: int = 1) -> dict[str, np.ndarray]:
        """Integrate for ``duration`` seconds; returns t, s, v sampled every ``record_every`` steps."""
        steps = int(round(duration / self.dt))
        ts, ss, vs = [self.t], [self.s.copy()], [self.v.copy()]
        for m in range(1, steps + 1):
            self.step()
            if m % record_every == 0:
                ts.append(self.t)
                ss.append(self.s.copy())
                vs.append(self.v.copy())
            if self.collision is not None and self.stop_on_collision:
                break
        return {"t": np.array(ts), "s": np.array(ss), "v": np.array(vs)}
