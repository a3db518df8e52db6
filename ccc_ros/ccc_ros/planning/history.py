"""Time-stamped sample histories read at past instants (the delayed arguments t - xi of (2.12))."""
from __future__ import annotations

import bisect


class Lookup:
    """Values at the asked time and how the history could answer.

    ``excess`` > 0 means the asked time is newer than the newest sample by that much [s]: the freshest sample
    was used instead. ``age`` is how old the newest sample is relative to ``now``. A slotted plain class: the
    planner makes several per step, and a frozen dataclass's constructor costs more than the lookup.
    """

    __slots__ = ("values", "excess")

    def __init__(self, values: tuple[float, ...], excess: float) -> None:
        self.values = values
        self.excess = excess

    def __repr__(self) -> str:
        return f"Lookup(values={self.values!r}, excess={self.excess!r})"


class SampleHistory:
    """Samples (t, v1, v2, ...) kept sorted by t, read by linear interpolation; older ones are pruned.

    Out-of-order arrivals (radio jitter) are inserted in place; a repeated time replaces the old sample.

    Args:
        horizon: how far back [s] from the newest sample to keep.
    """

    def __init__(self, horizon: float) -> None:
        self.horizon = horizon
        self._t: list[float] = []
        self._v: list[tuple[float, ...]] = []

    def __len__(self) -> int:
        return len(self._t)

    @property
    def newest(self) -> float | None:
        """Time of the newest sample, or None when empty."""
        return self._t[-1] if self._t else None

    @property
    def oldest(self) -> float | None:
        """Time of the oldest kept sample, or None when empty."""
        return self._t[0] if self._t else None

    def add(self, t: float, *values: float) -> None:
        """Insert a sample."""
        ts = self._t
        if not ts or t > ts[-1]:        # in time order, the usual case
            ts.append(t)
            self._v.append(values)
        else:
            k = bisect.bisect_left(ts, t)
            if k < len(ts) and ts[k] == t:
                self._v[k] = values
            else:
                ts.insert(k, t)
                self._v.insert(k, values)
        cut = bisect.bisect_left(ts, ts[-1] - self.horizon)
        if cut > 1:
            del self._t[:cut - 1]
            del self._v[:cut - 1]

    def at(self, t: float) -> Lookup:
        """Values at ``t``: interpolated inside the history, the oldest before it, the newest after it."""
        ts = self._t
        if ts and t >= ts[-1]:
            return Lookup(self._v[-1], t - ts[-1])
        return Lookup(self.values_at(t), 0.0)

    def values_at(self, t: float) -> tuple[float, ...]:
        """:meth:`at`'s values alone (no :class:`Lookup`), for the callers that do not ask about the excess."""
        ts = self._t
        if not ts:
            raise LookupError("empty history")
        if t >= ts[-1]:
            return self._v[-1]
        if t <= ts[0]:
            return self._v[0]
        k = bisect.bisect_right(ts, t)
        t0, t1 = ts[k - 1], ts[k]
        w = (t - t0) / (t1 - t0)
        lo, hi = self._v[k - 1], self._v[k]
        if len(lo) == 2:        # (position, speed), the planner's histories: the same arithmetic unrolled
            return lo[0] + w * (hi[0] - lo[0]), lo[1] + w * (hi[1] - lo[1])
        return tuple([a + w * (b - a) for a, b in zip(lo, hi)])

    def shift(self, *offsets: float) -> None:
        """Add ``offsets`` to every kept sample (re-anchoring a whole trajectory, its past included)."""
        self._v = [tuple(a + b for a, b in zip(v, offsets)) for v in self._v]
