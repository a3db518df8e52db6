"""The lockstep protocol between the sim, planning and execution, without rclpy.

In lockstep the sim publishes one state, waits for execution's command of that stamp, and only then steps the
world; planning answers each state with a plan of its stamp, execution answers it with a command computed from
that plan. The pieces here make each answer depend on stamps, not on wall-time luck:

- :class:`ResentStateFilter`: a state the sim resent (it waited longer than ``lockstep_resend_s``) gets the answer
  already given again, an older one nothing; a controller never steps twice at one time or backwards.
- :class:`PerceptionWait`: planning (perception links) holds a state until the reports its step needs are there,
  for a bounded wall time.
- :class:`PlanHold`: planning's newest plan, held until its subscribers hear it, then sent.
- :class:`PlanWait`: execution holds a state until the plan of its stamp is there, for a bounded wall time.
- :class:`RadarDelayQueue`: inputs used from one input delay after their stamp, in stamp order (in lockstep a
  sample of step k-1 has surely arrived by step k, so what a step sees does not depend on delivery timing).
- :class:`GuardGate`: the safety guard's own view of the vehicle ahead, from the radar, used only while recent.
- :class:`DeadlineAccount`: execution's realtime accounting (plan age at use, late answers, dropped states, pauses).

Stamps are float seconds (a ``builtin_interfaces/Time`` converted by the node shell; the same message always
gives the same float, and 50 Hz states stay distinct at any epoch). Wall time comes from an injected ``clock``
(a callable returning seconds, ``time.monotonic`` by default), so the waits are testable without sleeping.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

Clock = Callable[[], float]

# A sample stamped exactly one input delay before the step is due in that step: t - delay is computed in float
# and can land a rounding error below the stamp it should equal.
STAMP_TOLERANCE_S = 1e-9
# The guard acts on the radar's view of the vehicle ahead only while it is this recent: an older track (a radar
# that stopped answering, a target lost without an invalid sample) is dropped rather than used. At a closing
# speed of 10 m/s a 0.5 s old range is 5 m off, more than the 3 m minimum gap the guard keeps; at the radar's
# 20 Hz it is ten samples missed in a row.
GUARD_RADAR_FRESH_S = 0.5

NEW = "new"            # a state newer than every one answered or waiting: step it
REPEAT = "repeat"      # the state just answered, resent: send the same answer again
OLDER = "older"        # a state older than the one answered: nothing
WAITING = "waiting"    # the state that waits (for reports, for its plan), resent, or an older one: nothing


class ResentStateFilter:
    """Classify each received state against the newest one answered (and the one waiting, if any).

    The sim resends a state when no command came within ``lockstep_resend_s``; a node that stepped it again
    would step its controller twice at one time (or backwards), and lockstep would no longer be exact.
    """

    def __init__(self) -> None:
        self.answered: float | None = None     # stamp of the newest state answered
        self.duplicates = 0                    # states classified as anything but NEW

    def classify(self, stamp: float, waiting: float | None = None) -> str:
        """NEW, REPEAT (``stamp`` is the one answered), OLDER (before it) or WAITING (at or before ``waiting``,
        the stamp of a state that waits to be stepped)."""
        if self.answered is not None and stamp <= self.answered:
            self.duplicates += 1
            return REPEAT if stamp == self.answered else OLDER
        if waiting is not None and stamp <= waiting:
            self.duplicates += 1
            return WAITING
        return NEW

    def answer(self, stamp: float) -> None:
        """The state of ``stamp`` has been answered (stepped)."""
        self.answered = stamp


@dataclass
class WaitStats:
    """How often and how long steps waited, in wall time."""

    steps: int = 0
    timeouts: int = 0
    max_ms: float = 0.0
    total_s: float = 0.0

    def add(self, waited_s: float, timed_out: bool) -> None:
        self.steps += 1
        self.total_s += waited_s
        self.max_ms = max(self.max_ms, waited_s * 1e3)
        self.timeouts += timed_out

    def as_dict(self) -> dict:
        return {"steps": self.steps, "timeouts": self.timeouts, "max_ms": self.max_ms, "total_s": self.total_s}


class PerceptionWait:
    """Planning with perception links: a state waits until the reports its step needs are there.

    The reports come from perception, outside the lockstep loop; a step that ran before them would use an older
    assignment and the run would depend on perception's pace. A state waits at most ``wait_s`` of wall time
    (``first_wait_s`` before any report arrived: perception may still be starting); after a wait ran out
    (perception silent) no state waits until a report arrives again, so a dead perception node slows nothing.

    Args:
        wait_s: the longest wait once reports have come [s]; 0: never wait.
        first_wait_s: the longest wait before the first report [s].
        clock: wall time [s].
    """

    def __init__(self, wait_s: float, first_wait_s: float, clock: Clock = time.monotonic) -> None:
        for name, value in (("perception_wait_s", wait_s), ("perception_first_wait_s", first_wait_s)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"parameter {name}: {value!r} must be >= 0 s")
        self.wait_s = float(wait_s)
        self.first_wait_s = float(first_wait_s)
        self.clock = clock
        self.item: Any = None            # the waiting state (whatever the caller steps later)
        self.stamp: float | None = None  # its stamp (None: nothing waits)
        self.since = 0.0
        self.silent = False              # a wait ran out: no waiting until the next report
        self.stats = WaitStats()

    @property
    def enabled(self) -> bool:
        return self.wait_s > 0

    def should_wait(self, complete: bool) -> bool:
        """Whether a new state whose reports are ``complete`` (or not) must wait."""
        return self.enabled and not self.silent and not complete

    def start(self, stamp: float, item: Any) -> None:
        """``item`` (the state of ``stamp``) waits from now."""
        self.stamp, self.item, self.since = stamp, item, self.clock()

    def report_arrived(self) -> None:
        """A report came: perception is not silent (the caller then checks whether the waiting state is complete)."""
        self.silent = False

    def expired(self, any_report: bool) -> bool:
        """True when a state waits longer than allowed (``any_report``: a report has ever arrived)."""
        limit = self.wait_s if any_report else self.first_wait_s
        return self.stamp is not None and self.clock() - self.since > limit

    def end(self, timed_out: bool) -> tuple[Any, float]:
        """Stop waiting: (the waiting item, seconds waited). ``timed_out``: it goes on without its reports, and
        no state waits until the next report."""
        item, waited = self.item, self.clock() - self.since
        self.item, self.stamp = None, None
        self.stats.add(waited, timed_out)
        if timed_out:
            self.silent = True
        return item, waited


class PlanHold:
    """Planning's newest plan, held until its subscribers hear it.

    A (re)started planner's first plans would reach execution before the recorder has matched the publisher;
    held until both hear it, the truck runs on the fallback meanwhile and the bag shows exactly that. Execution in
    lockstep waits for the held plan's stamp, so it is sent as soon as the gate opens.
    """

    def __init__(self) -> None:
        self.plan: Any = None
        self.sent = False
        self.held = 0          # plans held when made (nobody heard them yet)
        self.released = 0      # held plans sent later, once the gate opened

    def new(self, plan: Any, ready: bool) -> Any:
        """Keep ``plan`` as the newest; return it if it may go out now (``ready``: the gate is open), else None."""
        self.plan, self.sent = plan, ready
        if not ready:
            self.held += 1
            return None
        return plan

    def resend(self, ready: bool) -> Any:
        """The newest plan again (its state was resent), or None while the gate is closed."""
        if self.plan is None or not ready:
            return None
        self.sent = True
        return self.plan

    def release(self, ready: bool) -> Any:
        """The held plan once the gate opens (None otherwise)."""
        if self.plan is None or self.sent or not ready:
            return None
        self.sent = True
        self.released += 1
        return self.plan


class PlanWait:
    """Execution in lockstep: a state waits for the plan of its stamp.

    While planning is alive, a state is answered when its plan arrives, or after ``wait_s`` with the newest plan
    (``first_wait_s`` before any plan: a starting planner holds its plans until it is heard); once a state has
    waited that long in vain, planning counts as silent and states are answered at once (the fallback) until a
    plan comes again. Silence is a state that went unplanned, not wall time since the last plan: while the sim
    itself stands still (a stalled or held sim, a starved machine) no state asks for a plan, and the first state
    after it still waits for its own. Outside lockstep every state is answered at once. A state is answered only while the output gate
    is open (the sim and the recorder hear the commands); it stays pending until then.

    Args:
        lockstep: wait for the plan of each state's stamp.
        wait_s: the longest wait for a plan [s].
        first_wait_s: the longest wait before the first plan [s].
        clock: wall time [s].
    """

    def __init__(self, lockstep: bool, wait_s: float, first_wait_s: float, clock: Clock = time.monotonic) -> None:
        for name, value in (("lockstep_wait_s", wait_s), ("lockstep_first_plan_wait_s", first_wait_s)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"parameter {name}: {value!r} must be >= 0 s")
        self.lockstep = bool(lockstep)
        self.wait_s = float(wait_s)
        self.first_wait_s = float(first_wait_s)
        self.clock = clock
        self.item: Any = None              # the pending state
        self.stamp: float | None = None    # its stamp (None: nothing pending)
        self.since = 0.0                   # wall time it arrived
        self.plan_stamp: float | None = None
        self.plan_wall: float | None = None   # wall time of the newest plan (None: none yet)
        self.held = False                  # the gate was closed when the state was due
        self.unmatched = 0                 # lockstep states answered without the plan of their stamp
        self.silent = False                # the newest answered state had no plan of its stamp, and none came since

    def plan_arrived(self, stamp: float) -> bool:
        """A plan of ``stamp`` came; True when the pending state waits for exactly it (answer now)."""
        self.plan_stamp, self.plan_wall = stamp, self.clock()
        self.silent = False
        return self.stamp is not None and self.stamp == stamp

    def state_arrived(self, stamp: float, item: Any) -> bool:
        """``item`` (the state of ``stamp``) is pending from now; True when it is to be answered at once."""
        self.stamp, self.item, self.since = stamp, item, self.clock()
        return not self.lockstep or self.silent or self.plan_stamp == stamp

    def due(self, ready: bool) -> bool:
        """True when the pending state waited too long, or was held and the gate (``ready``) is now open."""
        if self.stamp is None:
            return False
        wait = self.first_wait_s if self.lockstep and self.plan_wall is None else self.wait_s
        return self.clock() - self.since > wait or (self.held and ready)

    def take(self, ready: bool) -> tuple[Any, float] | None:
        """The pending state and the wall time it arrived, to answer now; None while the gate is closed (it stays
        pending) or nothing is pending. Counts a lockstep answer without the plan of its stamp."""
        self.held = not ready
        if self.held or self.stamp is None:
            return None
        item, stamp, since = self.item, self.stamp, self.since
        self.item, self.stamp = None, None
        if self.lockstep and self.plan_stamp != stamp:
            self.unmatched += 1
            self.silent = True
        return item, since


class RadarDelayQueue:
    """Samples used from ``delay_s`` after their stamp, released in stamp order.

    In lockstep a node's input of step k-1 has surely arrived by step k; a step at t uses what is stamped by
    t - delay, so it does not depend on which samples happened to be delivered before the state. A sample that
    arrives after the step that should have used it is still queued (used next) and counted as late.

    Args:
        delay_s: the input delay [s] (0: everything stamped by the step's time).
    """

    def __init__(self, delay_s: float = 0.0) -> None:
        if not (math.isfinite(delay_s) and delay_s >= 0):
            raise ValueError(f"parameter input_delay_s: {delay_s!r} must be >= 0 s")
        self.delay_s = float(delay_s)
        self._queue: list[tuple[float, Any]] = []
        self.cut = -math.inf     # newest stamp already released up to
        self.late = 0            # samples stamped at or before a cut already made

    def push(self, stamp: float, item: Any) -> None:
        """Queue ``item`` of ``stamp``."""
        if stamp <= self.cut:
            self.late += 1
        self._queue.append((stamp, item))

    def release(self, t: float) -> list[Any]:
        """The queued items stamped at or before ``t - delay_s``, oldest first (removed from the queue)."""
        cut = t - self.delay_s + STAMP_TOLERANCE_S
        self.cut = max(self.cut, cut)
        if not self._queue:
            return []           # most steps (radar at 20 Hz, steps at 50 Hz)
        ready = sorted((e for e in self._queue if e[0] <= cut), key=lambda e: e[0])
        self._queue = [e for e in self._queue if e[0] > cut]
        return [item for _, item in ready]


@dataclass(frozen=True)
class RadarView:
    """The guard's newest valid radar sample."""

    time: float
    range: float
    range_rate: float


class GuardGate:
    """The safety guard fed with its own radar view, asked only while that view is recent.

    ``guard`` is a :class:`ccc_ros.execution.safety_guard.SafetyGuard` (anything with ``observe_radar(t,
    range_rate, own_accel)`` and ``decide(v, range, range_rate)``). An invalid sample (no target) clears the
    view; a view older than ``fresh_s`` is not used (see GUARD_RADAR_FRESH_S).
    """

    def __init__(self, guard, enabled: bool = True, fresh_s: float = GUARD_RADAR_FRESH_S) -> None:
        self.guard = guard
        self.enabled = bool(enabled)
        self.fresh_s = float(fresh_s)
        self.view: RadarView | None = None

    def observe(self, stamp: float, range_m: float, range_rate: float, valid: bool, own_accel: float) -> None:
        """One radar sample, in stamp order (as :meth:`RadarDelayQueue.release` gives them)."""
        if valid:
            self.view = RadarView(stamp, range_m, range_rate)
            self.guard.observe_radar(stamp, range_rate, own_accel)
        else:
            self.view = None

    def decide(self, t: float, speed: float):
        """The guard's decision at ``t`` for own ``speed``, or None (disabled, no target, or the view too old)."""
        view = self.view
        if not self.enabled or view is None or not t - view.time < self.fresh_s:
            return None
        return self.guard.decide(speed, view.range, view.range_rate)

    def accel_limit(self, t: float, speed: float) -> float:
        """The acceleration the command may not exceed [m/s^2] (inf when the guard does not act)."""
        decision = self.decide(t, speed)
        return math.inf if decision is None else decision.accel_limit


def _quantiles(x, scale: float) -> dict:
    x = np.asarray(x, dtype=float) * scale
    if not x.size:
        return {}
    return {"n": int(x.size), "mean": float(x.mean()), "std": float(x.std()), "p1": float(np.percentile(x, 1)),
            "p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(x.max())}


@dataclass
class DeadlineAccount:
    """Execution's realtime accounting: states that went by unanswered (the reader keeps only the newest),
    wall-time pauses between states, the plan's age at use, answers later than one step, loop timing.

    Args:
        step_s: the control step [s] (a state is one step after the previous one).
        pause_log_s: a wall-time gap between two states this long counts as a pause [s].
    """

    step_s: float
    pause_log_s: float
    dropped_states: int = 0
    pauses: list = field(default_factory=list)
    plan_age: list = field(default_factory=list)     # state time - plan stamp at each command [s]
    old_plan: int = 0                                # commands from a plan older than one step
    answered_late: int = 0                           # commands published more than one step after their state
    t_pub: list = field(default_factory=list)        # wall time of every command
    stamps: list = field(default_factory=list)       # its stamp
    cost: list = field(default_factory=list)         # wall time of the controller step [s]
    latency: list = field(default_factory=list)      # state received -> command published [s]
    _last_t: float | None = None
    _last_wall: float | None = None

    def state_read(self, t: float, now: float) -> dict | None:
        """A state of stamp ``t`` read at wall time ``now``: counts the states missed since the last one; returns
        the pause ({"t", "wall_gap_s", "dropped_states"}) when the wall-time gap was at least ``pause_log_s``."""
        pause = None
        if self._last_t is not None:
            missed = int(round((t - self._last_t) / self.step_s)) - 1
            if missed > 0:
                self.dropped_states += missed
            gap = now - self._last_wall
            if gap > self.pause_log_s:
                pause = {"t": t, "wall_gap_s": gap, "dropped_states": max(0, missed)}
                self.pauses.append(pause)
        self._last_t, self._last_wall = t, now
        return pause

    def command(self, t: float, plan_time: float | None, cost_s: float, since: float, now: float) -> None:
        """A command of stamp ``t`` went out at ``now`` for a state that arrived at ``since``, from the plan of
        ``plan_time`` (None: no plan), its controller step taking ``cost_s``."""
        self.cost.append(cost_s)
        if plan_time is not None:
            age = t - plan_time
            self.plan_age.append(age)
            self.old_plan += age > self.step_s + 1e-6
        self.t_pub.append(now)
        self.stamps.append(t)
        self.latency.append(now - since)
        self.answered_late += now - since > self.step_s

    def stats(self) -> dict:
        """{"deadlines": …, "timing": …} for the stats file."""
        wall = np.diff(self.t_pub) if len(self.t_pub) > 1 else []
        stamps = np.diff(self.stamps) if len(self.stamps) > 1 else []
        return {"deadlines": {"plan_age_ms": _quantiles(self.plan_age, 1e3), "commands_from_old_plan": self.old_plan,
                              "answered_late": self.answered_late, "dropped_states": self.dropped_states,
                              "pauses": self.pauses[:100], "n_pauses": len(self.pauses)},
                "timing": {"period_wall_ms": _quantiles(wall, 1e3), "period_stamp_ms": _quantiles(stamps, 1e3),
                           "step_cost_us": _quantiles(self.cost, 1e6),
                           "state_to_command_ms": _quantiles(self.latency, 1e3),
                           "sim_time_s": float(self.stamps[-1] - self.stamps[0]) if self.stamps else 0.0}}
