"""Offline closed loop of chapter 4, no ROS: chain (2.8) + planning (2.12) + execution (4.6 / 4.15-4.19) + truck (4.2).

The chain is :class:`ccc_ros.models.chain.ChainSimulator` with the truck as an ``external`` vehicle whose
acceleration comes from the powertrain (4.2) under the disturbances (4.20). The planning level integrates
the desired state x_d (2.2) with the law (2.12) evaluated on the *desired* state (its own delayed desired
position and speed, the other vehicles' delayed real states), by Heun's method on the simulator's grid.
The execution level runs once per step (zero-order hold): the benchmark (4.6) with u from (2.12) on the
*real* state (§4.1), or the ASMC (4.15)-(4.19) on x_d. Gear from :class:`ShiftMap`, torque split by
:func:`allocate_axle_torque`. This is the tuning ground for the ROS execution node.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from ccc_ros.models.ccc_law import link_terms
from ccc_ros.models.chain import ChainSimulator
from ccc_ros.models.disturbances import ConstantSignal, disturbances as make_disturbances
from ccc_ros.models.truck import (ShiftMap, TruckParams, TruckPlant, allocate_axle_torque, axle_torque_range,
                            demand_ratio)
from ccc_ros.network import Network, parse_network
from ccc_ros.execution.asmc import AdaptiveSlidingModeController, AsmcGains, UncertaintyBounds
from ccc_ros.execution.benchmark import PAPER_ESTIMATE, BenchmarkController, ParameterEstimate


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


class _History:
    """Ring buffer of one vehicle's (s, v) on the simulator's grid, read at t_k - xi by interpolation."""

    def __init__(self, s0: float, v0: float, dt: float, max_delay: float) -> None:
        self.dt = dt
        self.size = int(math.ceil(max_delay / dt)) + 3
        back = np.arange(self.size) * dt
        steps = -np.arange(self.size)
        self.S = np.empty(self.size)
        self.V = np.empty(self.size)
        self.S[steps % self.size] = s0 - back * v0
        self.V[steps % self.size] = v0

    def put(self, k: int, s: float, v: float) -> None:
        self.S[k % self.size], self.V[k % self.size] = s, v

    def at(self, k: int, delays: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pos = k - delays / self.dt
        lo = np.floor(pos + 1e-9)
        frac = np.clip(pos - lo, 0.0, 1.0)
        lo = lo.astype(int)
        a, b = lo % self.size, (lo + 1) % self.size
        return (1 - frac) * self.S[a] + frac * self.S[b], (1 - frac) * self.V[a] + frac * self.V[b]


class TruckLaw:
    """The planning law (2.12) of the truck's links, evaluated on given delayed own states."""

    def __init__(self, network: Network, index: int) -> None:
        veh = network.vehicles[index]
        lengths = np.array([x.length for x in network.vehicles])
        cum = np.concatenate([[0.0], np.cumsum(lengths)])
        rp = veh.range_policy
        self.index = index
        self.source = np.array([lk.source for lk in veh.links], dtype=int)
        self.alpha = np.array([lk.alpha for lk in veh.links])
        self.beta = np.array([lk.beta for lk in veh.links])
        self.delay = np.array([lk.delay for lk in veh.links])
        self.n = (index - self.source).astype(float)
        self.lsum = cum[index] - cum[self.source]
        self.rp = (rp.v_max, rp.h_st, rp.h_go, rp.shape == "linear")
        self.sensing = veh.sensing_range
        self.rows = np.arange(len(self.source))

    def u(self, sim: ChainSimulator, s_own: np.ndarray, v_own: np.ndarray) -> float:
        """u_i(t_k) of (2.12): the others at t_k - xi from the simulator, the own state as given (per link)."""
        S, V = sim.delayed(self.delay, 0)
        terms = link_terms(self.alpha, self.beta, s_own, v_own, S[self.rows, self.source], V[self.rows, self.source],
                           self.n, self.lsum, *self.rp, self.sensing)
        return float(np.sum(terms))


class DesiredStatePlanner:
    """x_d (2.2) integrated with (2.12) on the desired state, Heun on the simulator's grid (all xi >= dt)."""

    def __init__(self, sim: ChainSimulator, law: TruckLaw) -> None:
        self.sim, self.law = sim, law
        i = law.index
        self.s_d, self.v_d = float(sim.s[i]), float(sim.v[i])
        if np.any(law.delay < sim.dt):
            raise ValueError(f"planner: link delays {law.delay} must be >= dt = {sim.dt}")
        self.hist = _History(self.s_d, self.v_d, sim.dt, float(law.delay.max()))
        self.a_d = self._u()

    def _u(self) -> float:
        s_own, v_own = self.hist.at(self.sim.k, self.law.delay)
        return self.law.u(self.sim, s_own, v_own)

    def advance(self) -> None:
        """Call right after sim.step(): moves x_d from t_k to t_k+1 by Heun's method.

        u at t_k+1 reads the own desired state at t_k+1 - xi <= t_k (xi >= dt), already in the buffer, so
        the corrector needs no predictor of x_d itself.
        """
        dt = self.sim.dt
        a0 = self.a_d
        a1 = self._u()
        v_new = max(self.v_d + 0.5 * dt * (a0 + a1), 0.0)
        self.s_d += 0.5 * dt * (self.v_d + v_new)
        self.v_d = v_new
        self.hist.put(self.sim.k, self.s_d, self.v_d)
        self.a_d = a1


@dataclass
class ClosedLoopResult:
    """Recorded signals (one row per step) and the headline numbers."""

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


def run_closed_loop(head_speed: Callable[[float], float], duration: float, controller: str = "asmc",
                    network: Network | None = None, dt: float = 0.01, seed: int = 1,
                    params: TruckParams = TruckParams(), estimate: ParameterEstimate = PAPER_ESTIMATE,
                    gains: AsmcGains = AsmcGains(), bounds: UncertaintyBounds = UncertaintyBounds(),
                    anti_windup: bool = True, with_disturbances: bool = True,
                    shift_map: ShiftMap | None = None, record_every: int = 1,
                    control_period: float = 0.02, actuation_delay: float = 0.0) -> ClosedLoopResult:
    """Run the chapter-4 loop for ``duration`` s with ``controller`` in {"asmc", "benchmark"}.

    The execution level runs every ``control_period`` s (a multiple of dt; 0.02 s = the node's 50 Hz) and
    its command is held in between; the planner and the chain run every dt. ``actuation_delay`` [s] (a
    multiple of dt) delays every command before the plant sees it, as a measurement -> command -> plant
    round trip through the ROS graph would.

    The headwind and grade come from (4.20) seeded with ``seed`` (both controllers see the same ones);
    with_disturbances=False gives no wind and a flat road.
    """
    if controller not in ("asmc", "benchmark"):
        raise ValueError(f"controller: {controller!r} must be 'asmc' or 'benchmark'")
    network = network or fig41_network()
    truck = network.truck.index if network.truck is not None else len(network.vehicles) - 1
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
    law = TruckLaw(network, truck)
    planner = DesiredStatePlanner(sim, law)
    asmc = AdaptiveSlidingModeController(gains, bounds, estimate, anti_windup=anti_windup)
    bench = BenchmarkController(estimate)
    gear = shift.initial_gear(float(sim.v[truck]))
    plant.gear = gear
    cmd["gear"] = gear
    last_demand = 0.3
    shift_end = -math.inf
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
        phi = float(grade(t))
        if k % every == 0:
            new_gear = shift.select(gear, v, last_demand, t)
            if new_gear != gear:
                shift_end = t + params.shift_time
            gear = new_gear
            if controller == "asmc":
                limits = axle_torque_range(params, gear, v)
                if t < shift_end:       # clutch open: only the brakes act, so the ASMC knows it is saturated
                    limits = (-params.max_brake_force * params.wheel_radius, 0.0)
                c0 = time.perf_counter()
                axle = asmc.update(s, v, planner.s_d, planner.v_d, planner.a_d, phi, every * dt,
                                   axle_torque_limits=limits)
                cost += time.perf_counter() - c0
                n_updates += 1
                demand = asmc.last.demand
                theta = asmc.theta_hat
            else:
                s_own, v_own = sim.delayed(law.delay, 0)
                u = law.u(sim, s_own[:, truck], v_own[:, truck])
                axle = demand = bench.axle_torque(u, v, phi)
                theta = bench.theta_hat
            last_demand = demand_ratio(params, demand, gear)
            t_e, brake = allocate_axle_torque(params, axle, gear, v)
            pending.append((k + lag, t_e, gear, brake))
        while pending and pending[0][0] <= k:
            _, t_e_now, gear_now, brake_now = pending.pop(0)
            cmd.update(T_e=t_e_now, gear=gear_now, brake=brake_now)
        if k % record_every == 0:
            ahead = float(sim.s[truck - 1]) - lead_len
            for key, val in (("t", t), ("s", s), ("v", v), ("s_d", planner.s_d), ("v_d", planner.v_d),
                             ("a_d", planner.a_d), ("gap", ahead - s), ("gap_d", ahead - planner.s_d),
                             ("v_head", sim.v[0]), ("axle_demand", demand), ("engine_torque", cmd["T_e"]),
                             ("brake", cmd["brake"]), ("gear", gear), ("headwind", wind(t)), ("grade", phi)):
                rec[key][j] = val
            rec_theta[j] = theta
            j += 1
        if k == steps:
            break
        sim.step()
        if sim.collision is not None:
            break
        planner.advance()
    rec = {key: val[:j] for key, val in rec.items()}
    return ClosedLoopResult(controller=controller, theta_hat=rec_theta[:j], theta_true=params.theta(),
                            collision=sim.collision, update_us=cost / max(n_updates, 1) * 1e6 if controller == "asmc"
                            else float("nan"), **rec)


def load_head_speed(scenario: str | Path | None = None) -> tuple[Callable[[float], float], Network, str]:
    """Head speed, network and description from a scenario YAML (default: the shipped default scenario)."""
    from ccc_ros.models.profiles import make_profile
    from ccc_ros.network import load_network
    from ccc_ros.paths import scenario as shipped_scenario
    path = Path(scenario) if scenario else shipped_scenario("default")
    net = load_network(path)
    prof = make_profile(net.vehicles[0].profile)
    return prof, net, prof.description
