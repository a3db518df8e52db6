"""Link supervision for degraded V2V: drop a link whose data went stale, rejoin it after a hysteresis."""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass


@dataclass(frozen=True)
class LinkEvent:
    """A link left or rejoined the law at ``time``."""

    time: float
    source: int
    active: bool
    age: float


class LinkSupervisor:
    """Per link: in use while its newest sample is younger than delay + timeout; back in use only after
    its data has been fresh again for ``rejoin_s`` without a break (hysteresis, so a flapping radio does not
    make the law switch at every packet).

    Args:
        timeout_s: [s] allowed age beyond the link's delay (default 0.3 s = 3 BSM periods).
        rejoin_s: [s] how long data must stay fresh before a dropped link is used again (default 1.0 s).
    """

    def __init__(self, timeout_s: float = 0.3, rejoin_s: float = 1.0) -> None:
        for name, value in (("timeout_s", timeout_s), ("rejoin_s", rejoin_s)):
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name}: {value!r} must be >= 0 s")
        self.timeout_s = timeout_s
        self.rejoin_s = rejoin_s
        self._active: dict[int, bool] = {}
        self._fresh_since: dict[int, float | None] = {}
        self.events: list[LinkEvent] = []

    def update(self, t: float, source: int, delay: float, age: float) -> bool:
        """Whether the link from ``source`` is used at ``t``, given its newest data's ``age`` (inf = none)."""
        fresh = age <= delay + self.timeout_s
        active = self._active.get(source)
        if active is None:                      # never used yet: in use as soon as it has fresh data
            if fresh:
                self._active[source] = True
            return fresh
        if active and not fresh:
            active = False
            self._fresh_since[source] = None
            self.events.append(LinkEvent(t, source, False, age))
        elif not active:
            if not fresh:
                self._fresh_since[source] = None
            else:
                since = self._fresh_since.get(source)
                if since is None:
                    self._fresh_since[source] = since = t
                if t - since >= self.rejoin_s - 1e-9:
                    active = True
                    self.events.append(LinkEvent(t, source, True, age))
        self._active[source] = active
        return active

    def take_events(self) -> list[LinkEvent]:
        """The events since the last call."""
        out, self.events = self.events, []
        return out


class LinkDelayMonitor:
    """Per link: the measured information delay, the largest age of its newest sample at use (BSM generation,
    or the radar's measurement, to the planner's step) over the last ``window_s``.

    The law evaluates a link at its configured delay xi (2.12); while the newest sample is younger than xi that
    is the loop's delay, and once it is older the law runs on the newest sample, so the loop's delay is that age.
    The design therefore takes max(xi, :meth:`delay`) (:meth:`GainSchedule.link_set
    <ccc_ros.planning.gain_schedule.GainSchedule.link_set>`). The window's maximum, not the newest age, because
    the age saw-tooths over each broadcast period.

    Args:
        window_s: [s] how far back the maximum reaches (default 1 s: ten BSM periods).
    """

    def __init__(self, window_s: float = 1.0) -> None:
        if not (math.isfinite(window_s) and window_s > 0):
            raise ValueError(f"window_s: {window_s!r} must be > 0 s")
        self.window_s = window_s
        self._ages: dict[int, deque] = {}      # source -> (t, age) with decreasing ages (the window's maxima)

    def observe(self, t: float, source: int, age: float) -> None:
        """The age [s] of ``source``'s newest sample at ``t`` (inf: none; not counted)."""
        if not math.isfinite(age):
            return
        q = self._ages.get(source)
        if q is None:
            q = self._ages[source] = deque()
        while q and q[-1][1] <= age:
            q.pop()
        q.append((t, age))
        while q[0][0] < t - self.window_s - 1e-9:
            q.popleft()

    def delay(self, source: int) -> float:
        """The largest age [s] of ``source``'s data over the window (0 before any)."""
        q = self._ages.get(source)
        return q[0][1] if q else 0.0
