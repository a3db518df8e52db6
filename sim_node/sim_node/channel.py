"""V2V channel model: latency, uniform jitter, Bernoulli packet loss and a range limit."""
from __future__ import annotations

import heapq
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ccc_ros.network import Channel


@dataclass(order=True)
class Delivery:
    """A packet that will reach the receiver at ``time``."""

    time: float
    seq: int
    sender: int = field(compare=False)
    payload: Any = field(compare=False)


class V2VChannel:
    """A broadcast channel to one receiver (the truck's radio).

    A packet is lost when sender and receiver are farther apart than ``range``, or by the loss model:
    Bernoulli (independently with probability ``loss``) or Gilbert-Elliott (per sender, a good/bad Markov chain
    with P(good→bad) = p, P(bad→good) = r = 1/burst_length, p = loss r / (1 - loss), every packet in the bad
    state lost: stationary loss ``loss``, mean burst ``burst_length`` packets). Otherwise it arrives after
    ``latency`` plus a uniform jitter in [0, jitter].
    Packets may overtake each other when the jitter exceeds the sending period, as on a real radio.

    Args:
        config: the scenario's channel block.
        rng: the random generator (seeded by the scenario seed, so runs are reproducible).
    """

    def __init__(self, config: Channel, rng: np.random.Generator) -> None:
        self.config = config
        self.rng = rng
        self._queue: list[Delivery] = []
        self._seq = 0
        self.sent = 0
        self.lost_random = 0
        self.lost_range = 0
        self.delivered = 0
        self._bad: dict[int, bool] = {}
        r = 1.0 / config.burst_length
        self._r = r
        self._p = config.loss * r / (1.0 - config.loss) if config.loss < 1.0 else 1.0

    def _lost(self, sender: int, u: float) -> bool:
        if self.config.model == "bernoulli":
            return u < self.config.loss
        bad = self._bad.get(sender)
        if bad is None:                       # start in the stationary distribution
            bad = u < self.config.loss
        else:
            bad = (u >= self._r) if bad else (u < self._p)
        self._bad[sender] = bad
        return bad

    def send(self, time: float, sender: int, payload: Any, distance: float) -> None:
        """Offer a packet generated at ``time`` by ``sender`` at ``distance`` [m] from the receiver."""
        self.sent += 1
        # draw both random numbers always, so one decision never shifts the random stream of another
        u_loss, u_jit = self.rng.random(2)
        if abs(distance) > self.config.range:
            self.lost_range += 1
            return
        if self._lost(sender, u_loss):
            self.lost_random += 1
            return
        heapq.heappush(self._queue, Delivery(time + self.config.latency + u_jit * self.config.jitter,
                                             self._seq, sender, payload))
        self._seq += 1

    def deliver(self, now: float) -> list[Delivery]:
        """Pop every packet that has arrived by ``now``, in arrival order."""
        out = []
        while self._queue and self._queue[0].time <= now + 1e-9:
            out.append(heapq.heappop(self._queue))
        self.delivered += len(out)
        return out
