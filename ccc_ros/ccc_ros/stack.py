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
from typing import TYPE_CHECKING

from .execution.level import Command, Desired, ExecutionLevel
from .execution.safety_guard import SafetyGuard
from .lockstep import GuardGate, RadarDelayQueue
from .launch.graph import (CONTROL_STEP_S, PERCEPTION_REPORT_DELAY_S, execution_options, gain_parameters,
                           perception_parameters, planner_parameters, planning_mode)
from .models.range_policy import RangePolicy
from .network import Network
from .perception.observation import ObserverInputs, TickSchedule, perceive, sender_link_fields, truck_pipeline_config
from .perception.pipeline import PerceptionPipeline
from .planning.planner import L_AV_M, PERCEPTION_TIMEOUT_S, CCCPlanner, PlannerLink, perceived_assignment

if TYPE_CHECKING:
    from .planning.gain_schedule import Certificate

CERTIFICATE_PERIOD_S = 1.0   # the certificate is sampled (published by the node) once a second


class CertificateLog:
    """The runtime certificate of a planner's gain schedule: sampled every CERTIFICATE_PERIOD_S of state time
    from the first step (``samples``: what ``certificate_summary`` weighs, one period each; what planning_node
    publishes on planning/certificate), and every change of its state between two steps (``transitions``:
    certified / unverified / uncertified, as planning_node reports them on /diagnostics)."""

    def __init__(self, period: float = CERTIFICATE_PERIOD_S) -> None:
        self.period = period
        self.samples: list[Certificate] = []
        self.transitions: list[dict] = []
        self._next = -math.inf
        self._state: str | None = None

    def step(self, schedule, t: float) -> tuple[Certificate | None, dict | None]:
        """After the planner's step at ``t``: (the periodic sample if one is due, the transition if the state
        changed since the previous step)."""
        cert = schedule.certificate(t)
        change = None
        if self._state is not None and cert.state != self._state:
            change = {"time": t, "from": self._state, "to": cert.state, "certificate": cert}
            self.transitions.append(change)
        self._state = cert.state
        sample = None
        if t >= self._next - 1e-9:
            sample = cert
            self.samples.append(cert)
            self._next = t + self.period
        return sample, change


def observe_model_errors(planner: CCCPlanner, senders) -> None:
    """Give the gain schedule (designed gains) the identifier's model (5.27) of every sender of a perception
    report and its prediction RMS (``temporary_id``, ``model_a``, ``model_b``, ``prediction_rms``; negative:
    not identified yet): what validates the model the certificate assumes."""
    schedule = planner.gain_schedule
    if schedule is None:
        return
    for p in senders:
        schedule.observe_model_error(int(p.temporary_id), float(p.prediction_rms), tuple(p.model_a),
                                     tuple(p.model_b))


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
        observe_model_errors(self.planner, perceived)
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
                            perception_timeout: float | None = PERCEPTION_TIMEOUT_S, designer=None,
                            **options) -> CCCPlanner:
    """The CCC planner (2.12) of the planning node's parameters (:func:`planner_parameters`' output, with
    :func:`gain_parameters`' ``gains`` = designed: the gain schedule of :func:`schedule_from_parameters`,
    ``predecessor_only_alpha`` / ``_beta`` its radar gains without V2V, negative: the configured ones); ``perception_timeout`` applies when ``perceive``;
    ``designer``: where the gain schedule runs its designs (:class:`GainSchedule`; None: inside the step);
    ``options`` go to :class:`CCCPlanner`."""
    links = [PlannerLink(int(s), a, b, d, int(n), ls) for s, a, b, d, n, ls in
             zip(prm["link_source"], prm["link_alpha"], prm["link_beta"], prm["link_delay_s"],
                 prm["link_length"], prm["link_length_sum_m"])]
    gains = prm.get("gains", "configured")
    if gains not in ("configured", "designed"):
        raise ValueError(f"parameter gains: {gains!r} must be 'configured' or 'designed'")
    schedule = None
    if gains == "designed":
        # the design's search (scipy.optimize) loads here: planners on configured gains start without it
        from .planning.gain_schedule import schedule_from_parameters
        po = {k: float(prm.get(f"predecessor_only_{k}", -1.0)) for k in ("alpha", "beta")}
        if (po["alpha"] < 0) != (po["beta"] < 0) or not all(math.isfinite(v) for v in po.values()):
            raise ValueError(f"parameters predecessor_only_alpha, _beta: {po['alpha']!r}, {po['beta']!r} must "
                             "both be >= 0 (or both negative: the radar link's configured gains)")
        schedule = schedule_from_parameters(prm, po if po["alpha"] >= 0 else None, designer=designer)
    return CCCPlanner(links, RangePolicy(prm["v_max_mps"], prm["h_st_m"], prm["h_go_m"]), input_delay=input_delay,
                      perception_timeout=perception_timeout if perceive else None, gain_schedule=schedule,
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
        prm = planner_parameters(network, slots=self.perceives, truck=index) | gain_parameters(network, gains)
        self.gains = prm["gains"]
        self.planner = planner_from_parameters(prm, self.perceives)
        # designed gains: the schedule's certificate once a second and its transitions
        self.certificate_log = CertificateLog() if self.planner.gain_schedule is not None else None
        self.perception = TruckPerception(network, self.planner) if self.perceives else None
        self.level = ExecutionLevel(controller, **execution_options(network, asmc_gains, engine_braking))
        # the guard sees radar one control period after its stamp, as execution_node does in lockstep
        self.radar_queue = RadarDelayQueue(CONTROL_STEP_S)
        self.guard = GuardGate(SafetyGuard(), enabled=guard)
        self._steps = 0

    @property
    def certificates(self) -> list[Certificate]:
        """The certificate once a second (designed gains; [] with configured gains)."""
        return self.certificate_log.samples if self.certificate_log is not None else []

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
        if self.certificate_log is not None:
            self.certificate_log.step(self.planner.gain_schedule, t)
        if self.perception is not None:
            self.perception.take_events()
        limit = self.guard.accel_limit(t, v)
        cmd = self.level.step(t, s, v, grade, Desired(t, plan.position, plan.speed, plan.acceleration,
                                                      plan.accel_law_actual), accel_limit=limit)
        down = len([st for st in plan.links if not st.active]) if self._steps > 0 else 0
        self._steps += 1
        return StackStep(plan, cmd, down)
