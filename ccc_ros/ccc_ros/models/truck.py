"""Heavy-duty truck powertrain: longitudinal physics (4.2), engine limits, brakes and the shift map (Fig. 4.2a).

The physics and the numbers of Appendix B are the dissertation's. Everything the paper does not give is an
explicit, documented field of :class:`TruckParams` (engine-brake torque, idle and governed engine speed,
service-brake force, shift time) or of :class:`ShiftMap` (the shift curves themselves). Used by the simulator
as the plant and by the execution level as model structure; no rclpy.

Sign conventions: speeds, forces and torques positive forward; the grade phi [rad] is positive uphill; the
headwind v_w [m/s] is positive against the direction of travel (it increases the air speed v + v_w).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

RPM = 2.0 * math.pi / 60.0  # rad/s per rpm


class TruckParamsError(ValueError):
    """An impossible truck or shift-map parameter; the message names the field and the value."""


@dataclass(frozen=True)
class TruckParams:
    """Truck parameters: Appendix B plus the documented assumptions beyond the paper.

    Appendix B (the paper's values):
        mass [kg], drag k [kg/m], wheel_radius R [m], rolling_resistance r [-], engine_inertia J [kg m^2],
        g [m/s^2], max_engine_torque [N m], gear_ratios (1st..10th) [-], final_drive [-].

    Assumptions beyond the paper (the paper commands engine torque only, within [0, max]):
        min_engine_torque [N m]: engine-brake (motoring + compression brake) torque, negative. -500 N m is
            the value an independent re-implementation needed to make the truck decelerate at all (issue 6);
            a production compression brake gives more.
        idle_speed, max_engine_speed [rad/s]: 600 rpm and a governed 2100 rpm (typical heavy-duty diesel).
            Below idle a slipping clutch keeps transmitting the commanded torque while the engine brake fades
            out linearly to zero at standstill; above the governed speed the engine gives no positive torque.
        max_brake_force [N]: service-brake force at the tyres, 80 kN (about 5 m/s^2 on 15.9 t).
        shift_time [s]: torque interruption during a gear change (0 = instantaneous, as in the paper); used
            by :class:`TruckPlant`.

    The effective mass is m_eff = m + J / R^2 exactly as written in (4.2) (the paper's choice; a gearbox
    would reflect J eta^2 / R^2 instead, which the paper does not model).
    """

    mass: float = 15876.0
    drag: float = 3.8448
    wheel_radius: float = 0.504
    rolling_resistance: float = 0.006
    engine_inertia: float = 5.0
    g: float = 9.81
    max_engine_torque: float = 2314.3
    gear_ratios: tuple[float, ...] = (12.94, 9.29, 6.75, 4.90, 3.62, 2.64, 1.90, 1.38, 1.00, 0.74)
    final_drive: float = 3.73
    min_engine_torque: float = -500.0
    idle_speed: float = 600.0 * RPM
    max_engine_speed: float = 2100.0 * RPM
    max_brake_force: float = 80000.0
    shift_time: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name == "gear_ratios":
                continue
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise TruckParamsError(f"truck.{f.name}: {value!r} is not a finite number")
        for name in ("mass", "drag", "wheel_radius", "engine_inertia", "g", "max_engine_torque", "final_drive",
                     "idle_speed", "max_engine_speed"):
            if getattr(self, name) <= 0:
                raise TruckParamsError(f"truck.{name}: {getattr(self, name)!r} must be > 0")
        for name in ("rolling_resistance", "max_brake_force", "shift_time"):
            if getattr(self, name) < 0:
                raise TruckParamsError(f"truck.{name}: {getattr(self, name)!r} must be >= 0")
        if self.min_engine_torque > 0:
            raise TruckParamsError(f"truck.min_engine_torque: {self.min_engine_torque!r} must be <= 0 "
                                   "(engine-brake torque)")
        if self.max_engine_speed <= self.idle_speed:
            raise TruckParamsError(f"truck.max_engine_speed: {self.max_engine_speed!r} must be > idle_speed "
                                   f"= {self.idle_speed!r}")
        ratios = self.gear_ratios
        if (not isinstance(ratios, (tuple, list)) or len(ratios) < 1
                or any(isinstance(x, bool) or not isinstance(x, (int, float)) or not math.isfinite(x) or x <= 0
                       for x in ratios)):
            raise TruckParamsError(f"truck.gear_ratios: {ratios!r} must be a non-empty list of positive numbers")
        if any(b >= a for a, b in zip(ratios, ratios[1:])):
            raise TruckParamsError(f"truck.gear_ratios: {ratios!r} must decrease strictly (1st gear first)")
        object.__setattr__(self, "gear_ratios", tuple(float(x) for x in ratios))
        # per-step invariants of (4.2), computed once: the plant and the controllers read them at every step
        object.__setattr__(self, "_etas", tuple(r * self.final_drive for r in self.gear_ratios))
        object.__setattr__(self, "_effective_mass", self.mass + self.engine_inertia / self.wheel_radius ** 2)

    @property
    def n_gears(self) -> int:
        """Number of forward gears (gears are numbered 1..n_gears)."""
        return len(self.gear_ratios)

    @property
    def effective_mass(self) -> float:
        """m_eff = m + J / R^2 of (4.2) [kg]."""
        return self._effective_mass

    def eta(self, gear: int) -> float:
        """eta = gear ratio x final drive ratio of (4.2) for gear 1..n_gears."""
        return self._etas[check_gear(self, gear) - 1]

    def theta(self) -> np.ndarray:
        """True parameter vector (4.4): [m_eff R, m g R, r m g R, k R]."""
        return theta_from_physical(self.mass, self.drag, self.rolling_resistance, self.wheel_radius,
                                   self.engine_inertia, self.g)

    @classmethod
    def from_dict(cls, data: dict) -> "TruckParams":
        """Build from a mapping (e.g. ROS parameters / YAML); unknown keys are rejected by name.

        Raises:
            TruckParamsError: unknown key or bad value.
        """
        names = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise TruckParamsError(f"truck.{unknown[0]}: unknown parameter (allowed: {', '.join(sorted(names))})")
        kwargs = dict(data)
        if "gear_ratios" in kwargs:
            kwargs["gear_ratios"] = tuple(kwargs["gear_ratios"])
        return cls(**kwargs)


def theta_from_physical(mass: float, drag: float, rolling_resistance: float, wheel_radius: float,
                        engine_inertia: float = 5.0, g: float = 9.81) -> np.ndarray:
    """Parameter vector (4.4) theta = [m_eff R, m g R, r m g R, k R] from physical values (m_eff = m + J/R^2)."""
    m_eff = mass + engine_inertia / wheel_radius ** 2
    return np.array([m_eff * wheel_radius, mass * g * wheel_radius, rolling_resistance * mass * g * wheel_radius,
                     drag * wheel_radius])


def check_gear(p: TruckParams, gear: int) -> int:
    """The gear as an int in 1..n_gears, or TruckParamsError naming the value."""
    if type(gear) is int and 1 <= gear <= len(p.gear_ratios):
        return gear
    if isinstance(gear, bool) or int(gear) != gear or not 1 <= int(gear) <= p.n_gears:
        raise TruckParamsError(f"gear: {gear!r} must be an integer in 1..{p.n_gears}")
    return int(gear)


def engine_speed(p: TruckParams, v: float, gear: int) -> float:
    """Engine speed [rad/s] locked to the wheels: omega_e = eta v / R (eta of (4.2)); 0 when stopped."""
    v = float(v)
    return p.eta(gear) * (0.0 if 0.0 > v else v) / p.wheel_radius      # max(v, 0) written out


def engine_torque_limits(p: TruckParams, omega: float) -> tuple[float, float]:
    """(min, max) engine torque [N m] at engine speed omega [rad/s] (assumptions of :class:`TruckParams`).

    max: the paper's flat 2314.3 N m up to the governed speed, 0 above it (governor cut-off).
    min: the engine-brake torque above idle, fading linearly to 0 at standstill (clutch opening).
    """
    omega = float(omega)
    omega = 0.0 if 0.0 > omega else omega          # max(omega, 0) written out (called several times a step)
    t_max = p.max_engine_torque if omega <= p.max_engine_speed else 0.0
    fade = omega / p.idle_speed
    t_min = p.min_engine_torque * (1.0 if 1.0 < fade else fade)
    return t_min, t_max


def axle_torque_range(p: TruckParams, gear: int, v: float) -> tuple[float, float]:
    """(min, max) net axle torque [N m] reachable in ``gear`` at speed v: engine limits x eta, minus full brakes."""
    eta = p.eta(gear)
    t_min, t_max = engine_torque_limits(p, engine_speed(p, v, gear))
    return eta * t_min - p.max_brake_force * p.wheel_radius, eta * t_max


def allocate_axle_torque(p: TruckParams, axle_torque: float, gear: int, v: float) -> tuple[float, float]:
    """Split an axle-torque demand T_a (4.2) into (engine torque [N m], service-brake force [N]).

    The engine gives T_a / eta within its limits at the current engine speed; the part of a negative demand
    beyond the engine brake goes to the service brakes, F_b = -(T_a - eta T_e,min) / R, bounded by
    max_brake_force. A positive demand beyond the engine's maximum is simply not met (T_e = max).
    """
    eta = p.eta(gear)
    t_min, t_max = engine_torque_limits(p, engine_speed(p, v, gear))
    demand = float(axle_torque) / eta
    t_e = min(max(demand, t_min), t_max)
    brake = 0.0
    if demand < t_min:
        brake = min(-(float(axle_torque) - eta * t_min) / p.wheel_radius, p.max_brake_force)
    return t_e, brake


def truck_acceleration(p: TruckParams, v: float, engine_torque: float, gear: int, brake_force: float,
                       headwind: float, grade: float) -> float:
    """Acceleration dv/dt [m/s^2] of the truck, (4.2) with service brakes.

    m_eff dv/dt = -m g sin(phi) - r m g cos(phi) - k |v + v_w| (v + v_w) + eta T_e / R - F_b,
    with T_e clipped to :func:`engine_torque_limits` and F_b to [0, max_brake_force]. The drag is written
    |v + v_w| (v + v_w) so that a tailwind stronger than v pushes (it equals (v + v_w)^2 otherwise). Rolling
    resistance and brakes oppose motion; a stopped truck (v <= 0) does not roll backwards: its acceleration
    is clipped at 0 (brakes / static friction hold it).
    """
    v = float(v)
    gear = check_gear(p, gear)
    eta = p._etas[gear - 1]                            # TruckParams.eta of the checked gear
    t_min, t_max = engine_torque_limits(p, engine_speed(p, v, gear))
    t_e = min(max(float(engine_torque), t_min), t_max)
    f_b = min(max(float(brake_force), 0.0), p.max_brake_force)
    air = v + float(headwind)
    m, phi = p.mass, float(grade)
    force = (-m * p.g * math.sin(phi) - p.rolling_resistance * m * p.g * math.cos(phi)
             - p.drag * abs(air) * air + eta * t_e / p.wheel_radius - f_b)
    acc = force / p._effective_mass
    if v <= 0.0 and acc < 0.0:
        return 0.0
    return acc


def acceleration_envelope(p: TruckParams, v: float, grade: float = 0.0, headwind: float = 0.0,
                          max_engine_speed: float | None = None,
                          min_engine_speed: float | None = None) -> tuple[float, float]:
    """(min, max) acceleration [m/s^2] the truck can reach at speed v: the physics (4.2) in the best gear.

    max: full engine torque in the gear that gives the most tractive force while the engine speed stays at or
    below ``max_engine_speed`` (default: the governed speed); with ``min_engine_speed`` (e.g. the full-demand
    down-shift speed of a :class:`ShiftMap`) the highest gear still above that speed is used instead when it
    is higher — the gear a shift map may hold at full demand, so the value is what the truck surely gives.
    min: engine brake plus full service brakes in the gear with the strongest engine brake.
    Both for the given grade [rad] and headwind [m/s]; never below 0 (max) or above 0 (min).
    """
    v = max(float(v), 0.0)
    cap = p.max_engine_speed if max_engine_speed is None else float(max_engine_speed)
    # one pass over the gears whose engine speed stays within the cap, lowest first (the arithmetic of
    # TruckParams.eta and engine_speed), no per-gear objects: the planner bounds u_d with it twice a step.
    # drive: (eta, engine speed) of the lowest such gear, the most tractive force; t_min_best: the strongest
    # engine brake x eta among them
    radius = p.wheel_radius
    floor = None if min_engine_speed is None else float(min_engine_speed)
    drive = held = t_min_best = None
    for e in p._etas:
        w = e * v / radius
        if w <= cap:
            if drive is None:
                drive = (e, w)
            elif floor is not None and w >= floor:
                held = (e, w)                           # the highest gear still at or above the floor so far
            brake = engine_torque_limits(p, w)[0] * e
            if t_min_best is None or brake < t_min_best:
                t_min_best = brake
    if drive is None:                                   # every gear over the cap: the top gear
        e = p._etas[-1]
        drive = (e, e * v / radius)
        t_min_best = engine_torque_limits(p, drive[1])[0] * e
    elif held is not None:
        drive = held
    air = v + float(headwind)
    resist = (p.mass * p.g * math.sin(grade) + p.rolling_resistance * p.mass * p.g * math.cos(grade)
              + p.drag * abs(air) * air)
    t_max = engine_torque_limits(p, drive[1])[1] * drive[0]
    a_max = (t_max / p.wheel_radius - resist) / p.effective_mass
    a_min = (t_min_best / p.wheel_radius - p.max_brake_force - resist) / p.effective_mass
    return min(a_min, 0.0), max(a_max, 0.0)


def demand_fraction(p: TruckParams, axle_torque: float, gear: int) -> float:
    """Torque demand as a fraction of the maximum engine torque, in [0, 1] (the abscissa of Fig. 4.2a)."""
    return min(max(float(axle_torque) / (p.eta(gear) * p.max_engine_torque), 0.0), 1.0)


def demand_ratio(p: TruckParams, axle_torque: float, gear: int) -> float:
    """Axle-torque demand over what ``gear`` gives at full engine torque, >= 0 and NOT clipped at 1.

    Above 1 the gear cannot deliver the demand: :meth:`ShiftMap.select` then kicks down.
    """
    return max(float(axle_torque) / (p.eta(gear) * p.max_engine_torque), 0.0)


@dataclass
class ShiftMap:
    """Gear selection from a shift map in (speed, torque demand) with hysteresis and dwell, cf. Fig. 4.2(a).

    The paper shows the curves only as a figure; these are an equivalent construction in engine speed (so
    they become speed curves per gear, blue up / red down in Fig. 4.2a): with demand fraction d in [0, 1],
        up-shift when  omega_e > up_lo + (up_hi - up_lo) d,
        down-shift when omega_e < down_lo + (down_hi - down_lo) d.
    Defaults 1250→2050 rpm up, 750→1250 rpm down: at full demand the truck holds a gear up to just below
    the governed 2100 rpm and kicks down early (tuned on the offline loop: with 1900/1150 the ASMC's gap
    error on the default profile was 0.064 m instead of 0.051 m, because the truck left a usable gear). Hysteresis: after an up-shift the engine speed is at
    least ``margin`` (15 %) above the down-shift curve and after a down-shift at least 15 % below the
    up-shift curve (the gear steps are ≤ 1.39), so a shift never triggers its own reversal at constant
    demand. Skip shifts: the new gear is the highest (up) / lowest (down) one that still respects that
    margin. Dwell: no shift within ``min_dwell`` s of the previous one and no shift in the opposite
    direction within ``reverse_lockout`` s, so a change of demand cannot make the gear hunt either.
    Forced shifts — up when the engine passes the top of the up-shift curve (it is about to hit the
    governor and lose all torque), down when it falls below idle — skip the dwell, and may reverse the
    previous shift after ``min_reversal`` (2 s) instead of ``reverse_lockout``: no shift is ever reversed
    within 2 s. Kick-down: when the demand exceeds what the gear gives at full torque (a demand fraction
    above 1, :func:`demand_ratio`), the map shifts down to the lowest gear whose engine speed stays at least
    ``margin`` below the full-demand up-shift curve (so it never triggers an up-shift back); like a forced
    shift it skips the dwell but never reverses an up-shift within ``min_reversal``. Without it the truck
    sat in 8th at 12-15 m/s at full demand (1.35 m/s^2) while 7th gives 1.9 m/s^2: above 12.8 m/s the
    engine speed in 8th stays over the full-demand down-shift curve.

    All speeds in rpm for readability; :meth:`select` works in SI.
    """

    params: TruckParams = TruckParams()
    up_lo_rpm: float = 1250.0
    up_hi_rpm: float = 2050.0
    down_lo_rpm: float = 750.0
    down_hi_rpm: float = 1250.0
    margin: float = 0.15
    min_dwell: float = 1.0
    reverse_lockout: float = 3.0
    min_reversal: float = 2.0

    def __post_init__(self) -> None:
        for name in ("up_lo_rpm", "up_hi_rpm", "down_lo_rpm", "down_hi_rpm", "margin", "min_dwell",
                     "reverse_lockout", "min_reversal"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) \
                    or value < 0:
                raise TruckParamsError(f"shift_map.{name}: {value!r} must be a finite number >= 0")
        if self.min_reversal > self.reverse_lockout:
            raise TruckParamsError(f"shift_map.min_reversal: {self.min_reversal!r} must be <= reverse_lockout "
                                   f"= {self.reverse_lockout!r}")
        if not self.down_lo_rpm < self.up_lo_rpm or not self.down_hi_rpm < self.up_hi_rpm:
            raise TruckParamsError(f"shift_map: down-shift curve ({self.down_lo_rpm}, {self.down_hi_rpm}) rpm must "
                                   f"lie below the up-shift curve ({self.up_lo_rpm}, {self.up_hi_rpm}) rpm")
        ratios = self.params.gear_ratios
        step = max((a / b for a, b in zip(ratios, ratios[1:])), default=1.0)
        for d in (0.0, 1.0):
            up, down = self.up_speed(d), self.down_speed(d)
            if up / step < down * (1 + self.margin):
                raise TruckParamsError(
                    f"shift_map: at demand {d} an up-shift at {up / RPM:.0f} rpm lands at {up / step / RPM:.0f} rpm, "
                    f"within margin {self.margin} of the down-shift curve {down / RPM:.0f} rpm (gear step {step:.2f})")
        self.last_shift_time = -math.inf
        self.last_direction = 0

    def up_speed(self, d: float) -> float:
        """Engine speed [rad/s] of the up-shift curve at demand fraction d."""
        d = min(max(float(d), 0.0), 1.0)
        return (self.up_lo_rpm + (self.up_hi_rpm - self.up_lo_rpm) * d) * RPM

    def down_speed(self, d: float) -> float:
        """Engine speed [rad/s] of the down-shift curve at demand fraction d."""
        d = min(max(float(d), 0.0), 1.0)
        return (self.down_lo_rpm + (self.down_hi_rpm - self.down_lo_rpm) * d) * RPM

    def curves(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Vehicle speeds [m/s] of the up-shift (gear g -> g+1) and down-shift (g+1 -> g) curves at demands d.

        Returns two arrays of shape (n_gears - 1, len(d)): the Fig. 4.2(a) picture.
        """
        p = self.params
        d = np.atleast_1d(np.asarray(d, dtype=float))
        up = np.array([[self.up_speed(x) * p.wheel_radius / p.eta(g) for x in d] for g in range(1, p.n_gears)])
        down = np.array([[self.down_speed(x) * p.wheel_radius / p.eta(g + 1) for x in d]
                         for g in range(1, p.n_gears)])
        return up, down

    def initial_gear(self, v: float, d: float = 0.3) -> int:
        """A gear whose engine speed at v lies between the curves (for starting a run at speed)."""
        p = self.params
        for g in range(p.n_gears, 0, -1):
            if engine_speed(p, v, g) >= self.down_speed(d) * (1 + self.margin) or g == 1:
                return g
        return 1

    def reset(self) -> None:
        """Forget the dwell timers."""
        self.last_shift_time = -math.inf
        self.last_direction = 0

    def state_dict(self) -> dict:
        """Serialisable dwell state."""
        return {"last_shift_time": self.last_shift_time, "last_direction": self.last_direction}

    def load_state_dict(self, state: dict) -> None:
        """Restore :meth:`state_dict`."""
        self.last_shift_time = float(state["last_shift_time"])
        self.last_direction = int(state["last_direction"])

    def _allowed(self, direction: int, t: float, forced: bool) -> bool:
        # times are multiples of the control step, written as k * 0.02 in one loop and as nanosecond stamps in
        # another: a dwell that ends exactly at a step must end there in both (2.8 - 0.8 is 1.9999999999999998)
        since = t - self.last_shift_time + 1e-9
        if self.last_direction == -direction:
            return since >= (self.min_reversal if forced else self.reverse_lockout)
        return forced or since >= self.min_dwell

    def select(self, gear: int, v: float, demand_fraction: float, t: float) -> int:
        """Gear to use at time t [s] given the current gear, speed v [m/s] and torque demand fraction.

        The fraction is clipped to [0, 1] for the curves; above 1 (:func:`demand_ratio`) it asks for a kick-down.
        """
        p = self.params
        gear = check_gear(p, gear)
        d_raw = float(demand_fraction)
        d = min(max(d_raw, 0.0), 1.0)
        omega = engine_speed(p, v, gear)
        new = gear
        # a kick-down (demand above what the gear gives); its engine-speed ceiling only worked out then
        if (d_raw > 1.0 and gear > 1
                and engine_speed(p, v, gear - 1) <= (kick_ceiling := self.up_speed(1.0) / (1 + self.margin))
                and self._allowed(-1, t, forced=True)):
            new = gear - 1
            while new > 1 and engine_speed(p, v, new - 1) <= kick_ceiling:
                new -= 1
            self.last_direction = -1
            self.last_shift_time = float(t)
            return new
        if omega > self.up_speed(d) and gear < p.n_gears:
            if self._allowed(+1, t, forced=omega > self.up_speed(1.0)):
                floor = self.down_speed(d) * (1 + self.margin)
                new = gear + 1
                while new < p.n_gears and engine_speed(p, v, new + 1) >= floor:
                    new += 1
        elif omega < self.down_speed(d) and gear > 1:
            if self._allowed(-1, t, forced=omega < p.idle_speed):
                ceiling = self.up_speed(d) / (1 + self.margin)
                new = gear - 1
                while new > 1 and engine_speed(p, v, new - 1) <= ceiling:
                    new -= 1
        if new != gear:
            self.last_direction = 1 if new > gear else -1
            self.last_shift_time = float(t)
        return new


class TruckPlant:
    """The truck as a plant with the one piece of state the physics needs: an ongoing gear change.

    During ``params.shift_time`` seconds after the gear changes, no engine torque reaches the wheels (the
    clutch is open; brakes still act). With shift_time = 0 this is exactly :func:`truck_acceleration`.
    """

    def __init__(self, params: TruckParams = TruckParams(), gear: int = 1) -> None:
        self.params = params
        self.gear = check_gear(params, gear)
        self.shift_end = -math.inf

    def acceleration(self, t: float, v: float, engine_torque: float, gear: int, brake_force: float,
                     headwind: float, grade: float) -> float:
        """dv/dt [m/s^2] at time t for the commanded torque, gear and brake (4.2)."""
        gear = check_gear(self.params, gear)
        if gear != self.gear:
            self.gear = gear
            self.shift_end = t + self.params.shift_time
        if t < self.shift_end:
            engine_torque = 0.0
        return truck_acceleration(self.params, v, engine_torque, gear, brake_force, headwind, grade)
