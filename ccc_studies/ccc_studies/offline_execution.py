"""Offline closed loop of chapter 4, no ROS: chain (2.8) + planning (2.12)/(2.2) + execution (4.6 / 4.15-4.19) +
truck (4.2).

The chain is :class:`ccc_ros.models.chain.ChainSimulator` with the truck as an ``external`` vehicle whose
acceleration comes from the powertrain (4.2) under the disturbances (4.20). The planning level is the truck's
own :class:`ccc_ros.planning.planner.CCCPlanner` fed the true states on the simulator's grid (radar range to the
vehicle ahead, a BSM of every broadcaster the truck links to, no channel) and stepped every dt; by default set
up as the paper's x_d (:data:`PAPER_PLANNER`: no acceleration bound, no guard cap, no re-anchoring). The
execution level is :class:`ccc_ros.execution.level.ExecutionLevel` (the benchmark (4.6) on the law evaluated
on the *real* state, or the ASMC (4.15)-(4.19) on x_d; shift map and torque split inside), stepped every
``control_period`` with its command held in between. The same objects the nodes run, so tuning here tunes them.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ccc_ros.execution.asmc import AdaptiveSlidingModeController, AsmcGains, UncertaintyBounds
from ccc_ros.execution.benchmark import PAPER_ESTIMATE, BenchmarkController, ParameterEstimate
from ccc_ros.execution.level import Desired, ExecutionLevel
from ccc_ros.launch.graph import planner_parameters
from ccc_ros.models.chain import ChainSimulator
from ccc_ros.models.disturbances import ConstantSignal, disturbances as make_disturbances
from ccc_ros.models.truck import ShiftMap, TruckParams, TruckPlant
from ccc_ros.network import Network, bsm_temporary_id, parse_network
from ccc_ros.planning.planner import CCCPlanner
from ccc_ros.stack import planner_from_parameters

# The paper's x_d (2.2): the law's u_d unbounded (the limits must be finite: far beyond any truck), no cap by
# the planner's own safety guard, x_d never re-anchored onto the truck (the offline loop has no guard).
PAPER_PLANNER = {"accel_limits": (-1e3, 1e3), "accel_bound": None, "guard_cap": None, "reanchor_m": 0.0}


def fig41_network(truck_length: float = 12.0, profile: dict | None = None) -> Network:
    """The 4-vehicle network of Fig. 4.1 with the §4.2 parameters (truck 3 hears 0 and 1, radar on 2).

    The head's profile entry is a placeholder unless given: pass the speed function to :func:`run_closed_loop`.
    """
    data = {
        "range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0},
        "vehicles": [
            {"length": 4.8, "broadcasts": True, "profile": profile or {"kind": "constant", "speed": 10.0}},
            {"length": 4.5, "broadcasts": True, "links": [{"from": 0, "alpha": 0.5, "beta": 0.7, "delay": 0.8}],
             "range_policy": {"v_max": 30.0, "h_st": 3.0, "h_go": 40.0}},
            {"length": 4.0, "links": [{"from": 1, "alpha": 0.3, "beta": 0.6, "delay": 0.6}],
             "range_policy": {"v_max": 32.0, "h_st": 4.0, "h_go": 38.0}},
            {"kind": "truck", "length": truck_length,
             "links": [{"from": 2, "alpha": 0.3, "beta": 0.5, "delay": 0.5},
                       {"from": 1, "alpha": 0.0, "beta": 1.0, "delay": 0.2},
                       {"from": 0, "alpha": 0.2, "beta": 0.2, "delay": 0.2}]},
        ],
    }
    return parse_network(data)


@dataclass
class ClosedLoopResult:
    """Recorded signals (one row per step) and the headline numbers (``update_us``: the mean cost of one
    execution-level step)."""

    controller: str
    t: np.ndarray
    s: np.ndarray
    v: np.ndarray
    s_d: np.ndarray
    v_d: np.ndarray
    a_d: np.ndarray
    gap: np.ndarray
    gap_d: np.ndarray
    v_head: np.ndarray
    axle_demand: np.ndarray
    engine_torque: np.ndarray
    brake: np.ndarray
    gear: np.ndarray
    headwind: np.ndarray
    grade: np.ndarray
    theta_hat: np.ndarray
    theta_true: np.ndarray
    collision: object = None
    update_us: float = float("nan")
    extra: dict = field(default_factory=dict)

    def summary(self, transient: float = 0.0) -> dict:
        """Headline numbers after ``transient`` seconds (the names of summary.json where they exist)."""
        m = self.t >= transient
        e_gap = self.gap[m] - self.gap_d[m]
        gear = self.gear
        shifts = np.flatnonzero(np.diff(gear) != 0)
        reversals = 0
        min_reverse = math.inf
        for a, b in zip(shifts, shifts[1:]):
            if np.sign(gear[a + 1] - gear[a]) != np.sign(gear[b + 1] - gear[b]):
                dtr = self.t[b + 1] - self.t[a + 1]
                min_reverse = min(min_reverse, dtr)
                reversals += dtr < 2.0
        return {
            "controller": self.controller,
            "duration_s": float(self.t[-1]),
            "collision": self.collision is not None,
            "min_gap_m": float(np.min(self.gap)),
            "tracking_rms_gap_m": float(np.sqrt(np.mean(e_gap ** 2))),
            "tracking_max_gap_m": float(np.max(np.abs(e_gap))),
            "tracking_rms_speed_mps": float(np.sqrt(np.mean((self.v[m] - self.v_d[m]) ** 2))),
            "torque_min_nm": float(np.min(self.engine_torque)),
            "torque_max_nm": float(np.max(self.engine_torque)),
            "brake_max_n": float(np.max(self.brake)),
            "gear_shifts": int(len(shifts)),
            "shift_reversals_within_2s": int(reversals),
            "min_reversal_interval_s": float(min_reverse),
            "update_us": self.update_us,
        }


def truck_planner(network: Network, **options) -> CCCPlanner:
    """The truck's planner for ``network`` (its links as the planning node configures them), inputs used as they
    are stamped (no lockstep input delay); ``options`` go to :class:`CCCPlanner` (default :data:`PAPER_PLANNER`)."""
    return planner_from_parameters(planner_parameters(network), perceive=False, input_delay=0.0,
                                   **(PAPER_PLANNER | options))


def run_closed_loop(head_speed: Callable[[float], float], duration: float, controller: str = "asmc",
                    network: Network | None = None, dt: float = 0.01, seed: int = 1,
                    params: TruckParams = TruckParams(), estimate: ParameterEstimate = PAPER_ESTIMATE,
                    gains: AsmcGains = AsmcGains(), bounds: UncertaintyBounds = UncertaintyBounds(),
                    anti_windup: bool = True, with_disturbances: bool = True,
                    shift_map: ShiftMap | None = None, record_every: int = 1,
                    control_period: float = 0.02, actuation_delay: float = 0.0,
                    planner_options: dict | None = None) -> ClosedLoopResult:
    """Run the chapter-4 loop for ``duration`` s with ``controller`` in {"asmc", "benchmark"}.

    The execution level runs every ``control_period`` s (a multiple of dt; 0.02 s = the node's 50 Hz) and
    its command is held in between; the planner and the chain run every dt. ``actuation_delay`` [s] (a
    multiple of dt) delays every command before the plant sees it, as a measurement -> command -> plant
    round trip through the ROS graph would. ``planner_options`` override :data:`PAPER_PLANNER` (``{}`` with
    the node's defaults instead: ``dict(accel_limits=(-6.0, 1.5), accel_bound=TruckAccelBound(), ...)``).

    The headwind and grade come from (4.20) seeded with ``seed`` (both controllers see the same ones);
    with_disturbances=False gives no wind and a flat road.
    """
    if controller not in ("asmc", "benchmark"):
        raise ValueError(f"controller: {controller!r} must be 'asmc' or 'benchmark'")
    network = network or fig41_network()
    if network.truck is None:
        raise ValueError("network: the offline loop needs a vehicle of kind 'truck'")
    truck = network.truck.index
    if with_disturbances:
        wind, grade = make_disturbances(duration + 1.0, seed)
    else:
        wind, grade = ConstantSignal(0.0), ConstantSignal(0.0)
    shift = shift_map or ShiftMap(params)
    shift.reset()
    plant = TruckPlant(params)
    cmd = {"T_e": 0.0, "gear": 1, "brake": 0.0}     # what the plant applies now

    def truck_accel(t, s, v):
        return plant.acceleration(t, v[truck], cmd["T_e"], cmd["gear"], cmd["brake"], wind(t), grade(t))

    sim = ChainSimulator(network, head_speed, dt=dt, external={truck: truck_accel}, stop_on_collision=True)
    planner = truck_planner(network, **(planner_options or {}))
    heard = sorted({lk.source for lk in network.truck.links if lk.via == "v2v"})   # scenario indices
    level = ExecutionLevel(controller, params=params, shift_map=shift,
                           asmc=AdaptiveSlidingModeController(gains, bounds, estimate, anti_windup=anti_windup),
                           benchmark=BenchmarkController(estimate))
    plant.gear = cmd["gear"] = shift.initial_gear(float(sim.v[truck]))
    steps = int(round(duration / dt))
    every = max(int(round(control_period / dt)), 1)
    if abs(every * dt - control_period) > 1e-9 and control_period > dt:
        raise ValueError(f"control_period: {control_period!r} must be a multiple of dt = {dt!r}")
    n_updates = 0
    lag = int(round(actuation_delay / dt))
    if lag < 0 or abs(lag * dt - actuation_delay) > 1e-9:
        raise ValueError(f"actuation_delay: {actuation_delay!r} must be a non-negative multiple of dt = {dt!r}")
    pending: list[tuple[int, float, int, float]] = []
    n_rec = steps // record_every + 1
    rec = {k: np.empty(n_rec) for k in ("t", "s", "v", "s_d", "v_d", "a_d", "gap", "gap_d", "v_head",
                                         "axle_demand", "engine_torque", "brake", "gear", "headwind", "grade")}
    rec_theta = np.empty((n_rec, 4))
    lead_len = network.vehicles[truck - 1].length
    cost = 0.0
    j = 0
    for k in range(steps + 1):
        t = sim.t
        s, v = float(sim.s[truck]), float(sim.v[truck])
        ahead = float(sim.s[truck - 1]) - lead_len
        phi = float(grade(t))
        planner.add_state(t, s, v)
        planner.add_radar(t, ahead - s, float(sim.v[truck - 1]) - v, True)
        for src in heard:
            planner.add_bsm(bsm_temporary_id(src), t, float(sim.s[src]), float(sim.v[src]))
        plan = planner.step(t)
        if k % every == 0:
            c0 = time.perf_counter()
            command = level.step(t, s, v, phi, Desired(t, plan.position, plan.speed, plan.acceleration,
                                                       plan.accel_law_actual))
            cost += time.perf_counter() - c0
            n_updates += 1
            pending.append((k + lag, command.engine_torque, command.gear, command.brake_force))
        while pending and pending[0][0] <= k:
            _, t_e_now, gear_now, brake_now = pending.pop(0)
            cmd.update(T_e=t_e_now, gear=gear_now, brake=brake_now)
        if k % record_every == 0:
            for key, val in (("t", t), ("s", s), ("v", v), ("s_d", plan.position), ("v_d", plan.speed),
                             ("a_d", plan.acceleration), ("gap", ahead - s), ("gap_d", ahead - plan.position),
                             ("v_head", sim.v[0]), ("axle_demand", command.axle_torque_demand),
                             ("engine_torque", cmd["T_e"]), ("brake", cmd["brake"]), ("gear", command.gear),
                             ("headwind", wind(t)), ("grade", phi)):
                rec[key][j] = val
            rec_theta[j] = level.theta_hat
            j += 1
        if k == steps:
            break
        sim.step()
        if sim.collision is not None:
            break
    rec = {key: val[:j] for key, val in rec.items()}
    return ClosedLoopResult(controller=controller, theta_hat=rec_theta[:j], theta_true=params.theta(),
                            collision=sim.collision, update_us=cost / max(n_updates, 1) * 1e6, **rec)


def load_head_speed(scenario: str | Path | None = None) -> tuple[Callable[[float], float], Network, str]:
    """Head speed, network and description from a scenario YAML (default: the shipped default scenario)."""
    from ccc_ros.models.profiles import make_profile
    from ccc_ros.network import load_network
    from ccc_ros.paths import scenario as shipped_scenario
    path = Path(scenario) if scenario else shipped_scenario("default")
    net = load_network(path)
    prof = make_profile(net.vehicles[0].profile)
    return prof, net, prof.description
