"""The execution level as one step function: controller (4.6 or 4.15-4.19) + shift map + torque allocation.

Used by execution_node (a thin shell) and the in-process loop once per state. The rules for a plan that is not
the plan of the state's own time (not in the paper, which assumes it always is):

- The controller tracks the plan carried forward from its stamp to the state's time at its own acceleration
  (:func:`desired_at`), never a frozen position: a plan one 20 ms step old is 0.5 m behind a truck at 25 m/s,
  which the ASMC's lambda2 = 1e5 turns into the full service brake.
- While the plan is older than the state, the command never decelerates harder than the fallback or the plan
  itself asks (:func:`decel_floor`); only the safety guard may brake harder, on radar evidence.
- A plan older than ``stale_after``: the fallback, a constant deceleration ramped in at its jerk limit from the
  plan's last acceleration (a truck must not keep the last torque).
- Back from the fallback (a fresh plan again, planning resumed from the truck's measured state): the ASMC's
  sliding variable S (4.15) continues from its value on the fallback's own desired state, and that offset fades
  out over :data:`HANDBACK_S` (:func:`handback_offset`); meanwhile the command brakes no harder than the fallback
  or the plan asks, as while the plan is late. While tracking, S holds the offset that makes up for the
  estimate's error (theta_hat_1 starts at 2.25 times the truth); a plan put on the truck's own state would reset
  S to 0 in one step, and the feedforward with that estimate alone would brake up to twice as hard as the plan
  asks for the steps S takes to settle again (theta_1 / lambda2, about 0.08 s).
- Before the first plan: the truck's own actuator command held (the torque it already drives with, so no brake
  spike and no full throttle at start-up), for at most ``stale_after``, then the fallback.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, replace

from ..models.kinematics import desired_state_step
from ..models.truck import ShiftMap, TruckParams, allocate_axle_torque, axle_torque_range, demand_ratio
from .asmc import GAIN_SETS, AdaptiveSlidingModeController
from .benchmark import BenchmarkController, feedforward_torque

CONTROLLERS = ("asmc", "benchmark")
FALLBACK_JERK = 4.0  # [m/s^3] how fast the stale-plan fallback ramps its deceleration in
# [s] how long the handback from the fallback fades the sliding variable's offset out: long against the ASMC's
# settling time (theta_1 / lambda2, about 0.08 s), so the truck takes on the offset its estimate error needs
# relative to the new plan gradually instead of in one brake spike
HANDBACK_S = 1.0


@dataclass(frozen=True)
class Desired:
    """The planner's output used by execution (a DesiredState message as numbers)."""

    time: float
    position: float
    speed: float
    acceleration: float
    accel_law_actual: float


@dataclass(frozen=True)
class Actuator:
    """The actuator command the truck is executing now (what a VehicleState reports)."""

    engine_torque: float
    gear: int
    brake_force: float


def desired_at(d: Desired, t: float) -> Desired:
    """The plan ``d`` carried from its stamp to time ``t`` at its own acceleration.

    x_d'' = u_d held over the plan's age (the planner's (2.2) with its last u_d); the speed stops at 0 and the
    position there (a plan never reverses). A plan stamped at or after ``t`` is returned as it is.
    """
    age = t - d.time
    if age <= 0.0:
        return d
    a, v = d.acceleration, max(0.0, d.speed)
    if a < 0.0 and v + a * age <= 0.0:
        return Desired(t, d.position + 0.5 * v * (v / -a), 0.0, 0.0, 0.0)
    return Desired(t, d.position + v * age + 0.5 * a * age * age, v + a * age, a, d.accel_law_actual)


def handback_offset(s: float, v: float, fallback: tuple[float, float], plan: Desired, lambda1: float) -> float:
    """The shift of the plan's position [m] that gives the ASMC the sliding variable S (4.15) it has on the
    fallback's desired state ``fallback`` = (s_d, v_d) at the truck's state (s, v): with s_d + offset in place of
    the plan's s_d, S on the plan equals S on the fallback."""
    s_fb, v_fb = fallback
    return (s_fb - plan.position) + (v_fb - plan.speed) / lambda1


def decel_floor(fallback_decel: float, plan_accel: float) -> float:
    """The lowest acceleration [m/s^2] a command may ask while its plan is late (or the ASMC takes over from the
    fallback): the fallback's deceleration, or the plan's own when that brakes harder."""
    return min(-fallback_decel, plan_accel)


def held_axle_torque(p: TruckParams, held: Actuator) -> float:
    """Axle torque T_a (4.2) of an actuator command: eta T_e - R F_b."""
    return p.eta(held.gear) * held.engine_torque - p.wheel_radius * held.brake_force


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
        fallback_decel: [m/s^2] > 0, the constant deceleration of the fallback, and the hardest a command
            asks (the guard aside) while its plan is late.
        gains: the ASMC's gain set, a key of :data:`~ccc_ros.execution.asmc.GAIN_SETS` ("tuned", "paper").
        engine_braking: False for an engine that cannot brake (engine torque >= 0; the service brakes do it all).
    """

    def __init__(self, controller: str = "asmc", params: TruckParams | None = None,
                 stale_after: float = 0.3, fallback_decel: float = 2.0,
                 asmc: AdaptiveSlidingModeController | None = None,
                 benchmark: BenchmarkController | None = None, shift_map: ShiftMap | None = None,
                 gains: str = "tuned", engine_braking: bool = True) -> None:
        if controller not in CONTROLLERS:
            raise ValueError(f"controller: {controller!r} must be one of {', '.join(CONTROLLERS)}")
        if not (math.isfinite(stale_after) and stale_after > 0):
            raise ValueError(f"stale_after: {stale_after!r} must be > 0 s")
        if not (math.isfinite(fallback_decel) and 0 < fallback_decel <= 8.0):
            raise ValueError(f"fallback_decel: {fallback_decel!r} must be in (0, 8] m/s^2")
        if gains not in GAIN_SETS:
            raise ValueError(f"gains: {gains!r} must be one of {', '.join(GAIN_SETS)}")
        self.controller = controller
        self.params = params or TruckParams()
        if not engine_braking:      # an engine that cannot brake: commands never ask for torque < 0
            self.params = replace(self.params, min_engine_torque=0.0)
        self.stale_after = stale_after
        self.fallback_decel = fallback_decel
        self.asmc = asmc or AdaptiveSlidingModeController(GAIN_SETS[gains])
        self.benchmark = benchmark or BenchmarkController()
        self.shift = shift_map or ShiftMap(self.params)
        self.gear: int | None = None
        self._last_t: float | None = None
        self._last_fraction = 0.3
        self._fallback_from: tuple[float, float, float] | None = None   # fallback's own (s_d, v_d, a_d)
        self._first_t: float | None = None
        self._last_plan_accel = 0.0
        self._handback: tuple[float, float] | None = None   # (time the plan took over, position offset then)

    @property
    def theta_hat(self):
        """The parameter estimate in use (adapted for ASMC, fixed for the benchmark)."""
        return self.asmc.theta_hat if self.controller == "asmc" else self.benchmark.theta_hat

    def step(self, t: float, s: float, v: float, grade: float, desired: Desired | None,
             accel_limit: float = math.inf, held: Actuator | None = None) -> Command:
        """The command for the state (t, s, v, grade) given the newest desired state (None = none yet).

        ``accel_limit`` [m/s^2] is the safety guard's ceiling: the command never asks for more acceleration
        than that (converted to axle torque with the running controller's model); the controller then sees the
        actuator as saturated, so its adaptation does not wind up. ``held`` is the actuator command the truck
        executes now; before the first plan it is held (see the module docstring).
        """
        isfinite = math.isfinite
        if not (isfinite(t) and isfinite(s) and isfinite(v) and isfinite(grade)):
            for name, value in (("t", t), ("s", s), ("v", v), ("grade", grade)):
                if not isfinite(value):
                    raise ValueError(f"state {name}: {value!r} is not finite")
        p = self.params
        if self.gear is None:
            self.gear = self.shift.initial_gear(v)
        if self._first_t is None:
            self._first_t = t
        dt = 0.0 if self._last_t is None else max(0.0, t - self._last_t)
        self._last_t = t
        if desired is None and held is not None and t - self._first_t <= self.stale_after:
            return self._hold(v, held, accel_limit, grade)
        stale = desired is None or t - desired.time > self.stale_after
        late = stale or t > desired.time
        if not stale:
            desired = desired_at(desired, t)
            self._last_plan_accel = desired.acceleration
        offset = self._handback_offset(t, s, v, dt, desired if not stale else None)
        gear = self.shift.select(self.gear, v, self._last_fraction, t)
        lo, hi = axle_torque_range(p, gear, v)
        guard_torque = self._guard_torque(accel_limit, v, grade, stale)
        hi = max(lo, min(hi, guard_torque))
        if late or offset is not None:
            # the truck's own model (its mass and resistances are known to it; the controllers' estimates start
            # twice too heavy) turns the floor into the brake force that deceleration needs and no more
            floor = decel_floor(self.fallback_decel, -self.fallback_decel if stale else desired.acceleration)
            lo = min(hi, max(lo, feedforward_torque(p.theta(), floor, v, grade, self.asmc.headwind_hat)))
        if stale:
            # fallback: the ASMC tracks its own desired state, a constant deceleration from the state at the
            # onset (a feedforward with the wrong mass estimate would brake twice as hard); brakes held at rest.
            # A jerk-limited ramp (4 m/s^3) from the plan's last acceleration to -fallback_decel
            if self._fallback_from is None:
                # it starts at the state it is asked for (integrating it one step on would put the truck a step
                # behind its own fallback plan, which the ASMC answers with full throttle)
                s_d, v_d, a_d = s, v, min(max(self._last_plan_accel, -self.fallback_decel), 0.0)
            else:
                s_d, v_d, a_d = self._fallback_from
                a_d = max(-self.fallback_decel, a_d - FALLBACK_JERK * dt) if v_d > 0 else 0.0
                s_d, v_d = desired_state_step(s_d, v_d, a_d, dt)
            self._fallback_from = (s_d, v_d, a_d)
            self._last_plan_accel = a_d
            self.asmc.update(s, v, s_d, v_d, a_d, grade, dt, axle_torque_limits=(lo, hi))
            demand = self.asmc.last.demand
            name = "fallback"
        elif self.controller == "asmc":
            self._fallback_from = None
            self.asmc.update(s, v, desired.position + (offset or 0.0), desired.speed, desired.acceleration, grade,
                             dt, axle_torque_limits=(lo, hi))
            demand = self.asmc.last.demand
            name = "asmc"
        else:
            self._fallback_from = None
            demand = self.benchmark.axle_torque(desired.accel_law_actual, v, grade)
            name = "benchmark"
        return self._command(demand, name, gear, v, lo, hi, guard_torque, stale)

    def _handback_offset(self, t: float, s: float, v: float, dt: float, plan: Desired | None) -> float | None:
        """The ASMC's position offset on ``plan`` at ``t`` while it takes over from the fallback (None otherwise):
        set at the first fresh plan after the fallback, faded out linearly over :data:`HANDBACK_S`."""
        if plan is None or self.controller != "asmc":
            self._handback = None
            return None
        if self._fallback_from is not None:
            # the fallback's desired state carried to now, as its next step would have
            s_d, v_d, a_d = self._fallback_from
            fallback = desired_state_step(s_d, v_d, a_d, dt)
            self._handback = (t, handback_offset(s, v, fallback, plan, self.asmc.gains.lambda1))
        if self._handback is None:
            return None
        t0, offset = self._handback
        weight = 1.0 - (t - t0) / HANDBACK_S
        if weight <= 0.0:
            self._handback = None
            return None
        return weight * offset

    def _guard_torque(self, accel_limit: float, v: float, grade: float, stale: bool) -> float:
        """The guard's ceiling in axle torque through the model of the controller that runs: the ASMC's adapted
        estimate (the benchmark's wrong mass, twice the true one, made the guard brake twice as hard as it
        asked), the benchmark's fixed one for the benchmark."""
        if not math.isfinite(accel_limit):
            return math.inf
        if stale or self.controller == "asmc":
            model, wind = self.asmc.theta_hat, self.asmc.headwind_hat
        else:
            model, wind = self.benchmark.theta_hat, self.benchmark.headwind_hat
        return feedforward_torque(model, accel_limit, v, grade, wind)

    def _hold(self, v: float, held: Actuator, accel_limit: float, grade: float) -> Command:
        """Before the first plan: the truck's own command again (its gear, torque and brake), under the guard's
        ceiling; the controller does not run, so nothing adapts on a plan that does not exist."""
        p = self.params
        gear = held.gear if 1 <= held.gear <= p.n_gears else self.gear
        lo, hi = axle_torque_range(p, gear, v)
        demand, name = held_axle_torque(p, Actuator(held.engine_torque, gear, held.brake_force)), "hold"
        return self._command(demand, name, gear, v, lo, hi, self._guard_torque(accel_limit, v, grade, True), False)

    def _command(self, demand: float, name: str, gear: int, v: float, lo: float, hi: float, guard_torque: float,
                 fallback: bool) -> Command:
        """What every command does last: the guard's ceiling over the demand, the demand clipped to [lo, hi], the
        split into engine torque and brake (brakes held at rest in the fallback), and the demand ratio the shift
        map reads next step (> 1: it kicks down)."""
        p = self.params
        if demand > guard_torque:
            demand, name = guard_torque, "guard"
        axle = min(max(demand, lo), hi)
        engine_torque, brake = allocate_axle_torque(p, axle, gear, v)
        if fallback and v <= 0.05:
            brake = max(brake, 0.3 * p.max_brake_force)
        self._last_fraction = demand_ratio(p, demand, gear)
        self.gear = gear
        return Command(engine_torque, gear, brake, demand, name, fallback)
