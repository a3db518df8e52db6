"""The truck's planning level: the CCC law (2.12) on received data, integrated into x_d (2.2)."""
from __future__ import annotations

import bisect
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..models.ccc_law import link_term
from ..execution.safety_guard import SafetyGuard
from ..models.disturbances import GRADE_DEG
from ..models.kinematics import desired_state_step
from ..models.range_policy import RangePolicy
from ..models.truck import ShiftMap, TruckParams, acceleration_envelope
from .history import SampleHistory
from .supervision import LinkDelayMonitor, LinkSupervisor

RADAR = -1  # source id of the link measured by radar (the vehicle right ahead)
NO_SOURCE = -2  # a link slot (perception mode) that no perceived sender fills at the moment
L_AV_M = 4.5    # perception mode: the length taken for each unheard vehicle of a link's length sum (§5.4's l_av)
PERCEPTION_TIMEOUT_S = 1.0  # perception mode: slots emptied once the newest report is this old (10 reports missed)


@dataclass(frozen=True)
class PlannerLink:
    """One configured link of the truck's law (2.12).

    Args:
        source: BSM temporary id of vehicle j, or RADAR for the vehicle right ahead.
        alpha, beta: gains [1/s].
        delay: information delay xi_i,j [s] at which the law evaluates this link.
        link_length: i - j (vehicles from j to the truck), the divisor of (2.15).
        length_sum: sum of the lengths l_k of vehicles j..i-1 [m] (0 for radar: the range is bumper to bumper).
    """

    source: int
    alpha: float
    beta: float
    delay: float
    link_length: int
    length_sum: float

    def __post_init__(self) -> None:
        for name in ("alpha", "beta", "delay", "length_sum"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"link {self.source}: {name} = {getattr(self, name)!r} is not finite")
        if self.delay < 0:
            raise ValueError(f"link {self.source}: delay = {self.delay} must be >= 0")
        if self.link_length < 1:
            raise ValueError(f"link {self.source}: link_length = {self.link_length} must be >= 1")


@dataclass(frozen=True)
class TruckAccelBound:
    """Speed-dependent bound of u_d: what the truck can surely do at speed v (physics (4.2), Appendix B).

    The upper bound is ``reserve`` x the acceleration at full engine torque in the gear the shift map may
    hold at full demand (engine speed between the full-demand down- and up-shift curves; see
    :func:`ccc_ros.models.truck.acceleration_envelope`) on a grade ``grade`` [rad] (default: the steepest
    uphill of the road process (4.20), +1.30 deg; the planner does not measure the grade) against a headwind
    ``headwind`` [m/s] (the upper bound of (4.7)); ``reserve`` < 1 leaves the execution level torque to
    correct tracking errors. The lower bound is the engine brake plus the service brakes on a flat road in
    still air (no reserve: braking is never planned softer than the truck brakes).
    On a flat road in still air the 15.9 t truck gives 1.95 m/s^2 at 12 m/s, 1.36 at 17 m/s and 0.87 at 25 m/s
    (less than the fixed 1.5 m/s^2 above 15.6 m/s); with these defaults the plan asks at most 1.5 / 0.99 / 0.53
    m/s^2 there. ``hold_gear``: assume the shift map may hold the higher gear (engine above the full-demand
    down-shift curve) instead of the best one — more conservative; off by default since the shift map kicks
    down when a gear cannot deliver the demand.
    A plan asking for more than the truck gives cannot be tracked, whatever the controller.
    """

    params: TruckParams = TruckParams()
    headwind: float = 4.0
    grade: float = math.radians(GRADE_DEG.bounds[1])
    reserve: float = 0.9
    hold_gear: bool = False

    def __post_init__(self) -> None:
        for name in ("headwind", "grade", "reserve"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"accel bound {name}: {getattr(self, name)!r} is not finite")
        if not 0 < self.reserve <= 1:
            raise ValueError(f"accel bound reserve: {self.reserve!r} must be in (0, 1]")
        sm = ShiftMap(self.params)
        object.__setattr__(self, "_omega", (sm.down_speed(1.0), sm.up_speed(1.0)))

    def __call__(self, v: float) -> tuple[float, float]:
        """(min, max) acceleration [m/s^2] to plan with at speed v [m/s]."""
        lo_w, hi_w = self._omega
        hi = acceleration_envelope(self.params, v, self.grade, self.headwind, max_engine_speed=hi_w,
                                   min_engine_speed=lo_w if self.hold_gear else None)[1]
        lo = acceleration_envelope(self.params, v)[0]     # braking: flat road, still air
        return lo, self.reserve * hi


@dataclass
class LinkStatus:
    """How a link was evaluated in one step."""

    link: PlannerLink
    active: bool
    data_age: float
    delay_excess: float


@dataclass
class PlanStep:
    """Output of one planning step."""

    time: float
    position: float
    speed: float
    acceleration: float
    accel_law_actual: float
    desired_gap: float
    links: list[LinkStatus] = field(default_factory=list)


def _same_slot(a: tuple[int, float] | None, b: tuple[int, float]) -> bool:
    """Whether two (source, length sum) fillings of a slot are the same (an empty slot has no length sum)."""
    return a is not None and a[0] == b[0] and (b[0] == NO_SOURCE or abs(a[1] - b[1]) < 1e-9)


def perceived_assignment(links: Sequence[PlannerLink], senders, lengths: Mapping[int, float],
                         l_av: float) -> dict[int, tuple[int, float]]:
    """Perception mode: one report's slot assignment {link index: (source, length sum)} for
    :meth:`CCCPlanner.hold_assignment`.

    Each V2V slot (keyed by its link length) takes the causal, converged sender perceived at that link length
    (counted from the truck, >= 2), the most concentrated if several; none: :data:`NO_SOURCE`. ``senders``:
    objects with ``temporary_id``, ``causal``, ``converged``, ``link_length``, ``concentration`` (the report's
    SenderLink entries). The length sum (2.15) from j to the vehicle ahead is j's own length (``lengths``, from
    its BSMs) plus ``l_av`` for each vehicle in between.
    """
    usable = {}
    for s in senders:
        if s.causal and s.converged and s.link_length >= 2:
            best = usable.get(s.link_length)
            if best is None or s.concentration > best.concentration:
                usable[s.link_length] = s
    assignment = {}
    for k, lk in enumerate(links):
        if lk.source == RADAR:
            continue
        s = usable.get(lk.link_length)
        if s is None:
            assignment[k] = (NO_SOURCE, 0.0)
        else:
            assignment[k] = (int(s.temporary_id),
                             lengths.get(s.temporary_id, l_av) + (lk.link_length - 1) * l_av)
    return assignment


class CCCPlanner:
    """Evaluates (2.12) for the truck at t - xi for every link and integrates the desired state (2.2).

    The law reads the desired state x_d (as in the dissertation) and, for the benchmark controller (4.6),
    also the measured state (``accel_law_actual``). Gaps come from radar (vehicle right ahead) or from BSM
    along-road positions with the average distance (2.15). A link whose data is missing is left out of the
    sum for that step; data newer than t - xi that is not there yet is replaced by the freshest sample and
    the shortfall reported as ``delay_excess``.

    Args:
        links: the configured links.
        range_policy: the truck's range policy V (2.9).
        history_s: how long the histories are kept [s] (>= the largest delay plus margin).
        input_delay: [s] radar and BSM data stamped later than t - input_delay are held back from the step at
            t (a fixed processing pipeline of that length). In lockstep one control period makes the run
            deterministic: a message stamped in step k-1 has surely arrived when the state of step k does.
        accel_limits: [m/s^2] (min, max) of u_d: the desired state never asks for more than a loaded truck
            can do (the paper's x_d is unbounded; a 15.9 t truck accelerates at about 1 m/s^2 at best).
        accel_bound: a function of the desired speed v_d giving a further (min, max) of u_d (default
            :class:`TruckAccelBound`: the truck's physics at that speed); None for the fixed limits only.
        guard_cap: a :class:`ccc_ros.execution.safety_guard.SafetyGuard` run on the planner's own radar data
            (default: one with the execution guard's default thresholds; None disables the cap): while it
            would take over, u_d is capped at max(its limit, 0) — the plan never asks the truck to
            accelerate while the execution level's guard forbids it (otherwise x_d runs away from the truck
            during the intervention and the tracking error after it is the guard's, not the controller's).
            It never makes the plan brake harder than the law: braking stays the guard's job.
        reanchor_m: when the truck falls behind or ahead of x_d by more than this (the guard braked, the
            engine saturated, a fallback ran), x_d and its history are shifted onto the measured state so
            that the plan stays one the truck can follow; ``reanchors`` counts it. 0 disables it.
        resume_after: [s] a step this long after the previous one (planning was paused, starved or restarted: by
            then execution has dropped the old plan for its fallback) re-anchors x_d and its history onto the
            measured state, and u_d starts from the truck's measured acceleration and moves to the law's value
            at ``resume_jerk`` [m/s^3]: no step in u_d, and no plan that ran on alone for the ASMC to chase
            (it answered a desired state 0.7 m ahead and 1.4 m/s faster after a 1 s pause with full throttle);
            ``resumes`` counts it.
        perception_timeout: [s] perception mode: once the newest report is older than this, every V2V slot is
            emptied (the truck keeps its radar link) until reports come again — a decision nobody renews (a
            dead or restarting perception) is not kept; ``perception_timeouts`` counts the silences. None: off.
        gain_schedule: a :class:`ccc_ros.planning.gain_schedule.GainSchedule` that sets every link's gains each
            step from the link set the law has (designed gains, blended); None: the links' own gains.

    ``late_inputs`` counts, per kind ("radar", "bsm", and "perception" once reports are held), the inputs
    that arrived after the step that should have used them (stamped at or before an earlier step's
    t - input_delay): zero in an exact lockstep run; anything else means the run depended on delivery timing
    (an overloaded machine, a restarted node).
    """

    def __init__(self, links: list[PlannerLink], range_policy: RangePolicy, history_s: float = 10.0,
                 input_delay: float = 0.0, supervisor: LinkSupervisor | None = None,
                 radar_lost_decel: float = 1.5, accel_limits: tuple[float, float] = (-6.0, 1.5),
                 reanchor_m: float = 3.0, accel_bound=TruckAccelBound(), guard_cap="default",
                 perception_timeout: float | None = None, resume_after: float = 0.3,
                 resume_jerk: float = 4.0, gain_schedule=None) -> None:
        if not links:
            raise ValueError("links: the planner needs at least the link to the vehicle right ahead")
        self.links = list(links)
        self.rp = range_policy
        # V (2.9) of a gap beyond radar range: the open road's distance term, from V itself
        self._open_road_speed = float(range_policy.speed(math.inf))
        horizon = max(history_s, max(lk.delay for lk in links) + 2.0)
        self.own = SampleHistory(horizon)
        self.desired = SampleHistory(horizon)
        self.radar = SampleHistory(horizon)
        self.bsm: dict[int, SampleHistory] = {}
        self._horizon = horizon
        self._t: float | None = None
        self._t0 = math.inf              # the first step's time
        self._sd = self._vd = 0.0
        self._u = 0.0
        if not (math.isfinite(input_delay) and input_delay >= 0):
            raise ValueError(f"input_delay: {input_delay!r} must be >= 0 s")
        self.input_delay = input_delay
        self._pending: list[tuple[float, int, tuple]] = []
        self._seq = 0
        self._cut = -math.inf                 # the newest step's release cut
        self.late_inputs = {"radar": 0, "bsm": 0}
        self.assignment_events: list[tuple[float, int, int]] = []   # (report stamp, link index, new source)
        self._last_assignment: dict | None = None
        self.late_reports_without_effect = 0
        self.newest_report_stamp = -math.inf  # the newest perception report's stamp (hold_assignment)
        self._radar_none_t = -math.inf
        self.supervisor = supervisor or LinkSupervisor()
        # the links' measured delays, which the gain schedule designs for
        self.delays = LinkDelayMonitor() if gain_schedule is not None else None
        if not (math.isfinite(radar_lost_decel) and radar_lost_decel >= 0):
            raise ValueError(f"radar_lost_decel: {radar_lost_decel!r} must be >= 0 m/s^2")
        self.radar_lost_decel = radar_lost_decel
        self._in_use: dict[int, bool] = {}
        lo, hi = accel_limits
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < 0 < hi):
            raise ValueError(f"accel_limits: {accel_limits!r} must be finite with min < 0 < max")
        if not (math.isfinite(reanchor_m) and reanchor_m >= 0):
            raise ValueError(f"reanchor_m: {reanchor_m!r} must be >= 0")
        self.accel_limits = (lo, hi)
        if accel_bound is not None and not callable(accel_bound):
            raise ValueError(f"accel_bound: {accel_bound!r} must be a function of speed or None")
        self.accel_bound = accel_bound
        self.guard_cap = SafetyGuard() if guard_cap == "default" else guard_cap
        self._guard_fed = -math.inf
        self.guard_capped_steps = 0
        self.reanchor_m = reanchor_m
        self.reanchors = 0
        if perception_timeout is not None and not (math.isfinite(perception_timeout) and perception_timeout > 0):
            raise ValueError(f"perception_timeout: {perception_timeout!r} must be > 0 s (or None)")
        self.perception_timeout = perception_timeout
        self.perception_timeouts = 0
        self._perception_stale = False
        for name, value in (("resume_after", resume_after), ("resume_jerk", resume_jerk)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: {value!r} must be > 0")
        self.resume_after, self.resume_jerk = resume_after, resume_jerk
        self.resumes = 0
        self._own_accel = 0.0
        self._ramp: tuple[float, float] | None = None     # (time, acceleration) u_d ramps from after a resume
        self.gain_schedule = gain_schedule
        self._last_term: dict[int, float] = {}                 # link index -> its newest term (designed gains)
        self._fading: dict[int, tuple[float, float]] = {}      # link index -> (time its data went, last term)

    # ---- inputs --------------------------------------------------------------------------------
    def add_state(self, t: float, position: float, speed: float, acceleration: float = 0.0) -> None:
        """Own measured state at ``t`` (the acceleration is used only where u_d resumes from it)."""
        self.own.add(t, position, speed)
        if math.isfinite(acceleration):
            self._own_accel = float(acceleration)

    def add_radar(self, t: float, rng: float, range_rate: float, valid: bool) -> None:
        """Radar range [m] and range rate [m/s] to the vehicle right ahead, measured at ``t``."""
        if valid and math.isfinite(rng) and math.isfinite(range_rate):
            self._hold(t, ("radar", t, rng, range_rate))
        elif not valid:
            self._hold(t, ("radar_none", t))   # the radar works and sees nothing ahead: an open road

    def add_bsm(self, source: int, generation_time: float, road_position: float, speed: float,
                received: float | None = None) -> None:
        """A BSM of ``source`` generated at ``generation_time`` (received at ``received``, default the same)."""
        if not (math.isfinite(road_position) and math.isfinite(speed)):
            return
        self._hold(generation_time if received is None else received,
                   ("bsm", source, generation_time, road_position, speed))

    def hold_assignment(self, stamp: float, assignment: Mapping[int, tuple[int, float]], delay: float) -> None:
        """Perception mode: point links at senders, {link index: (source, length sum)} from the perception
        report stamped ``stamp``, applied by :meth:`assign` at the first step at or after ``stamp + delay``.

        Like radar and BSM data the reports are used by stamp, not by arrival, so a lockstep run does not
        depend on when perception's reports happen to arrive (it runs at its own pace beside the lockstep
        chain); a report arriving after the step that should have applied it is applied at the next one. It is
        counted in ``late_inputs["perception"]`` when it assigns other senders than the report before it
        (they arrive in stamp order, from one publisher): only then did a step use other slots than in an exact
        run. A late report that repeats the one before (the usual case: perception re-sends its decisions at
        10 Hz) is counted in :attr:`late_reports_without_effect`. The changes made are in
        :attr:`assignment_events`.
        """
        if not (math.isfinite(delay) and delay >= 0):
            raise ValueError(f"delay: {delay!r} must be >= 0 s")
        self.late_inputs.setdefault("perception", 0)
        if stamp > self.newest_report_stamp:
            self.newest_report_stamp = stamp
            self._perception_stale = False
        assignment = dict(assignment)
        before = self._last_assignment
        if before is None:
            before = {i: (self.links[i].source, self.links[i].length_sum) for i in assignment}
        self._last_assignment = assignment
        due = stamp + delay - self.input_delay
        if due <= self._cut and all(_same_slot(before.get(i), a) for i, a in assignment.items()):
            self.late_reports_without_effect += 1
            return                                    # the slots hold (or are about to hold) just that
        self._hold(due, ("assign", stamp, assignment))

    def reports_complete(self, t: float, delay: float, period: float) -> bool:
        """Perception mode in lockstep: True when every report that applies at the step at ``t`` (stamped at or
        before ``t - delay``, see :meth:`hold_assignment`) has arrived, so the step is the one of an exact run.

        Reports come in stamp order from one publisher, at least ``period`` apart (perception ticks every 0.1 s
        of state time): once the newest is stamped later than ``t - delay - period``, the next one is stamped
        later than ``t - delay`` and applies only after this step. Before the first report: False.
        """
        if not (math.isfinite(period) and period > 0):
            raise ValueError(f"period: {period!r} must be > 0 s")
        return self.newest_report_stamp + period - 1e-6 > t - delay + 1e-9

    def take_slot_changes(self) -> list[dict]:
        """The slot changes applied since the last call, as {"time": report stamp (or the expiry's step),
        "link_length": the slot's, "sender": the new source, None for an emptied slot}."""
        out, self.assignment_events = self.assignment_events, []
        return [{"time": stamp, "link_length": self.links[k].link_length,
                 "sender": None if source == NO_SOURCE else int(source)} for stamp, k, source in out]

    def _hold(self, stamp: float, item: tuple) -> None:
        if stamp <= self._cut:
            self.late_inputs[{"bsm": "bsm", "assign": "perception"}.get(item[0], "radar")] += 1
        bisect.insort(self._pending, (stamp, self._seq, item))
        self._seq += 1

    def _release(self, t: float) -> None:
        """Move held data stamped at or before t - input_delay into the histories."""
        cut = t - self.input_delay + 1e-9
        self._cut = max(self._cut, cut)
        k = 0
        while k < len(self._pending) and self._pending[k][0] <= cut:
            item = self._pending[k][2]
            if item[0] == "radar":
                self.radar.add(*item[1:])
            elif item[0] == "radar_none":
                self._radar_none_t = max(self._radar_none_t, item[1])
            elif item[0] == "assign":
                # a report older than the timeout when due has expired (see _expire_assignments)
                if self.perception_timeout is None or t - item[1] <= self.perception_timeout + 1e-9:
                    for index, (source, length_sum) in item[2].items():
                        if self.assign(index, source, length_sum):
                            self.assignment_events.append((item[1], index, source))
            else:
                self.bsm.setdefault(item[1], SampleHistory(self._horizon)).add(*item[2:])
            k += 1
        del self._pending[:k]

    def _expire_assignments(self, t: float) -> None:
        """Empty every V2V slot once the newest perception report is older than ``perception_timeout``."""
        if (self.perception_timeout is None or self.newest_report_stamp == -math.inf
                or t - self.newest_report_stamp <= self.perception_timeout + 1e-9):
            return
        if not self._perception_stale:
            self._perception_stale = True
            self.perception_timeouts += 1
        # every step while stale: an older report arriving late fills none
        self.assignment_events += [(t, index, NO_SOURCE) for index in self.empty_slots()]
        # a late report repeating the old decision changes a slot again
        self._last_assignment = {i: (NO_SOURCE, 0.0) for i, lk in enumerate(self.links) if lk.source != RADAR}

    def empty_slots(self) -> list[int]:
        """Perception mode: empty every V2V link slot (the radar link stays); the indices that changed."""
        return [i for i, lk in enumerate(self.links) if lk.source != RADAR and self.assign(i, NO_SOURCE, 0.0)]

    def assign(self, index: int, source: int, length_sum: float) -> bool:
        """Point link ``index`` at another sender (perception mode); NO_SOURCE empties it. True if changed."""
        old = self.links[index]
        if old.source == RADAR:
            raise ValueError(f"link {index} is the radar link; its source cannot change")
        if _same_slot((old.source, old.length_sum), (source, length_sum)):
            return False
        self.links[index] = PlannerLink(source, old.alpha, old.beta, old.delay, old.link_length, length_sum)
        return True

    # ---- law -----------------------------------------------------------------------------------
    @staticmethod
    def _motion_at(hist: SampleHistory, t: float) -> tuple[float, float]:
        """(position, speed) at t; before the first sample, constant-speed motion through it."""
        oldest = hist.oldest
        if t < oldest:
            s0, v0 = hist.values_at(oldest)
            return s0 + v0 * (t - oldest), v0
        return hist.values_at(t)

    def _ahead(self, link: PlannerLink, t: float):
        """(s_j - sum l, v_j, excess, age) at t for the link's source, or None without data."""
        if link.source == RADAR:
            if not len(self.radar) or not len(self.own):
                return None
            r = self.radar.at(t)
            rng, rate = r.values
            s, v = self._motion_at(self.own, t)
            return s + rng, v + rate, r.excess, self.radar.newest
        hist = self.bsm.get(link.source)
        if hist is None or not len(hist):
            return None
        b = hist.at(t)
        s_j, v_j = self._motion_at(hist, t) if t < hist.oldest else b.values
        return s_j - link.length_sum, v_j, b.excess, hist.newest

    def _open_road(self) -> bool:
        """The newest radar message said 'no target' (later than any measured range)."""
        return self._radar_none_t > (self.radar.newest if len(self.radar) else -math.inf)

    def _supervise(self, t: float, open_road: bool) -> None:
        """Decide which links the law uses at t (stale V2V links drop out, rejoin after the hysteresis);
        ``open_road``: :meth:`_open_road` at t."""
        for lk in self.links:
            hist = self.radar if lk.source == RADAR else self.bsm.get(lk.source)
            age = t - hist.newest if hist is not None and len(hist) else math.inf
            if lk.source == RADAR and open_road:
                age = t - self._radar_none_t
            self._in_use[lk.source] = self.supervisor.update(t, lk.source, lk.delay, age)
            if self.delays is not None:
                self.delays.observe(t, lk.source, age)

    def _law(self, t: float, use_desired: bool, statuses: list[LinkStatus] | None,
             ahead_at: dict | None = None, open_road: bool | None = None) -> float:
        """(2.12) at t on the desired (``use_desired``) or the own delayed state; ``ahead_at`` (link index ->
        what :meth:`_ahead` gave) shares the sources' delayed states between the two calls of one step;
        ``open_road``: :meth:`_open_road` at t (None: asked here)."""
        total = 0.0
        if not self._in_use.get(RADAR, True) and any(lk.source == RADAR for lk in self.links):
            # nothing measured about the vehicle right ahead: slow down gently instead of trusting old data
            for lk in self.links:
                if statuses is not None:
                    statuses.append(LinkStatus(lk, False, math.inf, 0.0))
            if not len(self.radar) and t - self._t0 <= self.supervisor.timeout_s:
                # the first steps, before any radar sample was due (lockstep releases one a step after its
                # stamp): nothing was lost yet, so hold the speed rather than brake at the start of every run
                return 0.0
            return -self.radar_lost_decel if (self._vd if use_desired else self.own.values_at(t)[1]) > 0 else 0.0
        fade_s = self.gain_schedule.blend_s if self.gain_schedule is not None else 0.0
        in_use = self._in_use
        own = self.desired if use_desired else self.own
        rp = self.rp
        v_max, h_st, h_go, linear = rp.v_max, rp.h_st, rp.h_go, rp.shape == "linear"
        open_road = (self._open_road() if open_road is None else open_road) and in_use.get(RADAR, True)
        for k, lk in enumerate(self.links):
            td = t - lk.delay
            if open_road and lk.source == RADAR:
                # nothing ahead within radar range: the distance term of an unbounded gap (2.9), no speed term
                v_i = self._motion_at(own, td)[1]
                total += lk.alpha * (self._open_road_speed - v_i)
                if statuses is not None:
                    statuses.append(LinkStatus(lk, True, t - self._radar_none_t, 0.0))
                continue
            if ahead_at is not None and k in ahead_at:
                ahead = ahead_at[k]
            else:
                ahead = self._ahead(lk, td) if in_use.get(lk.source, True) else None
                if ahead_at is not None:
                    ahead_at[k] = ahead
            if ahead is None:
                if fade_s > 0:
                    total += self._fading_term(k, t, fade_s, use_desired)
                if statuses is not None:
                    hist = self.radar if lk.source == RADAR else self.bsm.get(lk.source)
                    age = t - hist.newest if hist is not None and len(hist) else math.inf
                    statuses.append(LinkStatus(lk, False, age, 0.0))
                continue
            s_j_rear, v_j, excess, newest = ahead
            s_i, v_i = self._motion_at(own, td)
            # one link on floats: link_terms' scalar branch, called directly; the summed lengths are passed
            # separately there and s_j_rear already has them removed
            term = float(link_term(lk.alpha, lk.beta, s_i, v_i, s_j_rear, v_j, lk.link_length, 0.0,
                                   v_max, h_st, h_go, linear))
            total += term
            if fade_s > 0 and use_desired:
                self._last_term[k] = term
                self._fading.pop(k, None)
            if statuses is not None:
                statuses.append(LinkStatus(lk, True, t - newest, excess))
        return total

    def _fading_term(self, k: int, t: float, fade_s: float, record: bool) -> float:
        """What link ``k`` adds to the law while it has no data: its last term, faded linearly to zero over
        ``fade_s`` from the step its data went (a slot that perception empties or a link that drops out would
        otherwise step u_d by its whole term; the gain schedule blends gain changes over the same time).
        ``record`` (the law on the desired state) starts the fade; the law on the actual state only reads it."""
        if k not in self._last_term:
            return 0.0
        t_lost, term = self._fading.get(k, (t, self._last_term[k]))
        weight = 1.0 - (t - t_lost) / fade_s
        if record:
            if weight <= 0.0:
                del self._last_term[k]
                self._fading.pop(k, None)
                return 0.0
            self._fading[k] = (t_lost, term)
        return term * max(weight, 0.0)

    def _guard_limit(self, t: float, own_v: float, open_road: bool) -> float:
        """The guard's acceleration limit on the planner's newest released radar sample (inf: no cap); ``own_v``:
        the own speed at t, ``open_road``: :meth:`_open_road` at t."""
        g = self.guard_cap
        if g is None or not len(self.radar) or open_road:
            return math.inf
        tr = self.radar.newest
        rng, rate = self.radar.values_at(tr)
        if tr > self._guard_fed:
            # own acceleration at the radar time from the own history (the guard's lead estimate needs it)
            a_own = (self.own.values_at(tr)[1] - self.own.values_at(tr - 0.1)[1]) / 0.1
            g.observe_radar(tr, rate, a_own)
            self._guard_fed = tr
        if t - tr >= 0.5:
            return math.inf
        return g.decide(own_v, rng, rate).accel_limit

    def _schedule_gains(self, t: float) -> None:
        """Set every link's (alpha, beta) from the gain schedule for the links in use now."""
        for k, (a, b) in self.gain_schedule.update(t, self.links, self._in_use, self._vd, self.delays).items():
            lk = self.links[k]
            if lk.alpha != a or lk.beta != b:
                self.links[k] = replace(lk, alpha=a, beta=b)

    def step(self, t: float) -> PlanStep:
        """Advance the desired state to ``t`` (needs an own state at or before t) and return the plan."""
        if not len(self.own):
            raise LookupError("no own vehicle state yet")
        self._release(t)
        self._expire_assignments(t)
        s_now, v_now = self.own.values_at(t)      # the own state at t (the step adds no own sample)
        if self._t is None:
            s, v = s_now, v_now
            self._t, self._sd, self._vd = t, s, v
            self._t0 = t
            # constant-speed history of x_d before the start (constant initial history)
            self.desired.add(t - self._horizon, s - v * self._horizon, v)
            self.desired.add(t, s, v)
        statuses: list[LinkStatus] = []
        if t > self._t:
            # (2.2): s_d' = v_d, v_d' = u_d, with the u_d published at the previous step (explicit)
            dt = t - self._t
            self._sd, self._vd = desired_state_step(self._sd, self._vd, self._u, dt)
            self._t = t
            self.desired.add(t, self._sd, self._vd)
            if dt > self.resume_after:
                self.desired.shift(s_now - self._sd, v_now - self._vd)
                self._sd, self._vd = s_now, v_now
                self._ramp = (t, self._own_accel)
                self.resumes += 1
            elif self.reanchor_m > 0 and abs(s_now - self._sd) > self.reanchor_m:
                ds, dv = s_now - self._sd, v_now - self._vd
                self.desired.shift(ds, dv)
                self._sd, self._vd = s_now, v_now
                self.reanchors += 1
        open_road = self._open_road()         # the radar history does not change during the step
        self._supervise(t, open_road)
        if self.gain_schedule is not None:
            self._schedule_gains(t)
        lo, hi = self.accel_limits
        if self.accel_bound is not None:
            b_lo, b_hi = self.accel_bound(self._vd)
            lo, hi = max(lo, b_lo), min(hi, b_hi)
        cap = self._guard_limit(t, v_now, open_road)
        if cap < hi:
            hi = max(cap, 0.0)
            self.guard_capped_steps += 1
        ahead_at: dict = {}
        a_d = min(max(self._law(t, True, statuses, ahead_at, open_road), lo), hi)
        if self._ramp is not None:
            t_r, a_r = self._ramp
            width = self.resume_jerk * (t - t_r)
            ramped = min(max(a_d, a_r - width), a_r + width)
            self._ramp = None if ramped == a_d else self._ramp
            a_d = min(max(ramped, lo), hi)
        self._u = a_d
        a_act = self._law(t, False, None, ahead_at, open_road)
        gap = math.nan
        if len(self.radar):
            rng = self.radar.values_at(t)[0]
            gap = rng + s_now - self._sd
        return PlanStep(t, self._sd, self._vd, a_d, a_act, gap, statuses)
