"""One CCC truck's software as one ROS-free object: perception inputs and pipeline, planner, safety guard and
execution level, stepped in the order lockstep imposes.

The nodes (perception_node, planning_node, execution_node) are shells around the same parts; the in-process
harness (:mod:`ccc_studies.inprocess`) and the offline loops step one :class:`TruckStack` per truck of a scenario,
so every truck of a many-truck world runs exactly the software a single truck runs.

Inputs are duck-typed so that a world, a bag or a test can feed them: a radar sample has ``time``, ``range``,
``range_rate``, ``valid``; a BSM delivery has ``time`` and ``payload`` (``temporary_id``, ``generation_time``,
``road_position``, ``speed``, ``length``).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace

from .execution.level import Command, Desired, ExecutionLevel
from .execution.safety_guard import SafetyGuard
from .lockstep import GuardGate, RadarDelayQueue
from .launch.graph import (CONTROL_STEP_S, PERCEPTION_REPORT_DELAY_S, execution_options, perception_parameters,
                           planner_parameters, planning_mode)
from .models.range_policy import RangePolicy
from .network import Network
from .perception.observation import ObserverInputs, TickSchedule, perceive, sender_link_fields, truck_pipeline_config
from .perception.pipeline import PerceptionPipeline
from .planning.gain_schedule import gains_mode, schedule_from_parameters
from .planning.planner import L_AV_M, PERCEPTION_TIMEOUT_S, CCCPlanner, PlannerLink, perceived_assignment

CERTIFICATE_PERIOD_S = 1.0   # the certificate is sampled (published by the node) once a second


class TruckPerception:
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
        schedule = self.planner.gain_schedule
        if schedule is not None:
            for p in perceived:
                schedule.observe_model_error(p.temporary_id, p.prediction_rms, p.model_a, p.model_b)
        self.planner.hold_assignment(t, perceived_assignment(self.planner.links, perceived, self.lengths, L_AV_M),
                                     PERCEPTION_REPORT_DELAY_S)

    def take_events(self) -> None:
        self.events += self.planner.take_slot_changes()


@dataclass
class StackStep:
    """What one control step of a truck produced."""

    plan: object            # the planner's step (position, speed, acceleration, links, ...)
    command: Command
    links_down: int         # configured links not in use (fallback below the configured law)


def planner_from_parameters(prm: dict, perceive: bool, input_delay: float = CONTROL_STEP_S,
                            gain_schedule=None, **options) -> CCCPlanner:
    """The CCC planner (2.12) of :func:`planner_parameters`' output (the planning node's parameters);
    ``options`` go to :class:`CCCPlanner`."""
    links = [PlannerLink(int(s), a, b, d, int(n), ls) for s, a, b, d, n, ls in
             zip(prm["link_source"], prm["link_alpha"], prm["link_beta"], prm["link_delay_s"],
                 prm["link_length"], prm["link_length_sum_m"])]
    return CCCPlanner(links, RangePolicy(prm["v_max_mps"], prm["h_st_m"], prm["h_go_m"]), input_delay=input_delay,
                      perception_timeout=PERCEPTION_TIMEOUT_S if perceive else None, gain_schedule=gain_schedule,
                      **options)


class TruckStack:
    """The software of CCC truck ``index`` of ``network`` (default: its first truck).

    Args:
        controller: the execution level's controller (``asmc`` | ``benchmark``).
        links: ``configured`` | ``perception`` (``ccc run --links``; default the scenario's planning.mode).
        guard: whether the safety guard may limit the command.
        gains: ``configured`` | ``designed`` (``ccc run --gains``; default the scenario's planning.gains).
        asmc_gains, engine_braking: the ASMC's gain set and whether the engine brakes (``ccc run --asmc-gains``
            / ``--no-engine-braking``; default the scenario's execution section).
    """

    def __init__(self, network: Network, index: int | None = None, controller: str = "asmc",
                 links: str | None = None, guard: bool = True, gains: str | None = None,
                 asmc_gains: str | None = None, engine_braking: bool | None = None) -> None:
        self.index = index = network.truck_at(index, "to plan for").index
        self.perceives = planning_mode(network, links) == "perception"
        prm = planner_parameters(network, slots=self.perceives, truck=index)
        planning = network.extra.get("planning") or {}
        self.gains = gains_mode(planning, gains)
        schedule = schedule_from_parameters(prm, planning.get("predecessor_only")) if self.gains == "designed" \
            else None
        self.planner = planner_from_parameters(prm, self.perceives, gain_schedule=schedule)
        self.certificates: list = []       # the schedule's certificate once a second (designed gains)
        self._next_certificate = -math.inf
        self.perception = TruckPerception(network, self.planner) if self.perceives else None
        self.level = ExecutionLevel(controller, **execution_options(network, asmc_gains, engine_braking))
        # the guard sees radar one control period after its stamp, as execution_node does in lockstep
        self.radar_queue = RadarDelayQueue(CONTROL_STEP_S)
        self.guard = GuardGate(SafetyGuard(), enabled=guard)
        self._steps = 0

    def sense(self, radar: list, deliveries: list) -> None:
        """This step's radar samples and BSM deliveries, to planning and perception as they arrive."""
        for r in radar:
            self.planner.add_radar(r.time, r.range, r.range_rate, r.valid)
            if self.perception is not None:
                self.perception.inputs.add_radar(r.time, r.range, r.range_rate, r.valid)
        for r in radar:
            self.radar_queue.push(r.time, r)
        for d in deliveries:
            b = d.payload
            self.planner.add_bsm(b.temporary_id, b.generation_time, b.road_position, b.speed, received=d.time)
            if self.perception is not None:
                self.perception.inputs.add_bsm(b.temporary_id, d.time, b.generation_time, b.road_position, b.speed)
                self.perception.lengths[b.temporary_id] = b.length

    def step(self, t: float, s: float, v: float, accel: float, grade: float) -> StackStep:
        """Plan and command for the truck's own state at ``t`` (position ``s``, speed ``v``, acceleration
        ``accel``, road grade ``grade``), after :meth:`sense` of what arrived by ``t``."""
        for r in self.radar_queue.release(t):
            self.guard.observe(r.time, r.range, r.range_rate, r.valid, accel)
        self.planner.add_state(t, s, v, accel)
        if self.perception is not None:
            self.perception.tick(t, s, v)
        plan = self.planner.step(t)
        schedule = self.planner.gain_schedule
        if schedule is not None and t >= self._next_certificate - 1e-9:
            self.certificates.append(schedule.certificate(t))
            self._next_certificate = t + CERTIFICATE_PERIOD_S
        if self.perception is not None:
            self.perception.take_events()
        limit = self.guard.accel_limit(t, v)
        cmd = self.level.step(t, s, v, grade, Desired(t, plan.position, plan.speed, plan.acceleration,
                                                      plan.accel_law_actual), accel_limit=limit)
        down = sum(not st.active for st in plan.links) if self._steps > 0 else 0
        self._steps += 1
        return StackStep(plan, cmd, down)
