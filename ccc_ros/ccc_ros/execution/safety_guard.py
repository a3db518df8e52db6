"""Safety guard between planning and execution: whatever planning asks, keep a minimum gap and time to collision.

Independent of the planner (it reads the radar itself). With d = range - min_gap, the closing speed
w = -range_rate and the lead's acceleration a_lead (estimated from the range rate and own acceleration):
a lead braking (a_lead < -0.5 m/s^2) stops within D = v_lead^2 / (2 |a_lead|), so the truck must stop within
d + D: a_stop = -v^2 / (2 (d + D)); closing on the lead must end within d: a_close = -w^2 / (2 d).
a_req = min(a_stop, a_close) (only the terms that apply). The guard takes over when the time to collision
d / w falls below ``ttc_min_s``, when a_req is harder than ``engage_decel_mps2``, or when the gap is inside
the minimum; it then asks for max(a_req, -max_decel) and never more than the controller asked. Documented
thresholds (defaults): min_gap 3 m, ttc_min 3 s, engage at 3 m/s^2 (ordinary braking of the lead is left to
the CCC law), truck limit 5.5 m/s^2 (80 kN service brakes + engine brake on 15.9 t).
"""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass
class GuardDecision:
    """What the guard decided in one step."""

    active: bool
    accel_limit: float       # [m/s^2] the command must not ask for more than this (inf when inactive)
    ttc: float               # [s] time to collision (inf when opening)
    required_decel: float    # [m/s^2] a_req (>= 0 means none needed)
    lead_accel: float        # [m/s^2] estimated acceleration of the vehicle ahead


class SafetyGuard:
    """Minimum-gap / TTC guard; see the module docstring.

    Args:
        min_gap_m: bumper-to-bumper gap to keep at standstill [m].
        ttc_min_s: engage when the time to reach min_gap is below this [s].
        engage_decel_mps2: engage when the needed deceleration exceeds this [m/s^2].
        max_decel_mps2: the truck's braking limit [m/s^2].
        lead_filter_s: time constant of the lead-acceleration estimate [s].
    """

    def __init__(self, min_gap_m: float = 3.0, ttc_min_s: float = 3.0, engage_decel_mps2: float = 3.0,
                 max_decel_mps2: float = 5.5, lead_filter_s: float = 0.2) -> None:
        for name, value in (("min_gap_m", min_gap_m), ("ttc_min_s", ttc_min_s),
                            ("engage_decel_mps2", engage_decel_mps2), ("max_decel_mps2", max_decel_mps2),
                            ("lead_filter_s", lead_filter_s)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"safety guard {name}: {value!r} must be > 0")
        self.min_gap = min_gap_m
        self.ttc_min = ttc_min_s
        self.engage = engage_decel_mps2
        self.max_decel = max_decel_mps2
        self.tau = lead_filter_s
        self._last: tuple[float, float] | None = None   # (time, range rate) of the previous radar sample
        self._lead_accel = 0.0

    def observe_radar(self, t: float, range_rate: float, own_accel: float) -> None:
        """Update the lead-acceleration estimate a_lead = d(range_rate)/dt + a_own (first-order filtered)."""
        if not math.isfinite(range_rate):
            return
        if self._last is not None and t > self._last[0]:
            dt = t - self._last[0]
            raw = (range_rate - self._last[1]) / dt + own_accel
            w = dt / (self.tau + dt)
            self._lead_accel += w * (raw - self._lead_accel)
        self._last = (t, range_rate)

    def decide(self, v: float, rng: float, range_rate: float) -> GuardDecision:
        """The acceleration limit for own speed v, radar range and range rate (NaN = no target: inactive)."""
        if not (math.isfinite(rng) and math.isfinite(range_rate)):
            return GuardDecision(False, math.inf, math.inf, 0.0, 0.0)
        d = max(rng - self.min_gap, 0.05)
        w = -range_rate
        a_lead = min(self._lead_accel, 0.0)
        ttc = d / w if w > 0 else math.inf
        a_req = 0.0
        if a_lead < -0.5:
            v_lead = max(v + range_rate, 0.0)
            a_req = -v * v / (2 * (d + v_lead * v_lead / (2 * -a_lead)))
        if w > 0:
            a_req = min(a_req, -w * w / (2 * d))
        if rng <= self.min_gap and v > 0.0:
            a_req = -self.max_decel
        active = ttc < self.ttc_min or a_req < -self.engage or rng <= self.min_gap
        limit = max(a_req, -self.max_decel) if active else math.inf
        return GuardDecision(active, limit, ttc, a_req, a_lead)
