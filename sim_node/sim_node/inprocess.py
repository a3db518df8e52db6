"""The whole truck loop in one process, without DDS: World → planner → safety guard + execution → World.

The same algorithm objects the nodes wrap (CCCPlanner, ExecutionLevel, SafetyGuard; in perception mode the
PerceptionPipeline on perception_node's inputs, its reports applied as planning_node applies them), called in
the order lockstep imposes, so sweeps of hundreds of scenarios run in seconds each. The graph stays the
product; tests check that this loop and a ``ccc run`` of the same scenario agree.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from ccc_ros.execution.level import Desired, ExecutionLevel
from ccc_ros.execution.safety_guard import SafetyGuard
from ccc_ros.launch.graph import (CONTROL_STEP_S, PERCEPTION_REPORT_DELAY_S, execution_options, perception_parameters,
                                  planner_parameters, planning_mode)
from ccc_ros.models.range_policy import RangePolicy
from ccc_ros.network import Network
from ccc_ros.perception.observation import (ObserverInputs, TickSchedule, perceive, sender_link_fields,
                                           truck_pipeline_config)
from ccc_ros.perception.pipeline import PerceptionPipeline
from ccc_ros.planning.planner import L_AV_M, PERCEPTION_TIMEOUT_S, CCCPlanner, PlannerLink, perceived_assignment

from .world import World


@dataclass
class LoopResult:
    """Time series of one in-process run (one row per control step)."""

    t: np.ndarray
    positions: np.ndarray          # all vehicles
    speeds: np.ndarray
    lengths: np.ndarray
    truck: int
    desired_position: np.ndarray
    desired_speed: np.ndarray
    engine_torque: np.ndarray
    gear: np.ndarray
    fallback_links: np.ndarray     # links in use below the configured number
    guard: np.ndarray
    collision: bool
    extra: dict = field(default_factory=dict)

    def metrics(self, transient_s: float = 30.0) -> dict:
        """The run summary's metrics (same definitions as ``ccc run``'s summary.json)."""
        i = self.truck
        gaps = self.positions[:, :-1] - self.lengths[None, :-1] - self.positions[:, 1:]
        late = self.t >= min(transient_s, self.t[-1] / 2)
        v_star = float(self.speeds[late, 0].mean())
        head = float(np.abs(self.speeds[late, 0] - v_star).max())
        return {"collision": bool(self.collision or gaps[:, i - 1].min() < 0),
                "min_gap_m": float(gaps[:, i - 1].min()),
                "tracking_rms_gap_m": float(np.sqrt(np.mean((self.desired_position - self.positions[:, i]) ** 2))),
                "speed_amplification": float(np.abs(self.speeds[late, i] - v_star).max() / head) if head > 1e-9
                else math.nan,
                "time_in_fallback_s": float(np.count_nonzero(self.fallback_links) * CONTROL_STEP_S),
                "guard_time_s": float(np.count_nonzero(self.guard) * CONTROL_STEP_S)}


class _Perception:
    """perception_node and planning_node's report handling in one: a tick every 0.1 s of state time on the
    inputs by stamp, its report's slot assignment held for the step PERCEPTION_REPORT_DELAY_S after it (the
    identifier fits inside the tick: only its model fields, which planning never reads, differ from the graph's)."""

    def __init__(self, network: Network, planner: CCCPlanner) -> None:
        self.pipeline = PerceptionPipeline(truck_pipeline_config(**perception_parameters(network)))
        self.inputs = ObserverInputs()
        self.planner = planner
        self.lengths: dict[int, float] = {}
        self.ticks = TickSchedule()
        self.events: list[dict] = []
        planner.empty_slots()

    def tick(self, t: float, s: float, v: float) -> None:
        self.inputs.add_state(t, s, v)
        if not self.ticks.due(t):
            return
        reports = perceive(self.pipeline, self.inputs, t, t - CONTROL_STEP_S)
        perceived = [SimpleNamespace(temporary_id=int(sid), **sender_link_fields(r))
                     for sid, r in sorted(reports.items())]
        self.planner.hold_assignment(t, perceived_assignment(self.planner.links, perceived, self.lengths, L_AV_M),
                                     PERCEPTION_REPORT_DELAY_S)

    def take_events(self) -> None:
        self.events += self.planner.take_slot_changes()


def run_in_process(network: Network, controller: str = "asmc", duration: float | None = None,
                   seed: int | None = None, guard: bool = True, links: str | None = None,
                   gains: str | None = None, engine_braking: bool | None = None) -> LoopResult:
    """Run ``network`` (which must have a truck) for ``duration`` s of sim time in lockstep order; ``links``
    as ``ccc run --links`` (default: the scenario's planning.mode); ``gains`` and ``engine_braking`` as
    ``ccc run --gains`` / ``--no-engine-braking`` (default: the scenario's execution section)."""
    world = World(network, step=CONTROL_STEP_S, seed=seed)
    perceive = planning_mode(network, links) == "perception"
    prm = planner_parameters(network, slots=perceive)
    links = [PlannerLink(int(s), a, b, d, int(n), ls) for s, a, b, d, n, ls in
             zip(prm["link_source"], prm["link_alpha"], prm["link_beta"], prm["link_delay_s"],
                 prm["link_length"], prm["link_length_sum_m"])]
    planner = CCCPlanner(links, RangePolicy(prm["v_max_mps"], prm["h_st_m"], prm["h_go_m"]),
                         input_delay=CONTROL_STEP_S, perception_timeout=PERCEPTION_TIMEOUT_S if perceive else None)
    perception = _Perception(network, planner) if perceive else None
    level = ExecutionLevel(controller, **execution_options(network, gains, engine_braking))
    sg = SafetyGuard()
    i = world.truck_index
    steps = int(round((duration or network.duration) / CONTROL_STEP_S))
    rows = {k: [] for k in ("t", "s", "v", "sd", "vd", "te", "gear", "fb", "guard")}
    out = world.sense_initial()
    radar = None
    guard_queue = []
    for k in range(steps + 1):
        t = out.time
        for r in out.radar:
            planner.add_radar(r.time, r.range, r.range_rate, r.valid)
            if perception is not None:
                perception.inputs.add_radar(r.time, r.range, r.range_rate, r.valid)
        guard_queue += out.radar
        # the guard sees radar one control period after its stamp, as execution_node does in lockstep
        for r in [r for r in guard_queue if r.time <= t - CONTROL_STEP_S + 1e-9]:
            if r.valid:
                radar = r
                sg.observe_radar(r.time, r.range_rate, world.truck_accel)
            else:
                radar = None
        guard_queue = [r for r in guard_queue if r.time > t - CONTROL_STEP_S + 1e-9]
        for d in out.bsm_deliveries:
            b = d.payload
            planner.add_bsm(b.temporary_id, b.generation_time, b.road_position, b.speed, received=d.time)
            if perception is not None:
                perception.inputs.add_bsm(b.temporary_id, d.time, b.generation_time, b.road_position, b.speed)
                perception.lengths[b.temporary_id] = b.length
        s, v = float(world.chain.s[i]), float(world.chain.v[i])
        planner.add_state(t, s, v, world.truck_accel)
        if perception is not None:
            perception.tick(t, s, v)
        plan = planner.step(t)
        if perception is not None:
            perception.take_events()
        limit = math.inf
        if guard and radar is not None and t - radar.time < 0.5:
            limit = sg.decide(v, radar.range, radar.range_rate).accel_limit
        cmd = level.step(t, s, v, float(world.grade(t)),
                         Desired(t, plan.position, plan.speed, plan.acceleration, plan.accel_law_actual),
                         accel_limit=limit)
        for key, val in (("t", t), ("s", world.chain.s.copy()), ("v", world.chain.v.copy()), ("sd", plan.position),
                         ("vd", plan.speed), ("te", cmd.engine_torque), ("gear", cmd.gear),
                         ("fb", sum(not st.active for st in plan.links) if k > 0 else 0),
                         ("guard", cmd.controller == "guard")):
            rows[key].append(val)
        if k == steps:
            break
        world.apply_command(cmd.engine_torque, cmd.gear, cmd.brake_force)
        out = world.advance()
    return LoopResult(np.array(rows["t"]), np.array(rows["s"]), np.array(rows["v"]), world.lengths.copy(), i,
                      np.array(rows["sd"]), np.array(rows["vd"]), np.array(rows["te"]), np.array(rows["gear"]),
                      np.array(rows["fb"]), np.array(rows["guard"]), world.chain.collision is not None,
                      {"channel": vars(world.channel).get("delivered"),
                       **({"perception_assignments": perception.events} if perception is not None else {})})
