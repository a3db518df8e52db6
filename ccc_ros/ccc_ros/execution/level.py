"""The execution level as one step function: controller (4.6 or 4.15-4.19) + shift map + torque allocation.

Used by execution_node (a thin shell) once per /vehicle/state. When the desired state goes stale it falls
back to a bounded constant deceleration (not in the paper; a truck must not keep the last torque).
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from ..models.truck import ShiftMap, TruckParams, allocate_axle_torque, axle_torque_range, demand_ratio
from .asmc import TUNED_GAINS, AdaptiveSlidingModeController
from .benchmark import BenchmarkController, feedforward_torque

CONTROLLERS = ("asmc", "benchmark")
FALLBACK_JERK = 4.0  # [m/s^3] how fast the stale-plan fallback ramps its deceleration in


@dataclass(frozen=True)
class Desired:
    """The planner's output used by execution (a DesiredState message as numbers)."""

    time: float
    position: float
    speed: float
    acceleration: float
    accel_law_actual: float


@dataclass(frozen=True)
class Command:
    """One actuator command."""

    engine_torque: float
    gear: int
    brake_force: float
    axle_torque_demand: float
    controller: str
    fallback: bool


class ExecutionLevel:
    """Turns the desired state into engine torque, gear and brake for the measured state.

    Args:
        controller: "asmc" (4.15)-(4.19) or "benchmark" (4.6).
        params: the truck's own powertrain data (gear ratios, wheel radius, torque limits) used for the gear
            and the torque split; the controllers use their own (wrong) estimates of mass, drag, rolling
            resistance and headwind.
        stale_after: [s] a desired state older than this triggers the fallback.
        fallback_decel: [m/s^2] > 0, the constant deceleration of the fallback.
    """

    def __init__(self, controller: str = "asmc", params: TruckParams | None = None,
                 stale_after: float = 0.3, fallback_decel: float = 2.0,
                 asmc: AdaptiveSlidingModeController | None = None,
                 benchmark: BenchmarkController | None = None, shift_map: ShiftMap | None = None) -> None:
        if controller not in CONTROLLERS:
            raise ValueError(f"controller: {controller!r} must be one of {', '.join(CONTROLLERS)}")
        if not (math.isfinite(stale_after) and stale_after > 0):
            raise ValueError(f"stale_after: {stale_after!r} must be > 0 s")
        if not (math.isfinite(fallback_decel) and 0 < fallback_decel <= 8.0):
            raise ValueError(f"fallback_decel: {fallback_decel!r} must be in (0, 8] m/s^2")
        self.controller = controller
        self.params = params or TruckParams()
        self.stale_after = stale_after
        self.fallback_decel = fallback_decel
        self.asmc = asmc or AdaptiveSlidingModeController(TUNED_GAINS)
        self.benchmark = benchmark or BenchmarkController()
        self.shift = shift_map or ShiftMap(self.params)
        self.gear: int | None = None
        self._last_t: float | None = None
        self._last_fraction = 0.3
        self._fallback_from: tuple[float, float, float] | None = None   # fallback's own (s_d, v_d, a_d)

    @property
    def theta_hat(self):
        """The parameter estimate in use (adapted for ASMC, fixed for the benchmark)."""
        return self.asmc.theta_hat if self.controller == "asmc" else self.benchmark.theta_hat

    def step(self, t: float, s: float, v: float, grade: float, desired: Desired | None,
             accel_limit: float = math.inf) -> Command:
        """The command for the state (t, s, v, grade) given the newest desired state (None = none yet).

        ``accel_limit`` [m/s^2] is the safety guard's ceiling: the command never asks for more acceleration
        than that (converted to axle torque with the running controller's model); the controller then sees the
        actuator as saturated, so its adaptation does not wind up.
        """
        for name, value in (("t", t), ("s", s), ("v", v), ("grade", grade)):
            if not math.isfinite(value):
                raise ValueError(f"state {name}: {value!r} is not finite")
        p = self.params
        if self.gear is None:
            self.gear = self.shift.initial_gear(v)
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        gear = self.shift.select(self.gear, v, self._last_fraction, t)
        stale = desired is None or t - desired.time > self.stale_after
        lo, hi = axle_torque_range(p, gear, v)
        guard_torque = math.inf
        if math.isfinite(accel_limit):
            # the ceiling in axle torque through the model of the controller that runs: the ASMC's adapted
            # estimate (the benchmark's wrong mass, twice the true one, made the guard brake twice as hard as
            # it asked), the benchmark's fixed one for the benchmark
            if stale or self.controller == "asmc":
                model, wind = self.asmc.theta_hat, self.asmc.headwind_hat
            else:
                model, wind = self.benchmark.theta_hat, self.benchmark.headwind_hat
            guard_torque = feedforward_torque(model, accel_limit, v, grade, wind)
            hi = max(lo, min(hi, guard_torque))
        if stale:
            # fallback: the ASMC tracks its own desired state, a constant deceleration from the state at the
            # onset (a feedforward with the wrong mass estimate would brake twice as hard); brakes held at rest
            # a jerk-limited ramp (4 m/s^3) from 0 to -fallback_decel, integrated from the state at the onset
            if self._fallback_from is None:
                self._fallback_from = (s, v, 0.0)
            s_d, v_d, a_d = self._fallback_from
            a_d = max(-self.fallback_decel, a_d - FALLBACK_JERK * dt) if v_d > 0 else 0.0
            v_new = max(0.0, v_d + a_d * dt)
            s_d += 0.5 * (v_d + v_new) * dt
            v_d = v_new
            self._fallback_from = (s_d, v_d, a_d)
            self.asmc.update(s, v, s_d, v_d, a_d, grade, dt, axle_torque_limits=(lo, hi))
            demand = self.asmc.last.demand
            name = "fallback"
        elif self.controller == "asmc":
            self._fallback_from = None
            self.asmc.update(s, v, desired.position, desired.speed, desired.acceleration, grade, dt,
                             axle_torque_limits=(lo, hi))
            demand = self.asmc.last.demand
            name = "asmc"
        else:
            self._fallback_from = None
            demand = self.benchmark.axle_torque(desired.accel_law_actual, v, grade)
            name = "benchmark"
        if demand > guard_torque:
            demand, name = guard_torque, "guard"
        axle = min(max(demand, lo), hi)
        engine_torque, brake = allocate_axle_torque(p, axle, gear, v)
        if stale and v <= 0.05:
            brake = max(brake, 0.3 * p.max_brake_force)
        self._last_fraction = demand_ratio(p, demand, gear)   # > 1: the shift map kicks down
        self.gear = gear
        return Command(engine_torque, gear, brake, demand, name, stale)
