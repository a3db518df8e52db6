"""The simulated world (no rclpy): traffic chain, truck plant, disturbances, radar and V2V channel."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ccc_ros.models.chain import ChainSimulator
from ccc_ros.models.disturbances import ConstantSignal, disturbances
from ccc_ros.models.profiles import make_profile
from ccc_ros.models.truck import ShiftMap, TruckParams, TruckPlant, engine_speed
from ccc_ros.network import Channel, Network, bsm_temporary_id
from ccc_ros.security.signing import Credentials, bsm_payload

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
                           self.road_position)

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
class StepOutput:
    """Everything that happened during one control step."""

    time: float
    radar: list[RadarSample] = field(default_factory=list)
    bsm_deliveries: list[Delivery] = field(default_factory=list)


@dataclass
class TruckCommand:
    """The actuator command applied by the plant (zero-order hold)."""

    engine_torque: float = 0.0
    gear: int = 0
    brake_force: float = 0.0


def road_to_wgs84(s: float) -> tuple[float, float]:
    """Latitude, longitude [deg] of along-road position ``s`` [m] on the straight east-bound road."""
    lat = ROAD_ORIGIN_LAT_DEG
    lon = ROAD_ORIGIN_LON_DEG + math.degrees(s / (EARTH_RADIUS_M * math.cos(math.radians(lat))))
    return lat, lon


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
        self.truck_index = network.truck.index if network.truck else None
        self.params = truck_params or TruckParams()
        self.command = TruckCommand()  # replaced by the initial gear below when there is a truck
        self.truck_accel = 0.0
        rng_channel = np.random.default_rng([self.seed, 1])
        if network.disturbances:
            # (4.20) headwind and grade, their own seeded stream
            self.headwind, self.grade = disturbances(network.duration + 60.0, self.seed)
        else:
            self.headwind, self.grade = ConstantSignal(0.0, "headwind_mps"), ConstantSignal(0.0, "grade_rad")
        self.channel = V2VChannel(network.channel, rng_channel)
        # attackers use their own radio draws, so the genuine traffic is the same with and without them
        self.attack_channel = V2VChannel(Channel(latency=network.channel.latency, range=network.channel.range),
                                         np.random.default_rng([self.seed, 9]))
        self.credentials = credentials or {}
        self.attacker_credentials = attacker_credentials or {}
        self._phantom: dict[int, list[float]] = {}
        self.head = make_profile(network.vehicles[0].profile)
        external = {self.truck_index: self._truck_accel} if self.truck_index is not None else {}
        self.chain = ChainSimulator(network, self.head, dt=network.dt, external=external,
                                    stop_on_collision=False)
        self.lengths = self.chain.lengths
        self.accel = np.zeros(len(network.vehicles))
        self._msg_count = {v.index: 0 for v in network.vehicles if v.broadcasts}
        self._radar_every = max(1, int(round(1.0 / (network.radar.rate_hz * network.dt))))
        self._bsm_every = int(round(BSM_PERIOD_S / network.dt))
        self.receiver = self.truck_index if self.truck_index is not None else len(network.vehicles) - 1
        self.elevation = 0.0
        if self.truck_index is not None:
            gear = ShiftMap(self.params).initial_gear(float(self.chain.v[self.truck_index]))
            self.plant = TruckPlant(self.params, gear=gear)
            self.command = TruckCommand(0.0, gear, 0.0)

    # ---- truck plant ---------------------------------------------------------------------------
    def _truck_accel(self, t: float, s: np.ndarray, v: np.ndarray) -> float:
        c = self.command
        return self.plant.acceleration(t, float(v[self.truck_index]), c.engine_torque, c.gear, c.brake_force,
                                       float(self.headwind(t)), float(self.grade(t)))

    def apply_command(self, engine_torque: float, gear: int, brake_force: float) -> None:
        """Hold this actuator command until the next one (values are clipped by the plant model).

        Raises:
            ValueError: a non-finite torque or brake force, or a gear outside 1..n (naming the field).
        """
        for name, value in (("engine_torque", engine_torque), ("brake_force", brake_force)):
            if not math.isfinite(value):
                raise ValueError(f"command {name}: {value!r} is not finite")
        if not 1 <= int(gear) <= self.params.n_gears:
            raise ValueError(f"command gear: {gear!r} must be in 1..{self.params.n_gears}")
        self.command = TruckCommand(float(engine_torque), int(gear), max(0.0, float(brake_force)))

    @property
    def t(self) -> float:
        """Current sim time [s]."""
        return self.chain.t

    def truck_engine_speed(self) -> float:
        """Engine speed of the truck [rad/s] for its speed and engaged gear (0 in neutral)."""
        if self.truck_index is None or self.command.gear < 1:
            return 0.0
        return float(engine_speed(self.params, float(self.chain.v[self.truck_index]), self.command.gear))

    # ---- sensors -------------------------------------------------------------------------------
    def _radar(self) -> RadarSample:
        i = self.receiver
        rng = float(self.chain.s[i - 1] - self.lengths[i - 1] - self.chain.s[i])
        valid = 0.0 <= rng <= self.network.radar.max_range
        rate = float(self.chain.v[i - 1] - self.chain.v[i])
        return RadarSample(self.t, rng if valid else math.nan, rate if valid else math.nan, valid)

    def _bsm(self, index: int) -> BsmSample:
        s, v, a = float(self.chain.s[index]), float(self.chain.v[index]), float(self.accel[index])
        lat, lon = road_to_wgs84(s)
        count = self._msg_count[index]
        self._msg_count[index] = (count + 1) % 128
        return BsmSample(sender=index, temporary_id=bsm_temporary_id(index), msg_count=count,
                         generation_time=self.t, latitude=lat, longitude=lon, elevation=0.0, speed=v,
                         heading=90.0, accel_long=a, yaw_rate=0.0, length=float(self.lengths[index]),
                         width=2.5 if index == self.truck_index else 1.8,
                         brake_status=0x0F if a < BRAKE_LIGHT_DECEL else 0, road_position=s,
                         sec_mark=int(round(self.t * 1000)) % 60000).signed(self.credentials.get(index))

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
            self.attack_channel.send(self.t, j, sample, float(s - self.chain.s[self.receiver]))

    def _sense(self, out: StepOutput, k: int) -> None:
        if len(self.network.vehicles) > 1 and k % self._radar_every == 0:
            out.radar.append(self._radar())
        if k % self._bsm_every == 0:
            for index in self._msg_count:
                if index == self.receiver:
                    continue
                distance = float(self.chain.s[index] - self.chain.s[self.receiver])
                self.channel.send(self.t, index, self._bsm(index), distance)
        if self.network.security.attackers and k % self._bsm_every == self._bsm_every // 2:
            self._attack(k)     # attackers transmit half a period after the genuine senders

    def sense_initial(self) -> StepOutput:
        """Sensor outputs at t = 0, before the first step."""
        out = StepOutput(time=self.t)
        self._sense(out, self.chain.k)
        out.bsm_deliveries = self._deliver()
        return out

    def _deliver(self) -> list[Delivery]:
        got = self.channel.deliver(self.t)
        if self.network.security.attackers:
            got = sorted(got + self.attack_channel.deliver(self.t), key=lambda d: d.time)
        return got

    def advance(self) -> StepOutput:
        """Advance one control step; return the radar samples and BSM deliveries that happened in it."""
        out = StepOutput(time=self.t + self.step)
        for _ in range(self.substeps):
            v_before = self.chain.v.copy()
            self.chain.step()
            self.accel = (self.chain.v - v_before) / self.network.dt
            if self.truck_index is not None:
                self.truck_accel = float(self.accel[self.truck_index])
                self.elevation += math.sin(self.grade(self.t)) * float(self.chain.v[self.truck_index]) \
                    * self.network.dt
            self._sense(out, self.chain.k)
        out.time = self.t
        out.bsm_deliveries = self._deliver()
        return out
