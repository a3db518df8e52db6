"""The simulated world (no rclpy): traffic chain, truck plant, disturbances, radar and V2V channel."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ccc_ros.models.chain import ChainSimulator, Collision
from ccc_ros.models.disturbances import ConstantSignal, disturbances
from ccc_ros.models.profiles import make_profile
from ccc_ros.execution.benchmark import feedforward_torque
from ccc_ros.models.truck import ShiftMap, TruckParams, TruckPlant, allocate_axle_torque, engine_speed
from ccc_ros.network import Channel, Network, NetworkError, bsm_temporary_id
from ccc_ros import j2735
from ccc_ros.security.signing import Credentials, bsm_payload, extension_fields

from .channel import Delivery, V2VChannel

# The straight simulated road runs east from this WGS84 point (Ann Arbor, where Safety Pilot ran).
ROAD_ORIGIN_LAT_DEG = 42.2808
ROAD_ORIGIN_LON_DEG = -83.7430
EARTH_RADIUS_M = 6_378_137.0
BSM_PERIOD_S = 0.1
BRAKE_LIGHT_DECEL = -0.5  # [m/s^2] below this a sender reports its wheel brakes applied (all four: 0x0F)


@dataclass
class BsmSample:
    """What a sender puts in a BSM (J2735 core fields, SI units), with its signature when signed."""

    sender: int
    temporary_id: int
    msg_count: int
    generation_time: float
    latitude: float
    longitude: float
    elevation: float
    speed: float
    heading: float
    accel_long: float
    yaw_rate: float
    length: float
    width: float
    brake_status: int
    road_position: float
    sec_mark: int = 65535
    # the rest of J2735 part I and part II (ccc_msgs/BasicSafetyMessage documents the codes); defaults: unavailable
    semi_major_accuracy: float = math.nan
    semi_minor_accuracy: float = math.nan
    semi_major_orientation: float = math.nan
    transmission_state: int = j2735.TRANSMISSION_UNAVAILABLE
    steering_wheel_angle: float = math.nan
    accel_lat: float = math.nan
    accel_vert: float = math.nan
    traction_control: int = j2735.STATUS_UNAVAILABLE
    abs_status: int = j2735.STATUS_UNAVAILABLE
    stability_control: int = j2735.STATUS_UNAVAILABLE
    brake_boost: int = j2735.STATUS_UNAVAILABLE
    auxiliary_brakes: int = j2735.STATUS_UNAVAILABLE
    path_history: list = field(default_factory=list)     # of j2735.PathHistoryPoint, newest first
    path_history_count: int = j2735.PATH_COUNT_UNAVAILABLE
    radius_of_curvature: float = math.nan
    path_confidence: float = math.nan
    vehicle_class: int = j2735.VEHICLE_CLASS_UNKNOWN
    mass: float = math.nan
    height: float = math.nan
    certificate: bytes = b""
    signature: bytes = b""

    @property
    def generation_time_ns(self) -> int:
        """Generation time in integer nanoseconds (as stamped in the message)."""
        return int(round(self.generation_time * 1e9))

    def payload(self) -> bytes:
        """The signed bytes (:func:`ccc_ros.security.signing.bsm_payload`)."""
        return bsm_payload(self.temporary_id, self.msg_count, self.sec_mark, self.generation_time_ns,
                           self.latitude, self.longitude, self.elevation, self.speed, self.heading,
                           self.accel_long, self.yaw_rate, self.length, self.width, self.brake_status,
                           self.road_position, **extension_fields(self))

    def signed(self, cred: Credentials | None) -> "BsmSample":
        """This sample with its certificate and signature (unchanged without credentials)."""
        if cred is not None:
            self.certificate = cred.certificate_der
            self.signature = cred.sign(self.payload())
        return self


@dataclass
class RadarSample:
    """Radar on the truck's predecessor at ``time``."""

    time: float
    range: float
    range_rate: float
    valid: bool


@dataclass
class Sensed:
    """What one receiving vehicle (a CCC truck) sensed during a control step: its radar samples and the BSMs its
    radio delivered."""

    radar: list[RadarSample] = field(default_factory=list)
    bsm_deliveries: list[Delivery] = field(default_factory=list)


@dataclass
class StepOutput:
    """Everything that happened during one control step, per receiver (``sensed``, by vehicle index); ``radar``
    and ``bsm_deliveries`` are the first receiver's (the first truck's, or the last vehicle's without a truck)."""

    time: float
    sensed: dict[int, Sensed] = field(default_factory=dict)
    receiver: int = -1

    @property
    def radar(self) -> list[RadarSample]:
        return self.sensed[self.receiver].radar

    @property
    def bsm_deliveries(self) -> list[Delivery]:
        return self.sensed[self.receiver].bsm_deliveries


@dataclass
class TruckCommand:
    """The actuator command applied by the plant (zero-order hold)."""

    engine_torque: float = 0.0
    gear: int = 0
    brake_force: float = 0.0


class TruckSim:
    """One CCC truck of the world: its plant (4.2), the actuator command it holds, its own disturbances (4.20)
    and the acceleration the last substep gave it."""

    def __init__(self, index: int, params: TruckParams, headwind, grade) -> None:
        self.index = index
        self.params = params
        self.headwind, self.grade = headwind, grade
        self.plant: TruckPlant | None = None
        self.command = TruckCommand()
        self.accel = 0.0
        self.fallback_accel: float | None = None   # its own brake hold, while commands are missing
        self.elevation = 0.0


class Radio:
    """The V2V radio of one receiving vehicle: its own channel draws (range, loss, latency per receiver, as
    radios are) and the attackers' transmissions it hears."""

    def __init__(self, index: int, channel: V2VChannel, attack_channel: V2VChannel) -> None:
        self.index = index
        self.channel = channel
        self.attack_channel = attack_channel


def road_to_wgs84(s: float) -> tuple[float, float]:
    """Latitude, longitude [deg] of along-road position ``s`` [m] on the straight east-bound road."""
    lat = ROAD_ORIGIN_LAT_DEG
    lon = ROAD_ORIGIN_LON_DEG + math.degrees(s / (EARTH_RADIUS_M * math.cos(math.radians(lat))))
    return lat, lon


class ReplayTraffic:
    """The replayed vehicles of a scenario (kind ``replay``): motion and BSM contents from one OpenACC recording.

    Along-road positions come from GNSS through the road-coordinate module (:class:`ccc_ros.road.AlongRoadTracker`
    via :func:`ccc_ros.io.openacc.openacc_case`), not from summed IVS + lengths: a BSM carries GNSS, so this is the
    coordinate a truck gets from the messages; it also spans vehicles whose logger failed (the handling file has no
    vehicle 9, hence no IVS8/IVS9) and it is exact on the circle (docs/road_coordinate.md: p95 error 0.25 m to the
    next car, 0.84 m three cars ahead). The frame is the truck's: the last replayed vehicle (the truck's
    predecessor, the tracker's ego) is at the integral of its recorded speed, every other replayed vehicle at that
    plus its GNSS along-road gap to it. Between the 10 Hz rows, positions and speeds are interpolated linearly; a
    missing sample is bridged by interpolation for the motion, but sends no BSM (its msg_count is skipped).
    The replayed vehicles never react to the truck.
    """

    def __init__(self, network: Network) -> None:
        from ccc_ros.io.openacc import headings_from_positions, openacc_case, read_openacc, smooth_derivative, \
            yaw_rate_from_heading
        from ccc_ros.io.records import DataError
        from ccc_ros.road.coordinate import LocalFrame
        self.indices = [v.index for v in network.vehicles if v.kind == "replay"]
        src = network.vehicles[0].replay
        nums = [network.vehicles[i].replay.vehicle for i in self.indices]
        try:
            f = read_openacc(src.path)
            case = openacc_case(f, ego=nums[-1], broadcasters=nums[:-1], along_road=True)
        except DataError as exc:
            raise NetworkError(f"vehicles[0].source: {exc}") from None
        t_file = f.time - f.time[0]
        self.i0 = int(np.searchsorted(t_file, src.start - 1e-6))
        self.time = t_file[self.i0:] - t_file[self.i0]          # sim time of each row from i0 on
        self.available_s = float(self.time[-1]) if len(self.time) else 0.0
        if network.duration > self.available_s + 1e-6:
            raise NetworkError(f"duration: {network.duration} s is longer than the recording from start "
                               f"{src.start} s ({self.available_s:.1f} s of {src.path})")
        rows = len(f.time)
        t_unix0 = case.meta["t0"]
        ego_road = np.full(rows, np.nan)
        for r in case.ego:
            ego_road[self._row(f.time, r.t - t_unix0)] = r.road_position
        gaps = {k: np.full(rows, np.nan) for k in nums[:-1]}
        for b in case.bsm:
            row = self._row(f.time, b.t_gen - t_unix0)
            gaps[b.temporary_id][row] = b.road_position - ego_road[row]
        frame = LocalFrame(*case.meta["frame_origin"])
        self.speed, self.pos, self.acc, self.fields, self.valid = {}, {}, {}, {}, {}
        v_last = self._fill(f.time, f.vehicle(nums[-1]).speed)
        s_last = np.concatenate([[0.0], np.cumsum(0.5 * (v_last[1:] + v_last[:-1]) * np.diff(f.time))])
        for idx, k in zip(self.indices, nums):
            veh = f.vehicle(k)
            v = self._fill(f.time, veh.speed)
            s = s_last if k == nums[-1] else s_last + self._fill(f.time, gaps[k])
            e, n, _ = frame.to_enu(veh.lat, veh.lon)
            heading = headings_from_positions(e, n)
            accel = smooth_derivative(f.time, veh.speed)
            self.speed[idx], self.pos[idx] = v[self.i0:], s[self.i0:]
            self.acc[idx] = self._fill(f.time, accel)[self.i0:]
            self.fields[idx] = np.column_stack([veh.lat, veh.lon, veh.alt, veh.speed, heading, accel,
                                                yaw_rate_from_heading(f.time, heading)])[self.i0:]
            self.valid[idx] = (veh.valid & np.isfinite(heading))[self.i0:]
        self.recorded_vehicles = nums
        self.file = src.path
        # rows x vehicles, for interpolation at every integration stage
        self._P, self._V, self._A = (np.column_stack([d[i] for i in self.indices])
                                     for d in (self.pos, self.speed, self.acc))

    @staticmethod
    def _row(time: np.ndarray, t: float) -> int:
        return int(np.clip(np.searchsorted(time, t - 0.05), 0, len(time) - 1))

    @staticmethod
    def _fill(t: np.ndarray, x: np.ndarray) -> np.ndarray:
        ok = np.isfinite(x)
        if not ok.any():
            raise NetworkError("vehicles[0].source: a replayed vehicle has no valid sample")
        return np.interp(t, t[ok], x[ok])

    def _at(self, t: float) -> tuple[int, float]:
        x = t / BSM_PERIOD_S
        k = int(math.floor(x + 1e-9))
        k = min(max(k, 0), len(self.time) - 2)
        return k, min(max(x - k, 0.0), 1.0)

    def state(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Positions, speeds and accelerations of the replayed vehicles (in ``indices`` order) at sim time t."""
        k, w = self._at(t)
        return tuple((1 - w) * m[k] + w * m[k + 1] for m in (self._P, self._V, self._A))

    def head_speed(self, t: float) -> float:
        """Speed of replayed vehicle 0 at t (the chain's head profile)."""
        k, w = self._at(t)
        return float((1 - w) * self.speed[0][k] + w * self.speed[0][k + 1])

    def row(self, t: float) -> int:
        """The recording row (from the start row) sampled at sim time t."""
        return int(round(t / BSM_PERIOD_S))

    def sample(self, index: int, t: float):
        """(lat, lon, alt, speed, heading, accel, yaw_rate, road position, row) recorded at t, or None if missing."""
        r = self.row(t)
        if r >= len(self.time) or not self.valid[index][r]:
            return None
        return (*self.fields[index][r], float(self.pos[index][r]), r + self.i0)


class World:
    """The simulated chain, stepped in control steps of ``step`` seconds (substeps of network.dt).

    Args:
        network: the scenario.
        step: control step [s]; a multiple of network.dt that divides the BSM period 0.1 s.
        seed: overrides the scenario seed.
        truck_params: the real truck (Appendix B by default).
        credentials: vehicle index -> signing credentials (BSMs are unsigned without).
        attacker_credentials: attacker number -> the credentials it signs with (an outsider's are not issued
            by the trusted CA; an insider's are its target's).
    """

    def __init__(self, network: Network, step: float = 0.02, seed: int | None = None,
                 truck_params: TruckParams | None = None, credentials: dict[int, Credentials] | None = None,
                 attacker_credentials: dict[int, Credentials] | None = None) -> None:
        self.network = network
        self.seed = network.seed if seed is None else seed
        self.substeps = int(round(step / network.dt))
        if self.substeps < 1 or abs(self.substeps * network.dt - step) > 1e-9:
            raise ValueError(f"step {step} must be a positive multiple of dt {network.dt}")
        if abs(round(BSM_PERIOD_S / step) * step - BSM_PERIOD_S) > 1e-9:
            raise ValueError(f"step {step} must divide the BSM period {BSM_PERIOD_S} s")
        self.step = step
        self.params = truck_params or TruckParams()
        self.truck_indices = [v.index for v in network.trucks]
        self.truck_index = self.truck_indices[0] if self.truck_indices else None
        if network.disturbances:
            # (4.20) headwind and grade per truck, each from its own seeded stream (the first truck's is the
            # scenario seed's)
            def signals(k: int):
                return disturbances(network.duration + 60.0, self.seed if k == 0 else [self.seed, 20 + k])
        else:
            def signals(k: int):
                return ConstantSignal(0.0, "headwind_mps"), ConstantSignal(0.0, "grade_rad")
        self.trucks = {i: TruckSim(i, self.params, *signals(k)) for k, i in enumerate(self.truck_indices)}
        first = self.trucks.get(self.truck_index)
        self.headwind, self.grade = (first.headwind, first.grade) if first else signals(0)
        # one radio per receiver: every truck (without one, the last vehicle listens, as a roadside logger);
        # the first receiver draws from the streams a single-receiver world always had
        receivers = self.truck_indices or [len(network.vehicles) - 1]
        self.radios = {i: Radio(i, V2VChannel(network.channel, np.random.default_rng([self.seed, 1] if k == 0
                                                                                     else [self.seed, 1, i])),
                                # attackers use their own radio draws, so the genuine traffic is the same with
                                # and without them
                                V2VChannel(Channel(latency=network.channel.latency, range=network.channel.range),
                                           np.random.default_rng([self.seed, 9] if k == 0 else [self.seed, 9, i])))
                       for k, i in enumerate(receivers)}
        self.receiver = receivers[0]
        self.channel = self.radios[self.receiver].channel
        self.attack_channel = self.radios[self.receiver].attack_channel
        self.credentials = credentials or {}
        self.attacker_credentials = attacker_credentials or {}
        self._phantom: dict[int, list[float]] = {}
        external = {i: self._truck_accel_fn(i) for i in self.truck_indices}
        self.replay = ReplayTraffic(network) if network.vehicles[0].kind == "replay" else None
        if self.replay is None:
            self.head = make_profile(network.vehicles[0].profile)
            self.chain = ChainSimulator(network, self.head, dt=network.dt, external=external,
                                        stop_on_collision=False)
        else:
            self.head = self.replay.head_speed
            for idx in self.replay.indices[1:]:
                external[idx] = self._replay_accel(idx)
            s0, v0 = self._replay_initial_state()
            self.chain = ChainSimulator(network, self.head, dt=network.dt, s0=s0, v0=v0, external=external,
                                        stop_on_collision=False)
        self.lengths = self.chain.lengths
        self.accel = np.zeros(len(network.vehicles))
        self._msg_count = {v.index: 0 for v in network.vehicles if v.broadcasts}
        self._histories: dict[int, j2735.PathHistory] = {}     # per sender: its part II path history
        self._radar_every = max(1, int(round(1.0 / (network.radar.rate_hz * network.dt))))
        self._bsm_every = int(round(BSM_PERIOD_S / network.dt))
        for truck in self.trucks.values():
            gear = ShiftMap(self.params).initial_gear(float(self.chain.v[truck.index]))
            truck.plant = TruckPlant(self.params, gear=gear)
            # the truck starts as the uniform flow has it, in equilibrium: the torque that holds its speed
            truck.command = self._command_for(0.0, gear, truck.index)

    # ---- the first truck's state, by the names a single-truck world has ---------------------------
    @property
    def command(self) -> TruckCommand:
        """The first truck's held actuator command."""
        t = self.trucks.get(self.truck_index)
        return t.command if t else TruckCommand()

    @property
    def plant(self) -> TruckPlant | None:
        return self.trucks[self.truck_index].plant if self.truck_index is not None else None

    @property
    def truck_accel(self) -> float:
        """The first truck's acceleration over the last substep [m/s^2]."""
        return self.trucks[self.truck_index].accel if self.truck_index is not None else 0.0

    @property
    def plant_fallback_accel(self) -> float | None:
        """The first truck's brake hold deceleration while its commands are missing (None: commanded)."""
        return self.trucks[self.truck_index].fallback_accel if self.truck_index is not None else None

    @property
    def elevation(self) -> float:
        return self.trucks[self.truck_index].elevation if self.truck_index is not None else 0.0

    def _truck(self, index: int | None) -> TruckSim:
        i = self.truck_index if index is None else index
        if i not in self.trucks:
            raise ValueError(f"vehicle {index!r} is not a CCC truck of this world (trucks: {self.truck_indices})")
        return self.trucks[i]

    # ---- replayed traffic ----------------------------------------------------------------------
    def _replay_accel(self, idx: int):
        k = self.replay.indices.index(idx)

        def accel(t: float, s: np.ndarray, v: np.ndarray) -> float:
            j, w = self.replay._at(t)
            return float((1 - w) * self.replay._A[j, k] + w * self.replay._A[j + 1, k])
        return accel

    def _replay_initial_state(self) -> tuple[np.ndarray, np.ndarray]:
        """Replayed vehicles where the recording has them at t = 0; a truck behind the last one at the
        uniform-flow gap V^-1(v) of its range policy for that vehicle's speed (or its initial_gap/_speed)."""
        n = len(self.network.vehicles)
        s, v = np.zeros(n), np.zeros(n)
        m = len(self.replay.indices)
        s[:m], v[:m], _ = self.replay.state(0.0)
        for veh in self.network.vehicles[m:]:
            i = veh.index
            v_ahead = float(v[i - 1])
            gap = veh.initial_gap if veh.initial_gap is not None else \
                float(veh.range_policy.gap(min(v_ahead, veh.range_policy.v_max)))
            s[i] = s[i - 1] - self.network.vehicles[i - 1].length - gap
            v[i] = veh.initial_speed if veh.initial_speed is not None else v_ahead
        return s, v

    def _replay_apply(self) -> None:
        """Put the replayed vehicles where the recording has them; only the truck can collide (the recorded
        gaps are GNSS-derived and may touch zero in a stop; the replayed cars do not see the truck anyway)."""
        m = len(self.replay.indices)
        ch = self.chain
        ch.s[:m], ch.v[:m], _ = self.replay.state(ch.t)
        if ch.collision is not None and ch.collision.follower < m:
            ch.collision = None
        for i in self.truck_indices:
            if ch.collision is not None:
                break
            gap = float(ch.s[i - 1] - self.lengths[i - 1] - ch.s[i])
            if gap < 0.0:
                ch.collision = Collision(time=ch.t, follower=i, gap=gap)

    # ---- truck plant ---------------------------------------------------------------------------
    def _truck_accel_fn(self, index: int):
        truck = self.trucks[index]

        def accel(t: float, s: np.ndarray, v: np.ndarray) -> float:
            c = truck.command
            return truck.plant.acceleration(t, float(v[index]), c.engine_torque, c.gear, c.brake_force,
                                            float(truck.headwind(t)), float(truck.grade(t)))
        return accel

    def apply_command(self, engine_torque: float, gear: int, brake_force: float, truck: int | None = None) -> None:
        """Hold this actuator command on ``truck`` (vehicle index; default the first truck) until the next one
        (values are clipped by the plant model).

        Raises:
            ValueError: a non-finite torque or brake force, or a gear outside 1..n (naming the field), or a
                vehicle that is not a truck.
        """
        tr = self._truck(truck)
        for name, value in (("engine_torque", engine_torque), ("brake_force", brake_force)):
            if not math.isfinite(value):
                raise ValueError(f"command {name}: {value!r} is not finite")
        if not 1 <= int(gear) <= self.params.n_gears:
            raise ValueError(f"command gear: {gear!r} must be in 1..{self.params.n_gears}")
        tr.command = TruckCommand(float(engine_torque), int(gear), max(0.0, float(brake_force)))
        tr.fallback_accel = None

    def _command_for(self, accel: float, gear: int, truck: int | None = None) -> TruckCommand:
        """The actuator command that gives ``truck`` ``accel`` now: (4.2) solved for the axle torque with the
        truck's own parameters, split into engine torque and service brake."""
        tr = self._truck(truck)
        v, t = float(self.chain.v[tr.index]), self.t
        axle = feedforward_torque(self.params.theta(), accel, v, float(tr.grade(t)), float(tr.headwind(t)))
        engine_torque, brake = allocate_axle_torque(self.params, axle, gear, v)
        return TruckCommand(engine_torque, gear, brake)

    def hold_deceleration(self, decel: float, jerk: float, truck: int | None = None) -> None:
        """The truck's own brake controller when no command comes (a real truck's engine and brake ECUs time
        out the same way): from its acceleration now, ramp at ``jerk`` [m/s^3] to ``-decel`` [m/s^2] and hold
        it until the truck stands; call once per step until a command comes again (:meth:`apply_command`)."""
        tr = self._truck(truck)
        a0 = tr.accel if tr.fallback_accel is None else tr.fallback_accel
        a = max(-decel, min(a0, 0.0) - jerk * self.step)
        tr.fallback_accel = a
        tr.command = self._command_for(a, max(1, tr.command.gear), tr.index)

    @property
    def t(self) -> float:
        """Current sim time [s]."""
        return self.chain.t

    def truck_engine_speed(self, truck: int | None = None) -> float:
        """Engine speed of ``truck`` (default the first) [rad/s] for its speed and engaged gear (0 in neutral)."""
        if self.truck_index is None:
            return 0.0
        tr = self._truck(truck)
        if tr.command.gear < 1:
            return 0.0
        return float(engine_speed(self.params, float(self.chain.v[tr.index]), tr.command.gear))

    # ---- sensors -------------------------------------------------------------------------------
    def _radar(self, i: int) -> RadarSample:
        j = self.chain.predecessor(i)       # i - 1 unless a vehicle has not cut in yet
        rng = float(self.chain.s[j] - self.lengths[j] - self.chain.s[i])
        valid = 0.0 <= rng <= self.network.radar.max_range
        rate = float(self.chain.v[j] - self.chain.v[i])
        return RadarSample(self.t, rng if valid else math.nan, rate if valid else math.nan, valid)

    def j2735_fields(self, index: int, a: float) -> dict:
        """The J2735 fields of a simulated vehicle beyond position and motion, now, for its acceleration ``a``
        [m/s^2] (the :class:`BsmSample` keywords; docs/bsm.md).

        The truck reports its actuators: wheel brakes exactly while the service-brake force is > 0, the engine
        brake as the auxiliary brake while the engine torque is < 0, its gear as the transmission state, its mass.
        A car of the chain has no actuator model: its brake lights follow its deceleration (BRAKE_LIGHT_DECEL)
        and what it does not model is unavailable. Neither models wheel slip, so traction control, ABS,
        stability control and brake assist are unavailable. The road is straight and flat: steering wheel angle
        and lateral acceleration 0, the accelerometer's vertical reading g cos(grade), a straight predicted path
        with full confidence. The fixes are the true positions (road_to_wgs84; the sim has no GNSS noise
        model), hence an error ellipse of 0 m, whose orientation a circle does not have (unavailable)."""
        fields = dict(semi_major_accuracy=0.0, semi_minor_accuracy=0.0, steering_wheel_angle=0.0, accel_lat=0.0,
                      radius_of_curvature=j2735.RADIUS_STRAIGHT_M, path_confidence=100.0)
        if index in self.trucks:
            c = self.trucks[index].command
            fields.update(brake_status=j2735.BRAKES_ALL_WHEELS if c.brake_force > 0.0 else j2735.BRAKES_NONE,
                          auxiliary_brakes=j2735.STATUS_ON if c.engine_torque < 0.0 else j2735.STATUS_OFF,
                          transmission_state=j2735.transmission_state(c.gear),
                          accel_vert=self.params.g * math.cos(float(self.trucks[index].grade(self.t))),
                          vehicle_class=j2735.VEHICLE_CLASS_TRUCK, mass=float(self.params.mass))
        else:
            fields.update(brake_status=j2735.BRAKES_ALL_WHEELS if a < BRAKE_LIGHT_DECEL else j2735.BRAKES_NONE,
                          accel_vert=self.params.g, vehicle_class=j2735.VEHICLE_CLASS_PASSENGER)
        return fields

    def _path_history(self, index: int, now: j2735.PathPoint) -> dict:
        """Part II path history of ``index`` at ``now`` (its trajectory so far, J2945/1's chord rule)."""
        history = self._histories.setdefault(index, j2735.PathHistory())
        history.update(now)
        points = history.points(now)
        return dict(path_history=points, path_history_count=len(points))

    def _bsm(self, index: int) -> BsmSample | None:
        if self.replay is not None and index in self.replay.indices:
            return self._replay_bsm(index)
        s, v, a = float(self.chain.s[index]), float(self.chain.v[index]), float(self.accel[index])
        lat, lon = road_to_wgs84(s)
        count = self._msg_count[index]
        self._msg_count[index] = (count + 1) % 128
        return BsmSample(sender=index, temporary_id=bsm_temporary_id(index), msg_count=count,
                         generation_time=self.t, latitude=lat, longitude=lon, elevation=0.0, speed=v,
                         heading=90.0, accel_long=a, yaw_rate=0.0, length=float(self.lengths[index]),
                         width=2.5 if index in self.trucks else 1.8, road_position=s,
                         sec_mark=int(round(self.t * 1000)) % 60000,
                         **self.j2735_fields(index, a),
                         **self._path_history(index, j2735.PathPoint(self.t, lat, lon, 0.0, v, 90.0))
                         ).signed(self.credentials.get(index))

    def _replay_bsm(self, index: int) -> BsmSample | None:
        """The BSM of a replayed vehicle from its recorded GNSS sample of this instant (None if missing)."""
        got = self.replay.sample(index, self.t)
        if got is None:
            return None
        lat, lon, alt, speed, heading, accel, yaw, road, row = got
        # a recorded car: what OpenACC logs (GNSS, speed, derived heading/acceleration/yaw rate), its brake lights
        # from its deceleration, a path history from its recorded fixes; everything else unavailable
        return BsmSample(sender=index, temporary_id=bsm_temporary_id(index), msg_count=row % 128,
                         generation_time=self.t, latitude=float(lat), longitude=float(lon), elevation=float(alt),
                         speed=float(speed), heading=float(heading),
                         accel_long=float(accel) if math.isfinite(accel) else 0.0,
                         yaw_rate=float(yaw) if math.isfinite(yaw) else 0.0, length=float(self.lengths[index]),
                         width=1.9, brake_status=0x0F if accel < BRAKE_LIGHT_DECEL else 0, road_position=road,
                         sec_mark=int(round(self.t * 1000)) % 60000, vehicle_class=j2735.VEHICLE_CLASS_PASSENGER,
                         **self._path_history(index, j2735.PathPoint(self.t, float(lat), float(lon), float(alt),
                                                                     float(speed), float(heading)))
                         ).signed(self.credentials.get(index))

    def _attack(self, k: int) -> None:
        """The scenario's attackers transmit (outsider: a phantom braking hard; insider: implausible data)."""
        for n, atk in enumerate(self.network.security.attackers):
            if self.t < atk.start - 1e-9:
                continue
            j = atk.impersonate
            if atk.kind == "outsider":
                s, v, count = self._phantom.setdefault(n, [float(self.chain.s[j]), float(self.chain.v[j]), 0])
                dt = BSM_PERIOD_S
                v_new = max(0.0, v - atk.decel * dt)
                s += 0.5 * (v + v_new) * dt
                self._phantom[n] = [s, v_new, (count + 1) % 128]
                accel = -atk.decel if v_new > 0 else 0.0
            else:
                s, v_new, accel, count = float(self.chain.s[j]) + 40.0, 0.0, -10.0, self._msg_count[j]
            lat, lon = road_to_wgs84(s)
            sample = BsmSample(sender=j, temporary_id=bsm_temporary_id(j), msg_count=int(count),
                               generation_time=self.t, latitude=lat, longitude=lon, elevation=0.0, speed=v_new,
                               heading=90.0, accel_long=accel, yaw_rate=0.0, length=float(self.lengths[j]),
                               width=1.8, brake_status=0x0F, road_position=s,
                               sec_mark=int(round(self.t * 1000)) % 60000).signed(self.attacker_credentials.get(n))
            for radio in self.radios.values():
                radio.attack_channel.send(self.t, j, sample, float(s - self.chain.s[radio.index]))

    def _sense(self, out: StepOutput, k: int) -> None:
        if len(self.network.vehicles) > 1 and k % self._radar_every == 0:
            for i in self.radios:
                out.sensed[i].radar.append(self._radar(i))
        if k % self._bsm_every == 0:
            for index in self._msg_count:
                heard_by = [r for r in self.radios.values() if r.index != index]
                if not heard_by:
                    continue
                sample = self._bsm(index)
                if sample is None:
                    continue
                for radio in heard_by:       # one broadcast, drawn for by each receiver's radio
                    radio.channel.send(self.t, index, sample, float(self.chain.s[index] - self.chain.s[radio.index]))
        if self.network.security.attackers and k % self._bsm_every == self._bsm_every // 2:
            self._attack(k)     # attackers transmit half a period after the genuine senders

    def _output(self, time: float) -> StepOutput:
        return StepOutput(time=time, sensed={i: Sensed() for i in self.radios}, receiver=self.receiver)

    def sense_initial(self) -> StepOutput:
        """Sensor outputs at t = 0, before the first step."""
        out = self._output(self.t)
        self._sense(out, self.chain.k)
        self._deliver(out)
        return out

    def _deliver(self, out: StepOutput) -> None:
        for i, radio in self.radios.items():
            got = radio.channel.deliver(self.t)
            if self.network.security.attackers:
                got = sorted(got + radio.attack_channel.deliver(self.t), key=lambda d: d.time)
            out.sensed[i].bsm_deliveries = got

    def advance(self) -> StepOutput:
        """Advance one control step; return the radar samples and BSM deliveries that happened in it."""
        chain, dt, trucks = self.chain, self.network.dt, self.trucks.values()
        out = self._output(chain.t + self.step)
        for _ in range(self.substeps):
            # the step replaces chain.v by a new array (it never writes into it); a replay writes into it after
            v_before = chain.v if self.replay is None else chain.v.copy()
            chain.step()
            if self.replay is not None:
                self._replay_apply()
            self.accel = accel = (chain.v - v_before) / dt
            if trucks:
                t, v = chain.t, chain.v
                for tr in trucks:
                    tr.accel = float(accel[tr.index])
                    tr.elevation += math.sin(tr.grade(t)) * float(v[tr.index]) * dt
            self._sense(out, chain.k)
        out.time = chain.t
        self._deliver(out)
        return out
