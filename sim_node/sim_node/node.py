"""sim_node: the world as a ROS 2 node — publishes /clock, BSMs, radar, own state and ground truth.

Lockstep mode (default): the node is the clock. It publishes the outputs of step k and advances only when the
truck's command for step k (stamped with t_k) arrives, so the run is deterministic and as fast as the graph.
Real-time mode: a wall timer advances the world every step and the plant holds the latest command for up to
``command_timeout_s`` of wall time; after that the truck's own brake controller takes over (the fallback
deceleration, jerk-limited, as a real truck's ECUs do when their command stream stops) until commands come
again. The stats file's ``command_gaps`` block counts it.
"""
from __future__ import annotations

import math
import os
import signal
import sys
import time

from ccc_msgs.msg import (ActuatorCommand, BasicSafetyMessage, PathHistoryPoint, RadarTrack, SimTruth,
                          VehicleState)
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Header

from ccc_ros.execution.level import FALLBACK_JERK
from ccc_ros.network import NetworkError, load_network
from ccc_ros.nodes.common import TopicStats, diagnostic, from_time, parse_topic_counts, run_node, same_stamp, to_time
from ccc_ros.nodes.qos import QOS_BSM, QOS_CLOCK, QOS_SENSOR
from ccc_ros.topics import TOPIC_BSM, TOPIC_COMMAND, TOPIC_DIAGNOSTICS, TOPIC_RADAR, TOPIC_STATE, TOPIC_TRUTH

from ccc_ros.security.signing import EXTENSION_DEFAULTS

from .world import BsmSample, StepOutput, World


def truck_topic(namespace: str, topic: str) -> str:
    """``topic`` (absolute, as in the single-truck contract) in a truck's namespace ('' = the root)."""
    return f"/{namespace}{topic}" if namespace else topic


def bsm_message(b: BsmSample, received: float) -> BasicSafetyMessage:
    """The BasicSafetyMessage of a sample delivered to the truck's radio at ``received`` [s]: every field of the
    sample, by name (the sample and the message share the J2735 field names)."""
    return BasicSafetyMessage(
        header=Header(stamp=to_time(received), frame_id="truck_radio"),
        generation_time=to_time(b.generation_time), temporary_id=b.temporary_id,
        msg_count=b.msg_count, sec_mark=b.sec_mark, certificate=list(b.certificate),
        signature=list(b.signature),
        latitude=b.latitude, longitude=b.longitude, elevation=b.elevation, speed=b.speed,
        heading=b.heading, accel_long=b.accel_long, yaw_rate=b.yaw_rate, length=b.length,
        width=b.width, brake_status=b.brake_status, road_position=b.road_position,
        path_history=[PathHistoryPoint(latitude_offset=p.latitude_offset, longitude_offset=p.longitude_offset,
                                       elevation_offset=p.elevation_offset, time_offset=p.time_offset,
                                       speed=p.speed, heading=p.heading) for p in b.path_history],
        **{name: getattr(b, name) for name in EXTENSION_DEFAULTS})


class SimNode(Node):
    """The simulated world; see the module docstring."""

    def __init__(self) -> None:
        super().__init__("sim_node")
        p = self.declare_parameter
        scenario = p("scenario", "").value
        seed = p("seed", -1).value
        self.mode = p("mode", "lockstep").value
        step = p("step_s", 0.02).value
        duration = p("duration_s", -1.0).value
        self.wait_subscribers = parse_topic_counts("parameter wait_subscribers", p("wait_subscribers", [""]).value)
        self.timeout = p("lockstep_timeout_s", 30.0).value
        self.resend_after = p("lockstep_resend_s", 1.0).value
        self._last_resend = 0.0
        self.command_timeout = p("command_timeout_s", 0.3).value
        self.fallback_decel = p("fallback_decel_mps2", 2.0).value
        for name, value in (("command_timeout_s", self.command_timeout), ("fallback_decel_mps2", self.fallback_decel)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"parameter {name}: {value!r} must be > 0")
        self._last_tick_wall: float | None = None
        # late_command_steps: steps the world advanced before the command for its current state had come (the
        # plant held an older one: a deadline missed somewhere in the graph)
        self._gaps = {"max_wall_gap_s": 0.0, "plant_fallback_steps": 0, "late_command_steps": 0,
                      "out_of_order_commands": 0, "episodes": []}
        self.stats = TopicStats("sim_node", p("stats_file", "").value)
        self.stats.extra_fn = self._progress_stats
        self._min_gap = math.inf     # the truck's smallest bumper-to-bumper gap so far [m] (ccc run's progress)
        if self.mode not in ("lockstep", "realtime"):
            raise ValueError(f"parameter mode: {self.mode!r} must be 'lockstep' or 'realtime'")
        self.network = load_network(scenario)
        creds, attackers = load_pki(p("pki_dir", "").value, self.network)
        self.world = World(self.network, step=step, seed=None if seed < 0 else seed, credentials=creds,
                           attacker_credentials=attackers)
        # each truck's topics in its namespace ("truck_<index>", given by the launcher; '' = the root)
        spaces = list(p("truck_namespaces", [""]).value)
        trucks = self.world.truck_indices
        if trucks and len(spaces) != len(trucks):
            raise ValueError(f"parameter truck_namespaces: {spaces!r} must name one namespace per truck "
                             f"({len(trucks)}: vehicles {trucks})")
        self.namespaces = dict(zip(trucks, spaces))
        self._last_command_wall: dict[int, float | None] = {i: None for i in trucks}
        self._last_command_stamp = {i: -math.inf for i in trucks}
        self._commanded: set[int] = set()       # lockstep: trucks whose command for the current step came
        self.duration = self.network.duration if duration <= 0 else duration
        # fault injection at exact sim times (ccc run --hold-at; see SimHold)
        self.hold = SimHold(p("hold_at_s", Parameter.Type.DOUBLE_ARRAY).value or [], p("hold_file", "").value)
        self.done = False
        self.exit_code = 0
        self.started = False
        self._wall_start = None
        self._last_progress = time.monotonic()
        self.pub_clock = self.create_publisher(Clock, "/clock", QOS_CLOCK)
        # without a truck the last vehicle's radio and radar are published at the root, as a roadside logger's
        listeners = self.namespaces or {self.world.receiver: ""}
        self.pub_bsm = {i: self.create_publisher(BasicSafetyMessage, truck_topic(ns, TOPIC_BSM), QOS_BSM)
                        for i, ns in listeners.items()}
        self.pub_radar = {i: self.create_publisher(RadarTrack, truck_topic(ns, TOPIC_RADAR), QOS_SENSOR)
                          for i, ns in listeners.items()}
        self.pub_state = {i: self.create_publisher(VehicleState, truck_topic(ns, TOPIC_STATE), QOS_SENSOR)
                          for i, ns in self.namespaces.items()}
        self.pub_truth = self.create_publisher(SimTruth, TOPIC_TRUTH, QOS_SENSOR)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, QOS_SENSOR)
        for i, ns in self.namespaces.items():
            self.create_subscription(ActuatorCommand, truck_topic(ns, TOPIC_COMMAND),
                                     lambda msg, i=i: self.on_command(msg, i), QOS_SENSOR)
        self._last_diag = -math.inf
        self._ready_since = None
        self._waiting_log = time.monotonic()
        if self.mode == "realtime":
            self.create_timer(step, self.on_realtime_tick)
        else:
            self.create_timer(0.01, self.on_lockstep_watch)
        self.get_logger().info(f"scenario {self.network.source}: {len(self.network.vehicles)} vehicles, "
                               f"{self.duration:.1f} s, {self.mode}, seed {self.world.seed}")

    # ---- stepping ------------------------------------------------------------------------------
    def _ready(self) -> bool:
        """All expected subscribers matched (and the truck's command publisher), then 0.5 s to settle."""
        missing = [f"{topic} has {self.count_subscribers(topic)}/{n} subscribers"
                   for topic, n in self.wait_subscribers.items() if self.count_subscribers(topic) < n]
        for ns in self.namespaces.values():
            if self.count_publishers(truck_topic(ns, TOPIC_COMMAND)) < 1:
                missing.append(f"{truck_topic(ns, TOPIC_COMMAND)} has no publisher")
        ok = not missing
        if missing and time.monotonic() - self._waiting_log > 5.0:
            self._waiting_log = time.monotonic()
            self.get_logger().info("waiting for the graph: " + "; ".join(missing))
        if not ok:
            self._ready_since = None
            return False
        if self._ready_since is None:
            self._ready_since = time.monotonic()
        return time.monotonic() - self._ready_since >= 0.5

    def on_lockstep_watch(self) -> None:
        """Start once the truck's nodes are matched; afterwards watch for a graph that stopped answering."""
        if self.done:
            # the run is over: a process that composes the sim with other nodes spins them on for a while
            # (composition.DRAIN_S), and the last state resent then would no longer be the one the run ended on
            return
        if not self.started:
            if self._ready():
                self.started = True
                self._wall_start = time.monotonic()
                self._publish(self.world.sense_initial())
                self._last_progress = time.monotonic()
            return
        if self.world.truck_index is None:
            self._advance()
            return
        waited = time.monotonic() - self._last_progress
        if waited > self.timeout:
            silent = [truck_topic(self.namespaces[i], TOPIC_COMMAND) for i in self.namespaces
                      if i not in self._commanded]
            self.get_logger().error(f"no {', '.join(silent)} for t = {self.world.t:.2f} s within "
                                    f"{self.timeout:.0f} s of wall time: is execution_node running?")
            self.exit_code = 3
            self.done = True
        elif waited > self.resend_after and time.monotonic() - self._last_resend > self.resend_after:
            # a restarted node missed this step's state: send it again (lockstep does not advance meanwhile)
            self._last_resend = time.monotonic()
            for i in self.namespaces:
                if i not in self._commanded:
                    self._publish_state(to_time(self.world.t), i)
            self.stats.extra["resent_states"] = self.stats.extra.get("resent_states", 0) + 1

    def on_command(self, msg: ActuatorCommand, truck: int) -> None:
        """Apply a truck's command; in lockstep, once every truck's command for the current step has come, the
        world advances."""
        self.stats.received[truck_topic(self.namespaces[truck], TOPIC_COMMAND)] += 1
        if self.mode == "lockstep":
            if not self.started or truck in self._commanded or \
                    not same_stamp(msg.header.stamp, to_time(self.world.t)):
                return
        now = time.monotonic()
        stamp = from_time(msg.header.stamp)
        if self.mode == "realtime" and stamp < self._last_command_stamp[truck]:
            # an answer to a state older than the one already applied (a node catching up after a pause):
            # history, not a command
            self._gaps["out_of_order_commands"] += 1
            return
        self._last_command_stamp[truck] = stamp
        last = self._last_command_wall[truck]
        if last is not None:
            self._gaps["max_wall_gap_s"] = max(self._gaps["max_wall_gap_s"], now - last)
        self._last_command_wall[truck] = now
        if self.world.trucks[truck].fallback_accel is not None:
            self.get_logger().warning(f"t = {self.world.t:.2f} s: commands again for vehicle {truck}, the plant's "
                                      "brake hold ends")
        self.stats.hops.mark("command_received", msg.header.stamp)
        self.world.apply_command(msg.engine_torque, msg.gear, msg.brake_force, truck=truck)
        if self.mode == "lockstep":
            self._commanded.add(truck)
            if len(self._commanded) == len(self.namespaces):
                self._commanded.clear()
                self._advance()

    def on_realtime_tick(self) -> None:
        """Real-time mode: advance one step per wall period with the latest command held."""
        if not self.started:
            if not self._ready():
                return
            self.started = True
            self._wall_start = time.monotonic()
            self._publish(self.world.sense_initial())
            self._last_command_wall = {i: time.monotonic() for i in self.namespaces}
            return
        self._plant_timeout()
        self._gaps["late_command_steps"] += sum(stamp < self.world.t - 1e-6
                                                for stamp in self._last_command_stamp.values())
        self._advance()

    def _plant_timeout(self) -> None:
        """Real time: no command for command_timeout_s → the plant brakes on its own (see the module docstring)."""
        now = time.monotonic()
        last_tick, self._last_tick_wall = self._last_tick_wall, now
        stalled = last_tick is not None and now - last_tick > self.command_timeout
        if stalled and self.namespaces:
            # the sim itself was not running (paused, starved): the world stood still as long, so the graph gets
            # a fresh window to answer instead of a brake hold for our own silence
            self.get_logger().warning(f"t = {self.world.t:.2f} s: the sim did not tick for {now - last_tick:.2f} s")
        for i, ns in self.namespaces.items():
            last = self._last_command_wall[i]
            if last is None:
                continue
            if stalled:
                last = self._last_command_wall[i] = max(last, now - self.world.step)
            silent = now - last
            if silent <= self.command_timeout:
                continue
            if self.world.trucks[i].fallback_accel is None:
                self._gaps["episodes"].append({"t": self.world.t, "truck": i, "silent_s": silent})
                self.get_logger().warning(f"t = {self.world.t:.2f} s: no {truck_topic(ns, TOPIC_COMMAND)} for "
                                          f"{silent:.2f} s: the plant's own brake hold ({self.fallback_decel} m/s^2)")
            self._gaps["plant_fallback_steps"] += 1
            self.world.hold_deceleration(self.fallback_decel, FALLBACK_JERK, truck=i)

    def _advance(self) -> None:
        if self.done:
            return
        if self.world.t >= self.duration - 1e-9:
            self._finish()
            return
        out = self.world.advance()
        self.stats.hops.mark("advanced", to_time(out.time))
        self._publish(out)
        self._last_progress = time.monotonic()

    def _progress_stats(self) -> dict:
        """What every stats flush carries beside the counts: ``progress`` is what ``ccc run`` shows while the
        run goes (read from this file by the launcher, so the step loop itself reports nothing)."""
        if not hasattr(self, "world"):
            return {}
        wall = time.monotonic() - self._wall_start if self._wall_start is not None else 0.0
        return {"sim_time_s_at_exit": self.world.t,
                "progress": {"sim_time_s": self.world.t, "duration_s": self.duration, "wall_time_s": wall,
                             "min_gap_m": self._min_gap if math.isfinite(self._min_gap) else None}}

    def _finish(self) -> None:
        wall = time.monotonic() - (self._wall_start or time.monotonic())
        ch = self.world.channel
        self.stats.extra |= {"sim_time_s": self.world.t, "wall_time_s": wall,
                             "realtime_factor": self.world.t / wall if wall > 0 else math.inf,
                             "channel": {"sent": ch.sent, "delivered": ch.delivered,
                                         "lost_random": ch.lost_random, "lost_range": ch.lost_range},
                             "collision": None if self.world.chain.collision is None else
                             vars(self.world.chain.collision),
                             "resent_states": self.stats.extra.get("resent_states", 0)}
        if self.mode == "realtime":
            gaps = dict(self._gaps)
            for last in self._last_command_wall.values():     # a silence that lasted to the end counts too
                if last is not None:
                    gaps["max_wall_gap_s"] = max(gaps["max_wall_gap_s"], time.monotonic() - last)
            gaps["n_episodes"] = len(gaps["episodes"])
            gaps["episodes"] = gaps["episodes"][:100]
            self.stats.extra["command_gaps"] = gaps
        self.get_logger().info(f"scenario done: {self.world.t:.1f} s of sim time in {wall:.1f} s of wall time")
        self.done = True

    # ---- publishing ----------------------------------------------------------------------------
    def _publish_state(self, stamp, i: int) -> None:
        w = self.world
        tr = w.trucks[i]
        c = tr.command
        self.pub_state[i].publish(VehicleState(
            header=Header(stamp=stamp, frame_id="road"), position=float(w.chain.s[i]),
            speed=float(w.chain.v[i]), acceleration=tr.accel, gear=max(0, c.gear),
            engine_speed=w.truck_engine_speed(i), engine_torque=c.engine_torque, brake_force=c.brake_force,
            grade=float(tr.grade(w.t))))
        self.stats.hops.mark("state_published", stamp)
        self.stats.published[truck_topic(self.namespaces[i], TOPIC_STATE)] += 1

    def _publish(self, out: StepOutput) -> None:
        self.hold.at(out.time)
        w = self.world
        s = w.chain.s
        for i in w.truck_indices:    # the gaps /sim/truth carries, as the summary's min_gap_m takes them
            self._min_gap = min(self._min_gap, float(s[i - 1] - w.lengths[i - 1] - s[i]))
        stamp = to_time(out.time)
        self.pub_clock.publish(Clock(clock=stamp))
        self.stats.published["/clock"] += 1
        # the state first (after the clock the recorder dates it by): the lockstep step waits on it, and the
        # radar, BSMs and truth published behind it are used by planning, perception and execution only one
        # input delay after their stamps (in the next step), so they go out while the truck's nodes compute
        for i in self.namespaces:
            self._publish_state(stamp, i)
        for i, pub in self.pub_radar.items():
            ns = self.namespaces.get(i, "")
            for r in out.sensed[i].radar:
                pub.publish(RadarTrack(header=Header(stamp=to_time(r.time), frame_id="radar"),
                                       range=r.range, range_rate=r.range_rate, valid=r.valid))
                self.stats.published[truck_topic(ns, TOPIC_RADAR)] += 1
            for d in out.sensed[i].bsm_deliveries:
                self.pub_bsm[i].publish(bsm_message(d.payload, d.time))
                self.stats.published[truck_topic(ns, TOPIC_BSM)] += 1
        chain = w.chain
        self.pub_truth.publish(SimTruth(
            header=Header(stamp=stamp, frame_id="road"), position=chain.s.tolist(), speed=chain.v.tolist(),
            acceleration=w.accel.tolist(), length=w.lengths.tolist(),
            truck_index=-1 if w.truck_index is None else w.truck_index, headwind=w.headwind(out.time),
            grade=w.grade(out.time), collision=chain.collision is not None))
        self.stats.published[TOPIC_TRUTH] += 1
        if out.time - self._last_diag >= 1.0 - 1e-9:
            self._last_diag = out.time
            ch = w.channel
            self.pub_diag.publish(diagnostic(self, stamp, 0, "running", {
                "sim_time_s": out.time, "bsm_sent": ch.sent, "bsm_delivered": ch.delivered,
                "bsm_lost_random": ch.lost_random, "bsm_lost_range": ch.lost_range,
                "collision": chain.collision is not None}))
            self.stats.published[TOPIC_DIAGNOSTICS] += 1


class SimHold:
    """The sim stops its own process at given sim times, before it publishes that step, for a fault injector.

    An injector that watched the bag for the sim time acted up to a second of wall time late, several seconds of
    sim time at lockstep speed. Held, the step of ``t >= hold`` is not out yet when the injector acts: it finds
    the process stopped and ``"<holds so far> <sim time> <pid>"`` in ``hold_file``, delivers its fault and
    continues the sim (``ccc_ros.launch.faults``). Each listed time is one hold.

    Args:
        times: the hold times [s] (sim time).
        path: the file the hold is announced in (required with ``times``).
    """

    def __init__(self, times, path: str) -> None:
        self.times = sorted(float(t) for t in times)
        for t in self.times:
            if not (math.isfinite(t) and t >= 0):
                raise ValueError(f"parameter hold_at_s: {t!r} must be a sim time >= 0 s")
        if self.times and not path:
            raise ValueError(f"parameter hold_file: {path!r} must name a file when hold_at_s is given")
        self.path = path
        self.count = 0

    def at(self, t: float) -> None:
        """Before publishing the step of sim time ``t``: stop here once for each hold time it has reached."""
        while self.times and self.times[0] <= t + 1e-9:
            self.times.pop(0)
            self.count += 1
            tmp = f"{self.path}.tmp"
            with open(tmp, "w") as fh:
                fh.write(f"{self.count} {t!r} {os.getpid()}\n")
            os.replace(tmp, self.path)
            os.kill(os.getpid(), signal.SIGSTOP)


def load_pki(pki_dir: str, network) -> tuple[dict, dict]:
    """Signing credentials of the broadcasters and attackers from the run's test PKI folder ('' = none)."""
    if not pki_dir:
        return {}, {}
    from pathlib import Path

    from ccc_ros.security.signing import read_credentials
    d = Path(pki_dir)
    creds = {v.index: read_credentials(d / f"vehicle_{v.index}.key.pem", d / f"vehicle_{v.index}.cert.der")
             for v in network.vehicles if v.broadcasts and network.security.sign}
    attackers = {n: read_credentials(d / f"attacker_{n}.key.pem", d / f"attacker_{n}.cert.der")
                 for n in range(len(network.security.attackers))}
    return creds, attackers


def main(args=None) -> int:
    """Entry point: ``sim_node --ros-args -p scenario:=FILE.yaml``."""
    try:
        return run_node(SimNode, args)
    except NetworkError as exc:
        print(f"sim_node: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
