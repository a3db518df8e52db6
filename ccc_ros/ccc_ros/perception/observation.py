"""What the truck's perception level sees at a tick, from the BSMs and radar it received (perception_node's inputs,
and the in-process loop's): no ROS here, so both use one implementation.

BSMs are used from the first tick at or after their reception, radar measurements from the first tick at or
after their stamp, both up to a cut (lockstep: the tick's time minus one control step, so everything stamped by
then has surely arrived); per sender the newest-generated BSM counts, and only while it is at most
``max_bsm_age_s`` old.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

from .link_posterior import LinkPosteriorConfig
from .pipeline import PipelineConfig


@dataclass(frozen=True)
class _Bsm:
    received: float
    generation: float
    road_position: float
    speed: float


class ObserverInputs:
    """The queues of received BSMs and radar measurements, and the pipeline's inputs at a tick."""

    def __init__(self, max_bsm_age_s: float = 0.3) -> None:
        if not (math.isfinite(max_bsm_age_s) and max_bsm_age_s > 0):
            raise ValueError(f"max_bsm_age_s: {max_bsm_age_s!r} must be > 0 s")
        self.max_bsm_age_s = max_bsm_age_s
        self._received: dict[int, deque] = {}   # per sender: BSMs not yet used, in reception order
        self._latest: dict[int, _Bsm] = {}      # per sender: the newest-generated BSM used so far
        self._radar: deque = deque()            # radar measurements not yet used, in stamp order
        self._track: tuple[float, float] | None = None   # (range, range rate) of the newest valid one

    def add_bsm(self, sender: int, received: float, generation: float, road_position: float, speed: float) -> None:
        """A BSM that passed the input gate (one without a road position says nothing here: dropped)."""
        if math.isfinite(road_position):
            self._received.setdefault(sender, deque()).append(_Bsm(received, generation, road_position, speed))

    def add_radar(self, stamp: float, rng: float, range_rate: float, valid: bool) -> None:
        """A radar measurement (``valid`` False: nothing tracked, the vehicle ahead is unknown from then on)."""
        self._radar.append((stamp, rng, range_rate, valid))

    def at(self, t: float, cut: float, own_position: float, own_speed: float) -> tuple[float, float, dict]:
        """The inputs of :meth:`PerceptionPipeline.update` at tick ``t`` from what arrived by ``cut``:
        (speed of the vehicle ahead = own speed + range rate, radar gap (both NaN without a target),
        {sender: (s_j − s_own [m], v_j [m/s])})."""
        while self._radar and self._radar[0][0] <= cut + 1e-9:
            _, rng, rate, valid = self._radar.popleft()
            self._track = (rng, rate) if valid else None
        gap, ahead_speed = (self._track[0], own_speed + self._track[1]) if self._track else (math.nan, math.nan)
        for sid, q in self._received.items():
            while q and q[0].received <= cut + 1e-9:
                m = q.popleft()
                old = self._latest.get(sid)
                if old is None or m.generation >= old.generation:
                    self._latest[sid] = m
        senders = {sid: (b.road_position - own_position, b.speed) for sid, b in self._latest.items()
                   if t - b.generation <= self.max_bsm_age_s}
        return ahead_speed, gap, senders


class TickSchedule:
    """The pipeline's 10 Hz ticks on the state stream: the first state, then the first one at or after each
    0.1 s of state time since (the detector's δt)."""

    def __init__(self, period_s: float = 0.1) -> None:
        self.period_s = period_s
        self._next: float | None = None

    def due(self, t: float) -> bool:
        """True when the state at ``t`` is a tick (and counts it)."""
        if self._next is None:
            self._next = t
        if t + 1e-9 < self._next:
            return False
        self._next += self.period_s
        return True


def sender_link_fields(report) -> dict:
    """A :class:`SenderReport` as the fields of a /perception/links SenderLink (all but ``temporary_id``):
    plain numbers, NaN-free (−1 or 0 where the pipeline has none), the link length counted from the truck."""
    r = report
    return {"causal": bool(r.causal), "lag_phase": r.lag_phase if math.isfinite(r.lag_phase) else -1.0,
            "concentration": float(r.concentration) if math.isfinite(r.concentration) else 0.0,
            "discrepancy": float(r.discrepancy) if math.isfinite(r.discrepancy) else 0.0,
            "link_length": link_length_from_truck(r.link_length), "converged": bool(r.converged),
            "model_a": [float(x) for x in r.model_a], "model_b": [float(x) for x in r.model_b],
            "prediction_rms": float(r.prediction_rms_mps) if math.isfinite(r.prediction_rms_mps) else -1.0}


def link_length_from_truck(n: int) -> int:
    """The pipeline's link length n (cars from the sender to the vehicle ahead) counted from the truck, n + 1:
    the number the law's average distance (2.15) divides by (0: not sized yet)."""
    return int(n) + 1 if n > 0 else 0


def truck_pipeline_config(method: str = "posterior", own_gap_is_traffic: bool = True, penetration: float = 0.0,
                          penetration_prior_mean: float | None = None,
                          calibrate_h_av: bool = False) -> PipelineConfig:
    """The perception level of a vehicle that measures its senders' distances from its own BSM position
    (perception_node's parameters of the same names; ``penetration_prior_mean`` None: the config's default)."""
    return PipelineConfig(calibrate_h_av=calibrate_h_av, distance_reference="observer", method=method,
                          posterior=LinkPosteriorConfig(own_gap_is_traffic=own_gap_is_traffic,
                                                        penetration=float(penetration),
                                                        penetration_prior_mean=penetration_prior_mean))
