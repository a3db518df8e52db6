"""Every truck's software in one process, without DDS: World → each truck's stack → World.

One :class:`ccc_ros.stack.TruckStack` per CCC truck of the scenario (the algorithm objects the nodes wrap),
stepped in the order lockstep imposes, so sweeps of hundreds of scenarios run in seconds each. The graph stays
the product; tests check that this loop and a ``ccc run`` of the same scenario agree.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ccc_ros.launch.graph import CONTROL_STEP_S
from ccc_ros.network import Network
from ccc_ros.planning.planner import RADAR
from ccc_ros.stack import TruckStack

from sim_node.world import World


@dataclass
class TruckRows:
    """One truck's time series of an in-process run (one row per control step)."""

    index: int
    desired_position: np.ndarray
    desired_speed: np.ndarray
    engine_torque: np.ndarray
    gear: np.ndarray
    fallback_links: np.ndarray     # links in use below the configured number
    guard: np.ndarray
    perception_assignments: list | None = None
    desired_acceleration: np.ndarray | None = None   # u_d, the planner's output
    v2v_links: list | None = None                    # per step the link lengths of the V2V links in use


@dataclass
class LoopResult:
    """Time series of one in-process run (one row per control step); the truck fields are the first truck's,
    ``trucks`` holds every truck's by vehicle index."""

    t: np.ndarray
    positions: np.ndarray          # all vehicles
    speeds: np.ndarray
    lengths: np.ndarray
    truck: int
    desired_position: np.ndarray
    desired_speed: np.ndarray
    engine_torque: np.ndarray
    gear: np.ndarray
    fallback_links: np.ndarray
    guard: np.ndarray
    collision: bool
    extra: dict = field(default_factory=dict)
    trucks: dict = field(default_factory=dict)

    def metrics(self, transient_s: float = 30.0, truck: int | None = None) -> dict:
        """The run summary's metrics for ``truck`` (default the first; same definitions as ``ccc run``'s
        summary.json)."""
        rows = self.trucks[self.truck if truck is None else truck]
        i = rows.index
        gaps = self.positions[:, :-1] - self.lengths[None, :-1] - self.positions[:, 1:]
        late = self.t >= min(transient_s, self.t[-1] / 2)
        v_star = float(self.speeds[late, 0].mean())
        head = float(np.abs(self.speeds[late, 0] - v_star).max())
        return {"collision": bool(self.collision or gaps[:, i - 1].min() < 0),
                "min_gap_m": float(gaps[:, i - 1].min()),
                "tracking_rms_gap_m": float(np.sqrt(np.mean((rows.desired_position - self.positions[:, i]) ** 2))),
                "speed_amplification": float(np.abs(self.speeds[late, i] - v_star).max() / head) if head > 1e-9
                else math.nan,
                "time_in_fallback_s": float(np.count_nonzero(rows.fallback_links) * CONTROL_STEP_S),
                "guard_time_s": float(np.count_nonzero(rows.guard) * CONTROL_STEP_S)}


def run_in_process(network: Network, controller: str = "asmc", duration: float | None = None,
                   seed: int | None = None, guard: bool = True, links: str | None = None,
                   gains: str | None = None, asmc_gains: str | None = None,
                   engine_braking: bool | None = None) -> LoopResult:
    """Run ``network`` for ``duration`` s of sim time in lockstep order, one stack per truck; ``links`` as
    ``ccc run --links`` (default: the scenario's planning.mode). A chain without a truck is the world alone
    (``truck`` -1, no truck rows). ``gains`` as ``ccc run --gains`` (default: the scenario's planning.gains);
    with designed gains ``extra`` holds the first truck's ``certificate`` summary, ``certificates`` (one a
    second), ``certificate_transitions`` (time, from, to) and ``gain_schedule`` (designs, switches, design
    times). ``asmc_gains`` and ``engine_braking`` as ``ccc run --asmc-gains`` / ``--no-engine-braking`` (default: the scenario's execution section)."""
    world = World(network, step=CONTROL_STEP_S, seed=seed)
    stacks = {i: TruckStack(network, i, controller, links, guard, gains, asmc_gains, engine_braking)
              for i in world.truck_indices}
    steps = int(round((duration or network.duration) / CONTROL_STEP_S))
    t_rows, s_rows, v_rows = [], [], []
    rows = {i: {k: [] for k in ("sd", "vd", "te", "gear", "fb", "guard", "ud", "v2v")} for i in stacks}
    # per truck: its stack, its plant and the append of each of its rows (bound once, used every step)
    loop = [(i, stack, world.trucks[i], tuple(rows[i][key].append for key in
                                               ("sd", "vd", "te", "gear", "fb", "guard", "ud", "v2v")))
            for i, stack in stacks.items()]
    chain = world.chain
    out = world.sense_initial()
    for k in range(steps + 1):
        t = out.time
        t_rows.append(t)
        s_now, v_now = chain.s, chain.v
        s_rows.append(s_now.copy())
        v_rows.append(v_now.copy())
        commands = []
        for i, stack, tr, (sd, vd, te, gear, fb, guarded, ud, v2v) in loop:
            sensed = out.sensed[i]
            stack.sense(sensed.radar, sensed.bsm_deliveries)
            got = stack.step(t, float(s_now[i]), float(v_now[i]), tr.accel, float(tr.grade(t)))
            plan, cmd = got.plan, got.command
            sd(plan.position)
            vd(plan.speed)
            te(cmd.engine_torque)
            gear(cmd.gear)
            fb(got.links_down)
            guarded(cmd.controller == "guard")
            ud(plan.acceleration)
            v2v(frozenset([st.link.link_length for st in plan.links if st.active and st.link.source != RADAR]))
            commands.append((i, cmd))
        if k == steps:
            break
        for i, cmd in commands:
            world.apply_command(cmd.engine_torque, cmd.gear, cmd.brake_force, truck=i)
        out = world.advance()
    trucks = {i: TruckRows(i, np.array(r["sd"]), np.array(r["vd"]), np.array(r["te"]), np.array(r["gear"]),
                           np.array(r["fb"]), np.array(r["guard"]),
                           stacks[i].perception.events if stacks[i].perception is not None else None,
                           np.array(r["ud"]), r["v2v"])
              for i, r in rows.items()}
    first = trucks.get(world.truck_index) or TruckRows(-1, *(np.zeros(0) for _ in range(6)))
    designed = {}
    lead = stacks.get(world.truck_index)
    if lead is not None and lead.planner.gain_schedule is not None:
        from ccc_ros.planning.gain_schedule import certificate_summary
        from ccc_ros.stack import CERTIFICATE_PERIOD_S
        sch = lead.planner.gain_schedule
        designed = {"certificate": certificate_summary(lead.certificates, CERTIFICATE_PERIOD_S),
                    "certificates": [c.as_dict() for c in lead.certificates],
                    "certificate_transitions": [{k: v for k, v in tr.items() if k != "certificate"}
                                                for tr in lead.certificate_log.transitions],
                    "gain_schedule": {"designs": sch.designs, "switches": sch.switches, "events": sch.events,
                                      "design_times_s": sch.design_times}}
    return LoopResult(np.array(t_rows), np.array(s_rows), np.array(v_rows), world.lengths.copy(), first.index,
                      first.desired_position, first.desired_speed, first.engine_torque, first.gear,
                      first.fallback_links, first.guard, world.chain.collision is not None,
                      {"channel": vars(world.channel).get("delivered"),
                       **({"perception_assignments": first.perception_assignments}
                          if first.perception_assignments is not None else {}), **designed},
                      trucks)
