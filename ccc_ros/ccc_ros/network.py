"""The network / scenario description shared by the simulator, the launcher and the design tools.

One YAML file describes a single-lane chain (index 0 = head, vehicle i follows i-1), the links each
following vehicle uses in the law (2.12), the V2V channel and the run. Every field is checked here,
before anything starts, and a bad value raises :class:`NetworkError` naming the field and the value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import yaml

from .models.range_policy import RangePolicy, RangePolicyError


class NetworkError(ValueError):
    """A scenario / network file that cannot be used; the message names the field and the value."""


# Plausibility limits. A value beyond one is a typo or a unit slip (a gain of 1e9 1/s, a delay of 1e6 s), not a
# scenario: the integrator would run it and the actuators would saturate, so it is refused with field, value and
# limit. The README's "Scenario YAML" lists them.
MAX_GAIN = 10.0             # |alpha|, |beta| [1/s]; the dissertation's diagrams span -1.5..4.5
MAX_DELAY_S = 5.0           # link delays, channel latency and jitter [s]; human reaction 0.5-1 s, V2V 0.1-0.4 s
MAX_SPEED_MPS = 45.0        # every speed [m/s] (162 km/h): head profiles (sinusoid mean +- amplitude, CSV
                            # values), initial and cut-in speeds, range-policy v_max
MAX_OMEGA = 10.0            # sinusoid angular frequency [rad/s]; the paper excites 1.45 rad/s
MAX_LENGTH_M = 60.0         # vehicle length [m]; a road train is 53.5 m
MAX_GAP_M = 5000.0          # initial_gap [m]; section 5.4 starts a car 1200 m behind
MAX_POLICY_GAP_M = 200.0    # range policy h_st, h_go [m]
MAX_POLICY_SLOPE = 5.0      # steepest V'(h) of a range policy [1/s]: it multiplies alpha in (2.20) like a gain
MAX_RANGE_M = 3000.0        # channel range, radar max_range, sensing_range [m]; DSRC reaches ~1 km
MAX_RADAR_RATE_HZ = 100.0   # radar rate [Hz]
# start_time: the wall-clock date a sim run's bag is stamped from (sim time 0). A fixed default keeps runs
# reproducible; the plausible range is that of the drives and data sets ccc works with (and of int64 ns).
DEFAULT_START_TIME = "2025-01-01T00:00:00Z"
START_TIME_RANGE = ("2000-01-01T00:00:00Z", "2100-01-01T00:00:00Z")
MAX_DURATION_S = 86400.0    # duration and every time in the scenario [s] (profile, cut-in, maneuver, attack)
MIN_ACCEL_MPS2, MAX_ACCEL_MPS2 = -15.0, 10.0   # maneuver acceleration [m/s^2]; a truck brakes at most ~8
MAX_DECEL_MPS2 = 15.0       # an attacker's forged deceleration [m/s^2]
MAX_BURST_LENGTH = 1000.0   # mean Gilbert-Elliott burst [packets]
MAX_SEED = 2 ** 31 - 1      # a ROS integer parameter of every node


VEHICLE_KINDS = ("head", "human", "ccc", "truck", "replay")


def bsm_temporary_id(index: int) -> int:
    """BSM temporary id of scenario vehicle ``index``: its 1-based position in the chain (as in imported logs)."""
    return index + 1
PROFILE_KINDS = ("constant", "sinusoid", "steps", "csv")


@dataclass(frozen=True)
class Link:
    """One term of the law (2.12): vehicle i looks at vehicle ``source`` with gains and delay xi."""

    source: int
    alpha: float
    beta: float
    delay: float
    via: str = "radar"   # how the CCC truck measures it: "radar" (the predecessor only) or "v2v" (BSMs)


@dataclass(frozen=True)
class Profile:
    """Speed profile of the head vehicle."""

    kind: str
    params: Mapping[str, Any]


@dataclass(frozen=True)
class ReplaySource:
    """Where a ``replay`` vehicle's motion comes from: vehicle ``vehicle`` (1-based platoon position) of the
    OpenACC CSV ``path``, from ``start`` seconds into the file (sim t = 0 is the file row at ``start``)."""

    path: str
    vehicle: int
    start: float = 0.0


@dataclass(frozen=True)
class CutIn:
    """The vehicle drives in the next lane until ``time`` [s], then changes into the chain's lane in the middle
    of the gap between the vehicles ahead of and behind it, at ``speed`` [m/s] (Fig. 5.6). Before that it is
    no one's predecessor: its follower follows (and links to) the vehicle ahead of it."""

    time: float
    speed: float


@dataclass(frozen=True)
class Maneuver:
    """The driver overrides the law: the vehicle's acceleration is ``accel`` [m/s^2] for ``start`` <= t <
    ``end`` [s] (speed kept >= 0), e.g. §5.4's vehicle 2 braking at -0.4 m/s^2 from 64 s to 70 s."""

    start: float
    end: float
    accel: float


@dataclass(frozen=True)
class Vehicle:
    """One vehicle of the chain."""

    index: int
    kind: str
    length: float
    broadcasts: bool
    range_policy: RangePolicy
    links: tuple[Link, ...] = ()
    profile: Profile | None = None
    initial_gap: float | None = None
    initial_speed: float | None = None
    sensing_range: float = math.inf
    replay: ReplaySource | None = None
    cut_in: CutIn | None = None
    maneuvers: tuple[Maneuver, ...] = ()

    def link_from(self, source: int) -> Link | None:
        """The link from ``source`` (the radar one for the predecessor), or None."""
        return next((lk for lk in self.links if lk.source == source and lk.via == "radar"),
                    next((lk for lk in self.links if lk.source == source), None))


@dataclass(frozen=True)
class Channel:
    """V2V channel: latency [s], jitter [s] (uniform in [0, jitter]), mean packet loss, range [m].

    ``model`` "bernoulli": each packet lost independently with probability ``loss``. "gilbert_elliott":
    bursty loss, a two-state Markov chain per sender (all packets lost in the bad state) with stationary loss
    ``loss`` and mean burst length ``burst_length`` packets.
    """

    latency: float = 0.0
    jitter: float = 0.0
    loss: float = 0.0
    range: float = 1000.0
    model: str = "bernoulli"
    burst_length: float = 1.0


@dataclass(frozen=True)
class Radar:
    """Radar on the predecessor: rate [Hz], max range [m]."""

    rate_hz: float = 20.0
    max_range: float = 250.0


@dataclass(frozen=True)
class Attacker:
    """A misbehaving radio. ``outsider``: no valid certificate, forges BSMs under the id of vehicle
    ``impersonate`` showing it braking at ``decel`` from ``start``. ``insider``: holds a valid certificate of
    vehicle ``impersonate`` and adds kinematically implausible BSMs (teleports, sudden stops) to its stream."""

    kind: str
    impersonate: int
    start: float = 0.0
    decel: float = 8.0


@dataclass(frozen=True)
class Security:
    """``sign``: every broadcaster signs with a certificate of the scenario's test CA; the truck verifies."""

    sign: bool = False
    attackers: tuple[Attacker, ...] = ()


@dataclass(frozen=True)
class Network:
    """A whole scenario; see the module docstring."""

    vehicles: tuple[Vehicle, ...]
    range_policy: RangePolicy
    channel: Channel = Channel()
    radar: Radar = Radar()
    duration: float = 300.0
    seed: int = 1
    dt: float = 0.01
    h_star: float | None = None
    disturbances: bool = False
    security: Security = Security()
    start_time_ns: int = 0
    source: str = "<dict>"
    extra: Mapping[str, Any] = field(default_factory=dict)

    @property
    def trucks(self) -> list[Vehicle]:
        """The CCC trucks (kind 'truck'), front to back."""
        return [v for v in self.vehicles if v.kind == "truck"]

    @property
    def truck(self) -> Vehicle | None:
        """The first CCC truck, if the scenario has one."""
        return next((v for v in self.vehicles if v.kind == "truck"), None)

    def truck_at(self, index: int | None, purpose: str) -> Vehicle:
        """CCC truck ``index`` (default the first), or NetworkError naming it and ``purpose`` ("to plan for")."""
        if index is None:
            if self.truck is None:
                raise NetworkError(f"vehicles: the scenario has no vehicle of kind 'truck' {purpose}")
            return self.truck
        if not 0 <= index < len(self.vehicles) or self.vehicles[index].kind != "truck":
            raise NetworkError(f"vehicles[{index}]: not a vehicle of kind 'truck' {purpose}")
        return self.vehicles[index]

    @property
    def broadcasters(self) -> list[int]:
        """Indices of the vehicles that send BSMs."""
        return [v.index for v in self.vehicles if v.broadcasts]


TOP_KEYS = {"range_policy", "vehicles", "channel", "radar", "duration", "seed", "dt", "h_star", "start_time",
            "disturbances", "name", "description", "execution", "planning", "security", "perception"}
SECURITY_KEYS = {"sign", "attackers"}
ATTACKER_KEYS = {"kind", "impersonate", "start", "decel"}
ATTACKER_KINDS = ("outsider", "insider")
VEHICLE_KEYS = {"kind", "length", "broadcasts", "links", "range_policy", "profile", "initial_gap",
                "initial_speed", "sensing_range", "name", "source", "cut_in", "maneuvers"}
CUT_IN_KEYS = {"time", "speed"}
MANEUVER_KEYS = {"start", "end", "accel"}
REPLAY_SOURCE_KEYS = {"path", "vehicle", "start"}
REPLAY_FOLLOWER_KINDS = ("truck",)
LINK_KEYS = {"from", "alpha", "beta", "delay", "via"}
CHANNEL_KEYS = {"latency", "jitter", "loss", "range", "model", "burst_length"}
CHANNEL_MODELS = ("bernoulli", "gilbert_elliott")
RADAR_KEYS = {"rate_hz", "max_range"}
RANGE_POLICY_KEYS = {"v_max", "h_st", "h_go", "shape"}


def _check_keys(where: str, data: Any, allowed: set[str]) -> Mapping[str, Any]:
    if not isinstance(data, Mapping):
        raise NetworkError(f"{where}: expected a mapping, got {type(data).__name__} {data!r}")
    unknown = sorted(set(data) - allowed)
    if unknown:
        raise NetworkError(f"{where}.{unknown[0]}: unknown key (allowed: {', '.join(sorted(allowed))})")
    return data


def _number(where: str, value: Any, *, lo: float | None = None, hi: float | None = None,
            lo_open: bool = False, allow_inf: bool = False, limit: float | None = None) -> float:
    """``value`` as a float in [lo, hi] (``lo_open``: > lo) and, where ``limit`` is given, within the
    plausibility limit |value| <= limit (infinity, where allowed, means "none" and is exempt)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise NetworkError(f"{where}: {value!r} is not a number")
    value = float(value)
    if math.isnan(value) or (math.isinf(value) and not allow_inf):
        raise NetworkError(f"{where}: {value!r} is not finite")
    if lo is not None and (value < lo or (lo_open and value == lo)):
        raise NetworkError(f"{where}: {value!r} must be {'>' if lo_open else '>='} {lo}")
    if hi is not None and value > hi:
        raise NetworkError(f"{where}: {value!r} must be <= {hi}")
    if limit is not None and math.isfinite(value) and abs(value) > limit:
        raise NetworkError(f"{where}: {value!r} is implausible: |{where.rsplit('.', 1)[-1]}| <= {limit:g} "
                           "(a plausibility limit, README 'Scenario YAML')")
    return value


def _range_policy(where: str, data: Any, default: RangePolicy | None) -> RangePolicy:
    if data is None:
        if default is None:
            raise NetworkError(f"{where}: missing")
        return default
    data = _check_keys(where, data, RANGE_POLICY_KEYS)
    base = default or RangePolicy()
    limits = {"v_max": MAX_SPEED_MPS, "h_st": MAX_POLICY_GAP_M, "h_go": MAX_POLICY_GAP_M}
    kwargs = {k: (_number(f"{where}.{k}", data[k], limit=limits[k]) if k != "shape" else data[k])
              for k in RANGE_POLICY_KEYS if k in data}
    try:
        rp = RangePolicy(**{**base.__dict__, **kwargs})
    except RangePolicyError as exc:
        raise NetworkError(f"{where}: {exc}") from None
    steepest = rp.slope(0.5 * (rp.h_st + rp.h_go))     # both shapes (2.10), (2.11) are steepest mid-way
    if steepest > MAX_POLICY_SLOPE:
        raise NetworkError(f"{where}: V'(h) up to {steepest:.3g} 1/s (v_max {rp.v_max:g} over h_go - h_st = "
                           f"{rp.h_go - rp.h_st:g} m) is implausible: <= {MAX_POLICY_SLOPE:g} 1/s (a plausibility "
                           "limit, README 'Scenario YAML')")
    return rp


def _profile(where: str, data: Any, base_dir: Path) -> Profile:
    if not isinstance(data, Mapping) or "kind" not in data:
        raise NetworkError(f"{where}: expected a mapping with 'kind' in {PROFILE_KINDS}, got {data!r}")
    kind = data["kind"]
    allowed = {"constant": {"kind", "speed"},
               "sinusoid": {"kind", "mean", "amplitude", "omega", "start", "phase"},
               "steps": {"kind", "times", "speeds"},
               "csv": {"kind", "path", "column", "time_column", "dt", "start"}}
    if kind not in allowed:
        raise NetworkError(f"{where}.kind: {kind!r} must be one of {', '.join(PROFILE_KINDS)}")
    data = dict(_check_keys(where, data, allowed[kind]))
    if kind == "constant":
        data["speed"] = _number(f"{where}.speed", data.get("speed"), lo=0, limit=MAX_SPEED_MPS)
    elif kind == "sinusoid":
        data["mean"] = _number(f"{where}.mean", data.get("mean"), lo=0, limit=MAX_SPEED_MPS)
        data["amplitude"] = _number(f"{where}.amplitude", data.get("amplitude", 0.0), lo=0, limit=MAX_SPEED_MPS)
        data["omega"] = _number(f"{where}.omega", data.get("omega"), lo=0, limit=MAX_OMEGA)
        data["start"] = _number(f"{where}.start", data.get("start", 0.0), lo=0, limit=MAX_DURATION_S)
        data["phase"] = _number(f"{where}.phase", data.get("phase", 0.0))
        low, high = data["mean"] - data["amplitude"], data["mean"] + data["amplitude"]
        if high > MAX_SPEED_MPS:
            raise NetworkError(f"{where}: mean + amplitude = {high:g} m/s is implausible: <= {MAX_SPEED_MPS:g} "
                               "(a plausibility limit, README 'Scenario YAML')")
        if low < 0:
            raise NetworkError(f"{where}: mean - amplitude = {low:g} m/s: the head would reverse (must be >= 0)")
    elif kind == "steps":
        times, speeds = data.get("times"), data.get("speeds")
        if not isinstance(times, list) or not isinstance(speeds, list) or len(times) != len(speeds) or not times:
            raise NetworkError(f"{where}: 'times' and 'speeds' must be non-empty lists of equal length")
        data["times"] = [_number(f"{where}.times[{k}]", t, lo=0, limit=MAX_DURATION_S) for k, t in enumerate(times)]
        data["speeds"] = [_number(f"{where}.speeds[{k}]", s, lo=0, limit=MAX_SPEED_MPS)
                          for k, s in enumerate(speeds)]
        if any(b <= a for a, b in zip(data["times"], data["times"][1:])):
            raise NetworkError(f"{where}.times: {times} must increase strictly")
    else:
        data["path"] = _existing_file(where, data.get("path"), base_dir)
        if not isinstance(data.get("column"), str):
            raise NetworkError(f"{where}.column: {data.get('column')!r} must name a CSV column")
        data["dt"] = _number(f"{where}.dt", data.get("dt", 0.1), lo=0, lo_open=True, limit=MAX_DURATION_S)
        data["start"] = _number(f"{where}.start", data.get("start", 0.0), lo=0, limit=MAX_DURATION_S)
        _check_csv_speeds(where, data)
    return Profile(kind=kind, params=data)


def _check_csv_speeds(where: str, params: Mapping[str, Any]) -> None:
    """Read a CSV profile now, so that a bad or implausible value (> MAX_SPEED_MPS) is refused before the run."""
    from .models.profiles import read_csv_speed      # it imports this module
    try:
        read_csv_speed(params["path"], params["column"], params.get("time_column"), params["dt"], params["start"])
    except NetworkError as exc:
        raise NetworkError(f"{where}: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise NetworkError(f"{where}.path: {params['path']}: cannot read as a text CSV ({exc})") from None


def _existing_file(where: str, path: Any, base_dir: Path) -> str:
    """``where.path``: a file path (relative to the scenario's folder) that exists, resolved."""
    if not isinstance(path, str):
        raise NetworkError(f"{where}.path: {path!r} is not a file path")
    resolved = (base_dir / path).resolve() if not Path(path).is_absolute() else Path(path)
    if not resolved.is_file():
        raise NetworkError(f"{where}.path: {path!r} does not exist (resolved to {resolved})")
    return str(resolved)


def _replay_source(where: str, data: Any, base_dir: Path) -> ReplaySource:
    data = _check_keys(where, data, REPLAY_SOURCE_KEYS)
    resolved = _existing_file(where, data.get("path"), base_dir)
    veh = data.get("vehicle")
    if isinstance(veh, bool) or not isinstance(veh, int) or veh < 1:
        raise NetworkError(f"{where}.vehicle: {veh!r} must be a 1-based vehicle number of the recording")
    return ReplaySource(resolved, veh, _number(f"{where}.start", data.get("start", 0.0), lo=0,
                                               limit=MAX_DURATION_S))


def _replay_vehicle(index: int, where: str, data: Mapping[str, Any], default_rp: RangePolicy,
                    base_dir: Path) -> Vehicle:
    """A vehicle whose motion is replayed from a recording: it follows no law and ignores everything behind it."""
    for key in ("links", "profile", "initial_gap", "initial_speed", "sensing_range", "cut_in", "maneuvers"):
        if key in data:
            raise NetworkError(f"{where}.{key}: a replay vehicle's motion comes from its recording, "
                               f"it takes no {key}")
    if "source" not in data:
        raise NetworkError(f"{where}.source: missing (a replay vehicle needs {{path: CSV, vehicle: N}})")
    length = _number(f"{where}.length", data.get("length", 4.8), lo=0, lo_open=True, limit=MAX_LENGTH_M)
    broadcasts = data.get("broadcasts", False)
    if not isinstance(broadcasts, bool):
        raise NetworkError(f"{where}.broadcasts: {broadcasts!r} must be true or false")
    rp = _range_policy(f"{where}.range_policy", data.get("range_policy"), default_rp)
    return Vehicle(index=index, kind="replay", length=length, broadcasts=broadcasts, range_policy=rp,
                   replay=_replay_source(f"{where}.source", data["source"], base_dir))


def _vehicle(index: int, data: Any, default_rp: RangePolicy, base_dir: Path) -> Vehicle:
    where = f"vehicles[{index}]"
    data = _check_keys(where, data, VEHICLE_KEYS)
    kind = data.get("kind", "head" if index == 0 else "human")
    if kind not in VEHICLE_KINDS:
        raise NetworkError(f"{where}.kind: {kind!r} must be one of {', '.join(VEHICLE_KINDS)}")
    if kind == "replay":
        return _replay_vehicle(index, where, data, default_rp, base_dir)
    if "source" in data:
        raise NetworkError(f"{where}.source: only a replay vehicle has a recorded source")
    if index == 0 and kind != "head" or index > 0 and kind == "head":
        raise NetworkError(f"{where}.kind: {kind!r} — vehicle 0 and only vehicle 0 is the head "
                           "(or a replay vehicle)")
    length = _number(f"{where}.length", data.get("length", 4.5), lo=0, lo_open=True, limit=MAX_LENGTH_M)
    # a CCC truck is a connected vehicle: it broadcasts unless told not to (the trucks behind it hear it)
    broadcasts = data.get("broadcasts", kind == "truck")
    if not isinstance(broadcasts, bool):
        raise NetworkError(f"{where}.broadcasts: {broadcasts!r} must be true or false")
    rp = _range_policy(f"{where}.range_policy", data.get("range_policy"), default_rp)
    links_data = data.get("links", [])
    if not isinstance(links_data, list):
        raise NetworkError(f"{where}.links: {links_data!r} must be a list")
    links = []
    for k, ld in enumerate(links_data):
        lw = f"{where}.links[{k}]"
        ld = _check_keys(lw, ld, LINK_KEYS)
        for key in ("from", "alpha", "beta", "delay"):
            if key not in ld:
                raise NetworkError(f"{lw}.{key}: missing")
        src = ld["from"]
        if isinstance(src, bool) or not isinstance(src, int):
            raise NetworkError(f"{lw}.from: {src!r} must be a vehicle index")
        if not 0 <= src < index:
            raise NetworkError(f"{lw}.from: {src} is not a vehicle ahead of vehicle {index} "
                               f"(links must point forward, to 0..{index - 1})")
        via = ld.get("via", "radar" if src == index - 1 else "v2v")
        if via not in ("radar", "v2v"):
            raise NetworkError(f"{lw}.via: {via!r} must be 'radar' or 'v2v'")
        if via == "radar" and src != index - 1:
            raise NetworkError(f"{lw}.via: 'radar' sees only the vehicle right ahead ({index - 1}), not {src}")
        if any(lk.source == src and lk.via == via for lk in links):
            raise NetworkError(f"{lw}.from: {src} appears twice")
        links.append(Link(source=src, alpha=_number(f"{lw}.alpha", ld["alpha"], limit=MAX_GAIN),
                          beta=_number(f"{lw}.beta", ld["beta"], limit=MAX_GAIN),
                          delay=_number(f"{lw}.delay", ld["delay"], lo=0, limit=MAX_DELAY_S), via=via))
    links.sort(key=lambda lk: -lk.source)
    profile = None
    if index == 0:
        if links:
            raise NetworkError(f"{where}.links: the head vehicle follows no one, got {links_data!r}")
        if "profile" not in data:
            raise NetworkError(f"{where}.profile: missing (the head vehicle needs a speed profile)")
        profile = _profile(f"{where}.profile", data["profile"], base_dir)
    else:
        if "profile" in data:
            raise NetworkError(f"{where}.profile: only the head vehicle follows a profile")
        if not any(lk.source == index - 1 and lk.via == "radar" for lk in links):
            raise NetworkError(f"{where}.links: {links_data!r} has no link from the predecessor {index - 1} "
                               "(gamma_i,i-1 = 1 always, 2.14)")
    initial_gap = data.get("initial_gap")
    if initial_gap is not None:
        initial_gap = _number(f"{where}.initial_gap", initial_gap, lo=0, lo_open=True, limit=MAX_GAP_M)
    initial_speed = data.get("initial_speed")
    if initial_speed is not None:
        initial_speed = _number(f"{where}.initial_speed", initial_speed, lo=0, limit=MAX_SPEED_MPS)
    sensing = _number(f"{where}.sensing_range", data.get("sensing_range", math.inf), lo=0, lo_open=True,
                      allow_inf=True, limit=MAX_RANGE_M)
    return Vehicle(index=index, kind=kind, length=length, broadcasts=broadcasts, range_policy=rp,
                   links=tuple(links), profile=profile, initial_gap=initial_gap,
                   initial_speed=initial_speed, sensing_range=sensing,
                   cut_in=_cut_in(where, kind, data), maneuvers=_maneuvers(where, kind, data))


def _cut_in(where: str, kind: str, vehicle: Mapping[str, Any]) -> CutIn | None:
    data = vehicle.get("cut_in")
    if data is None:
        return None
    if kind not in ("human", "ccc"):
        raise NetworkError(f"{where}.cut_in: a {kind} vehicle cannot cut in (only human and ccc vehicles)")
    for key in ("initial_gap", "initial_speed"):
        if key in vehicle:
            raise NetworkError(f"{where}.{key}: a vehicle that cuts in starts beside its gap at its cut-in "
                               f"speed; it takes no {key}")
    data = _check_keys(f"{where}.cut_in", data, CUT_IN_KEYS)
    for key in CUT_IN_KEYS:
        if key not in data:
            raise NetworkError(f"{where}.cut_in.{key}: missing")
    return CutIn(time=_number(f"{where}.cut_in.time", data["time"], lo=0, lo_open=True, limit=MAX_DURATION_S),
                 speed=_number(f"{where}.cut_in.speed", data["speed"], lo=0, limit=MAX_SPEED_MPS))


def _maneuvers(where: str, kind: str, data: Mapping[str, Any]) -> tuple[Maneuver, ...]:
    items = data.get("maneuvers", [])
    if not isinstance(items, list):
        raise NetworkError(f"{where}.maneuvers: {items!r} must be a list")
    if items and kind not in ("human", "ccc"):
        raise NetworkError(f"{where}.maneuvers: a {kind} vehicle has no driver to override (only human and ccc)")
    out = []
    for k, m in enumerate(items):
        mw = f"{where}.maneuvers[{k}]"
        m = _check_keys(mw, m, MANEUVER_KEYS)
        for key in ("start", "end", "accel"):
            if key not in m:
                raise NetworkError(f"{mw}.{key}: missing")
        start = _number(f"{mw}.start", m["start"], lo=0, limit=MAX_DURATION_S)
        end = _number(f"{mw}.end", m["end"], lo=start, lo_open=True, limit=MAX_DURATION_S)
        accel = _number(f"{mw}.accel", m["accel"], lo=MIN_ACCEL_MPS2, hi=MAX_ACCEL_MPS2)
        if out and start < out[-1].end:
            raise NetworkError(f"{mw}.start: {start} overlaps the previous maneuver (ends {out[-1].end})")
        out.append(Maneuver(start, end, accel))
    return tuple(out)


def _check_cut_ins(vehicles: tuple[Vehicle, ...]) -> None:
    """A vehicle can only cut into a gap: someone in the lane behind it (a later vehicle without a cut-in)."""
    for v in vehicles:
        if v.cut_in is not None and all(w.cut_in is not None for w in vehicles[v.index + 1:]):
            raise NetworkError(f"vehicles[{v.index}].cut_in: no vehicle behind it is in the lane from the start "
                               "(a cut-in needs a gap between two vehicles)")


def _check_replay(vehicles: tuple[Vehicle, ...]) -> None:
    """Replay vehicles form the front of the chain (from vehicle 0 on, one recording, one start time) and only a
    truck may follow them (the replayed traffic does not react to anyone behind it)."""
    replay = [v for v in vehicles if v.kind == "replay"]
    if not replay:
        return
    if vehicles[0].kind != "replay":
        raise NetworkError(f"vehicles[{replay[0].index}].kind: 'replay' — replayed vehicles must start the chain "
                           "(vehicle 0 is replayed too)")
    first = replay[0].replay
    for k, v in enumerate(replay):
        if v.index != k:
            raise NetworkError(f"vehicles[{v.index}].kind: 'replay' — replayed vehicles must be consecutive from 0")
        if (v.replay.path, v.replay.start) != (first.path, first.start):
            raise NetworkError(f"vehicles[{v.index}].source: every replayed vehicle must come from the same "
                               f"recording and start ({first.path}, start {first.start})")
        if k and v.replay.vehicle <= replay[k - 1].replay.vehicle:
            raise NetworkError(f"vehicles[{v.index}].source.vehicle: {v.replay.vehicle} must follow "
                               f"{replay[k - 1].replay.vehicle} (platoon order)")
    for v in vehicles[len(replay):]:
        if v.kind not in REPLAY_FOLLOWER_KINDS:
            raise NetworkError(f"vehicles[{v.index}].kind: {v.kind!r} — only a truck may follow replayed "
                               "vehicles (they do not react to it)")


def _security(data: Any, vehicles: tuple[Vehicle, ...]) -> Security:
    data = _check_keys("security", data, SECURITY_KEYS)
    sign = data.get("sign", False)
    if not isinstance(sign, bool):
        raise NetworkError(f"security.sign: {sign!r} must be true or false")
    attackers = []
    for k, a in enumerate(data.get("attackers", []) or []):
        where = f"security.attackers[{k}]"
        a = _check_keys(where, a, ATTACKER_KEYS)
        kind = a.get("kind")
        if kind not in ATTACKER_KINDS:
            raise NetworkError(f"{where}.kind: {kind!r} must be one of {', '.join(ATTACKER_KINDS)}")
        target = a.get("impersonate")
        if isinstance(target, bool) or not isinstance(target, int) or not 0 <= target < len(vehicles) \
                or not vehicles[target].broadcasts:
            raise NetworkError(f"{where}.impersonate: {target!r} must be the index of a broadcasting vehicle")
        attackers.append(Attacker(kind, target,
                                  _number(f"{where}.start", a.get("start", 0.0), lo=0, limit=MAX_DURATION_S),
                                  _number(f"{where}.decel", a.get("decel", 8.0), lo=0, lo_open=True,
                                          limit=MAX_DECEL_MPS2)))
    return Security(sign, tuple(attackers))


def parse_network(data: Any, *, base_dir: str | Path = ".", source: str = "<dict>") -> Network:
    """Check and convert a scenario mapping (as loaded from YAML) into a :class:`Network`.

    Raises:
        NetworkError: naming the first bad field and its value.
    """
    data = _check_keys("scenario", data, TOP_KEYS)
    base_dir = Path(base_dir)
    default_rp = _range_policy("range_policy", data.get("range_policy", {}), RangePolicy())
    vehicles_data = data.get("vehicles")
    if not isinstance(vehicles_data, list) or len(vehicles_data) < 1:
        raise NetworkError(f"vehicles: {vehicles_data!r} must be a non-empty list (index 0 = head)")
    vehicles = tuple(_vehicle(i, vd, default_rp, base_dir) for i, vd in enumerate(vehicles_data))
    _check_replay(vehicles)
    _check_cut_ins(vehicles)
    ch = _check_keys("channel", data.get("channel", {}), CHANNEL_KEYS)
    model = ch.get("model", "bernoulli")
    if model not in CHANNEL_MODELS:
        raise NetworkError(f"channel.model: {model!r} must be one of {', '.join(CHANNEL_MODELS)}")
    channel = Channel(latency=_number("channel.latency", ch.get("latency", 0.0), lo=0, limit=MAX_DELAY_S),
                      jitter=_number("channel.jitter", ch.get("jitter", 0.0), lo=0, limit=MAX_DELAY_S),
                      loss=_number("channel.loss", ch.get("loss", 0.0), lo=0, hi=1),
                      range=_number("channel.range", ch.get("range", 1000.0), lo=0, lo_open=True, limit=MAX_RANGE_M),
                      model=model, burst_length=_number("channel.burst_length", ch.get("burst_length", 1.0), lo=1,
                                                        limit=MAX_BURST_LENGTH))
    if model == "gilbert_elliott" and channel.loss >= 1.0:
        raise NetworkError("channel.loss: 1.0 with model gilbert_elliott never leaves the bad state; use < 1")
    rd = _check_keys("radar", data.get("radar", {}), RADAR_KEYS)
    radar = Radar(rate_hz=_number("radar.rate_hz", rd.get("rate_hz", 20.0), lo=0, lo_open=True,
                                  limit=MAX_RADAR_RATE_HZ),
                  max_range=_number("radar.max_range", rd.get("max_range", 250.0), lo=0, lo_open=True,
                                    limit=MAX_RANGE_M))
    seed = data.get("seed", 1)
    if isinstance(seed, bool) or not isinstance(seed, int) or not 0 <= seed <= MAX_SEED:
        raise NetworkError(f"seed: {seed!r} must be an integer in 0..{MAX_SEED}")
    h_star = data.get("h_star")
    if h_star is not None:
        h_star = _number("h_star", h_star)
        for v in vehicles:
            if not v.range_policy.h_st < h_star < v.range_policy.h_go:
                raise NetworkError(f"h_star: {h_star} must lie in (h_st, h_go) = ({v.range_policy.h_st}, "
                                   f"{v.range_policy.h_go}) of vehicle {v.index}")
    disturbances = data.get("disturbances", False)
    if not isinstance(disturbances, bool):
        raise NetworkError(f"disturbances: {disturbances!r} must be true or false")
    security = _security(data.get("security", {}), vehicles)
    planning = _check_keys("planning", data.get("planning", {}), {"mode", "gains", "predecessor_only"})
    if planning.get("mode", "configured") not in ("configured", "perception"):
        raise NetworkError(f"planning.mode: {planning['mode']!r} must be 'configured' or 'perception'")
    if planning.get("gains", "configured") not in ("configured", "designed"):
        raise NetworkError(f"planning.gains: {planning['gains']!r} must be 'configured' or 'designed'")
    po = planning.get("predecessor_only")
    if po is not None:
        po = _check_keys("planning.predecessor_only", po, {"alpha", "beta"})
        for name in ("alpha", "beta"):
            _number(f"planning.predecessor_only.{name}", po.get(name), lo=0)
    perception = _check_keys("perception", data.get("perception") or {},
                             {"method", "own_gap_is_traffic", "penetration", "penetration_prior_mean"})
    from .perception import METHODS
    if perception.get("method", METHODS[0]) not in METHODS:
        raise NetworkError(f"perception.method: {perception['method']!r} must be one of {', '.join(METHODS)}")
    if not isinstance(perception.get("own_gap_is_traffic", False), bool):
        raise NetworkError(f"perception.own_gap_is_traffic: {perception['own_gap_is_traffic']!r} "
                           "must be true or false")
    perception_penetration(perception)
    extra = {k: data[k] for k in ("name", "description", "execution", "planning", "perception") if k in data}
    return Network(vehicles=vehicles, range_policy=default_rp, channel=channel, radar=radar,
                   duration=_number("duration", data.get("duration", 300.0), lo=0, lo_open=True,
                                    limit=MAX_DURATION_S),
                   seed=seed, dt=_number("dt", data.get("dt", 0.01), lo=1e-4, hi=0.1),
                   h_star=h_star, disturbances=disturbances, security=security,
                   start_time_ns=start_time_ns(data.get("start_time", DEFAULT_START_TIME)), source=source, extra=extra)


def start_time_ns(value: Any = DEFAULT_START_TIME) -> int:
    """``start_time`` (ISO 8601 with a UTC offset, e.g. ``2025-01-01T00:00:00Z``; YAML may hand it over as a
    timestamp) in ns since the Unix epoch.

    Raises:
        NetworkError: not a date with a time zone, or outside START_TIME_RANGE (a plausibility limit).
    """
    import datetime as dt

    def parse(v: Any) -> dt.datetime:
        if isinstance(v, dt.datetime):
            return v
        if isinstance(v, str):
            try:
                return dt.datetime.fromisoformat(v.replace("Z", "+00:00"))
            except ValueError:
                pass
        raise NetworkError(f"start_time: {v!r} is not an ISO 8601 date and time (e.g. {DEFAULT_START_TIME})")

    t = parse(value)
    if t.tzinfo is None:
        # PyYAML turns a timestamp with Z or +hh:mm into a UTC time without tzinfo; a string must say its zone
        if isinstance(value, str):
            raise NetworkError(f"start_time: {value!r} has no time zone; add Z (UTC) or +hh:mm")
        t = t.replace(tzinfo=dt.timezone.utc)
    lo, hi = (parse(x) for x in START_TIME_RANGE)
    if not lo <= t < hi:
        raise NetworkError(f"start_time: {value!s} is implausible: {START_TIME_RANGE[0]} <= start_time < "
                           f"{START_TIME_RANGE[1]} (a plausibility limit, README 'Scenario YAML')")
    delta = t - dt.datetime(1970, 1, 1, tzinfo=dt.timezone.utc)
    return (delta.days * 86400 + delta.seconds) * 1_000_000_000 + delta.microseconds * 1000


def read_scenario(path: str | Path) -> Any:
    """The YAML content of a scenario file, unchecked (every reader of scenario files goes through here).

    Raises:
        NetworkError: naming the file, when it cannot be read, is not UTF-8 text (a binary file) or not YAML.
    """
    path = Path(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise NetworkError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise NetworkError(f"{path}: not a UTF-8 text file (byte 0x{raw[exc.start]:02x} at offset {exc.start}); "
                           "a scenario is YAML text") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise NetworkError(f"{path}: not valid YAML ({exc})") from None
    except RecursionError:      # the composer recurses once per nesting level
        raise NetworkError(f"{path}: not valid YAML (nested too deeply)") from None


def load_network(path: str | Path) -> Network:
    """Read and check a scenario / network YAML file.

    Raises:
        NetworkError: unreadable, binary or non-UTF-8 file, bad YAML, or a bad field (named with its value).
    """
    path = Path(path)
    data = read_scenario(path)
    try:
        return parse_network(data, base_dir=path.parent, source=str(path))
    except NetworkError as exc:
        raise NetworkError(f"{path}: {exc}") from None


def perception_penetration(perception: dict) -> tuple[float, float | None]:
    """(fixed penetration p, prior mean of a learnt p or None) from a scenario's ``perception`` block, checked
    here so that the error names the scenario keys; a prior mean not given is None, which
    :class:`~ccc_ros.perception.link_posterior.LinkPosteriorConfig` resolves (learnt unless p is fixed)."""
    pen = perception.get("penetration", 0.0)
    if isinstance(pen, bool) or not isinstance(pen, (int, float)) or not 0 <= pen < 1:
        raise NetworkError(f"perception.penetration: {pen!r} must be a number in [0, 1) (the prior share of "
                           "vehicles that broadcast; 0 = uniform prior on the silent cars)")
    pm = perception.get("penetration_prior_mean")
    if pm is None:
        return float(pen), None
    if isinstance(pm, bool) or not isinstance(pm, (int, float)) or not 0 <= pm < 1:
        raise NetworkError(f"perception.penetration_prior_mean: {pm!r} must be a number in [0, 1) (the prior mean "
                           "of the learnt share of vehicles that broadcast; 0 = not learnt)")
    if pm > 0 and pen > 0:
        raise NetworkError(f"perception.penetration: {pen!r} (fixed) and perception.penetration_prior_mean: {pm!r} "
                           "(learnt) exclude each other; set one of them")
    return float(pen), float(pm)
