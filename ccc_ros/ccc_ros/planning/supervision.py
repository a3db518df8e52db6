"""Link supervision for degraded V2V: drop a link whose data went stale, rejoin it after a hysteresis."""
from __future__ import annotations

import math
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
