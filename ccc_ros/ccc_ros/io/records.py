"""Plain (ROS-free) records produced by the log importers.

Every importer in :mod:`ccc_ros.io` returns lists of these dataclasses; the bag writer turns them into ROS messages
(BasicSafetyMessage, VehicleState, radar). Units are SI unless a field says otherwise; a quantity the source does not
carry is ``nan`` (floats) or the documented default (ints), never an invented value.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

NAN = float("nan")

#: Default vehicle body size used where the source has no length/width (a mid-size passenger car; the OpenACC
#: cars are 4.0–5.1 m long, the ccc road-experiment ``hdwy`` uses 5 m). Importers take a ``length=`` argument.
DEFAULT_LENGTH_M = 4.8
DEFAULT_WIDTH_M = 1.9


class DataError(ValueError):
    """A log file could not be read; the message names the file and, where known, the line and column.

    ``line`` is 1-based (as an editor shows it), ``column`` is the column *name* when the file has one (else its
    1-based index as a string). A file without lines (a MATLAB .mat) is located by ``variable`` (e.g. ``vel{2}``)
    and 1-based ``sample`` instead. ``kind`` is the reason key of an error about one sample (``speed_range``,
    ``duplicate``... see :mod:`ccc_ros.io.validation`), under which ``skip_bad`` counts the dropped sample.
    """

    def __init__(self, message: str, path: str | None = None, line: int | None = None,
                 column: str | int | None = None, *, variable: str | None = None, sample: int | None = None,
                 kind: str = "bad_value"):
        self.kind = kind
        self.path = None if path is None else str(path)
        self.line = line
        self.column = None if column is None else str(column)
        self.variable = variable
        self.sample = sample
        self.reason = message
        where = []
        if self.path is not None:
            where.append(self.path)
        if line is not None:
            where.append(f"line {line}")
        if column is not None:
            where.append(f"column {self.column}")
        if variable is not None:
            where.append(f"variable {variable}")
        if sample is not None:
            where.append(f"sample {sample}")
        super().__init__(f"{', '.join(where)}: {message}" if where else message)


@dataclass(slots=True)
class BsmRecord:
    """One received Basic Safety Message (SAE J2735 part I core data), source-independent.

    ``t_gen`` is the generation time in UNIX seconds (float, UTC, POSIX - no leap seconds).
    ``sec_mark`` is the J2735 DSecond: milliseconds within the UTC minute (0-59999, 60000-60999 in a leap second).
    ``heading`` is degrees clockwise from true north in [0, 360) (nan if unknown); ``yaw_rate`` deg/s.
    ``road_position`` is the sender's position along the road [m] in the importer's road frame, or nan.
    The optional tail fields carry what some sources add (SPMD receiver/trip ids, lateral/vertical acceleration,
    path count, radius of curvature, confidence...); the rest of J2735 part I and II defaults to J2735's
    "unavailable" (NaN, or the enumeration's code: ``ccc_msgs/BasicSafetyMessage`` and :mod:`ccc_ros.j2735`).
    ``path_count`` is the message's ``path_history_count``, ``radius_of_curve`` its ``radius_of_curvature`` [m],
    ``confidence`` its ``path_confidence`` [%].
    """

    t_gen: float
    temporary_id: int
    msg_count: int
    sec_mark: int
    latitude: float
    longitude: float
    elevation: float
    speed: float
    heading: float
    accel_long: float
    yaw_rate: float
    length: float = DEFAULT_LENGTH_M
    width: float = DEFAULT_WIDTH_M
    brake_status: int = 0
    road_position: float = NAN
    # --- optional, source specific ---
    accel_lat: float = NAN
    accel_vert: float = NAN
    rx_device: int = -1
    file_id: int = -1
    tx_random: int = -1
    path_count: int = -1
    radius_of_curve: float = NAN
    confidence: float = NAN
    semi_major_accuracy: float = NAN
    semi_minor_accuracy: float = NAN
    semi_major_orientation: float = NAN
    transmission_state: int = 7          # J2735 TransmissionState unavailable
    steering_wheel_angle: float = NAN
    traction_control: int = 0            # J2735 TractionControlStatus unavailable (also ABS, stability control...)
    abs_status: int = 0
    stability_control: int = 0
    brake_boost: int = 0
    auxiliary_brakes: int = 0
    vehicle_class: int = 0               # J2735 BasicVehicleClass unknown
    mass: float = NAN
    height: float = NAN


@dataclass(slots=True)
class EgoRecord:
    """The observer vehicle's own state at time ``t`` [s, UNIX]: speed [m/s], accel [m/s^2], road_position [m].

    The optional GNSS fix (latitude/longitude [deg], elevation [m], heading [deg from north]) is what the ego needs to
    turn received BSM positions into along-road gaps (:class:`ccc_ros.road.AlongRoadTracker`); nan if unknown.
    """

    t: float
    speed: float
    accel: float
    road_position: float = NAN
    latitude: float = NAN
    longitude: float = NAN
    elevation: float = NAN
    heading: float = NAN


@dataclass(slots=True)
class RadarRecord:
    """Range sensor to the vehicle directly ahead: ``range`` bumper-to-bumper [m], ``range_rate`` = v_ahead - v_ego
    [m/s]; ``valid`` False when the sensor has no (believable) target - then range/range_rate may be nan."""

    t: float
    range: float
    range_rate: float
    valid: bool


@dataclass
class Case:
    """An imported observer case: the ego's own records, its radar and the BSMs it receives, plus metadata."""

    ego: list[EgoRecord]
    radar: list[RadarRecord]
    bsm: list[BsmRecord]
    meta: dict = field(default_factory=dict)

    def bsm_by_sender(self) -> dict[int, list[BsmRecord]]:
        """BSMs grouped by temporary id (time order kept)."""
        out: dict[int, list[BsmRecord]] = {}
        for r in self.bsm:
            out.setdefault(r.temporary_id, []).append(r)
        return out


def sec_mark_of(t_unix: float) -> int:
    """J2735 DSecond (ms within the UTC minute) of a POSIX time."""
    if not math.isfinite(t_unix):
        return 65535  # J2735 "unavailable"
    return int(round((t_unix % 60.0) * 1000.0)) % 60000


def choose_broadcasters(present, ego: int, broadcasters, path) -> list[int]:
    """The broadcasting vehicles of an observer case: the asked ones, or every present vehicle ahead of the ego.

    Raises:
        DataError: the ego is among them.
    """
    chosen = [k for k in present if k < ego] if broadcasters is None else [int(k) for k in broadcasters]
    if ego in chosen:
        raise DataError(f"the ego ({ego}) cannot also be a broadcaster", path)
    return chosen
