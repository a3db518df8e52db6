"""execution_node: the execution level (4.6 or 4.15-4.19 + shift map) → /execution/command at the state rate.

One command per /vehicle/state, stamped with the state's time. In lockstep (``lockstep:=true``) the node
waits for the desired state of the same stamp (up to ``lockstep_wait_s`` of wall time, then it uses the
newest one it has) so runs are deterministic; otherwise it answers each state at once with the newest plan,
carried to the state's time (:mod:`ccc_ros.execution.level`). Only the newest state is read: after a pause the
states that went by meanwhile are dropped and counted, never answered. A desired state older than
``stale_after_s`` switches to the bounded fallback deceleration, reported on /diagnostics; it recovers when
planning returns. The stats file's ``deadlines`` block holds the realtime accounting (plan age at use, states
answered later than one step, dropped states, pauses).
"""
from __future__ import annotations

import math
import sys
import time

from ccc_msgs.msg import ActuatorCommand, DesiredState, RadarTrack, VehicleState
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Header

from ..execution.level import Actuator, Desired, ExecutionLevel
from ..execution.safety_guard import SafetyGuard
from .common import (QOS_NEWEST, QOS_SENSOR, TOPIC_COMMAND, TOPIC_DESIRED, TOPIC_DIAGNOSTICS, TOPIC_RADAR, TOPIC_STATE,
                     MatchedGate, TopicStats,
                     diagnostic, from_time, not_newer, run_node, same_stamp)


class ExecutionNode(Node):
    """Thin shell around :class:`ExecutionLevel`."""

    def __init__(self) -> None:
        super().__init__("execution_node")
        p = self.declare_parameter
        self.level = ExecutionLevel(controller=p("controller", "asmc").value,
                                    stale_after=p("stale_after_s", 0.3).value,
                                    fallback_decel=p("fallback_decel_mps2", 2.0).value,
                                    gains=p("gains", "tuned").value,
                                    engine_braking=p("engine_braking", True).value)
        self.guard = SafetyGuard(min_gap_m=p("guard_min_gap_m", 3.0).value, ttc_min_s=p("guard_ttc_min_s", 3.0).value,
                                 engage_decel_mps2=p("guard_engage_decel_mps2", 3.0).value,
                                 max_decel_mps2=p("guard_max_decel_mps2", 5.5).value)
        self.guard_enabled = p("guard", True).value
        self.radar: RadarTrack | None = None
        self._radar_queue: list[RadarTrack] = []
        self.input_delay = p("input_delay_s", 0.0).value
        self._own_accel = 0.0
        self._guard_steps = 0
        self.lockstep = p("lockstep", False).value
        self.wait_s = p("lockstep_wait_s", 0.5).value
        # before the very first plan, lockstep waits longer: a starting planner holds its plans until execution
        # and the recorder have matched it (about a second), then sends the held one
        self.first_wait_s = p("lockstep_first_plan_wait_s", 5.0).value
        self.stats = TopicStats("execution_node", p("stats_file", "").value)
        self.stats.extra_fn = self._timing_stats
        self._t_pub: list[float] = []       # wall (monotonic) time of every published command
        self._stamps: list[float] = []      # its stamp (state time)
        self._cost: list[float] = []        # wall time of ExecutionLevel.step [s]
        self._latency: list[float] = []     # state received -> command published [s]
        self.pub = self.create_publisher(ActuatorCommand, TOPIC_COMMAND, QOS_SENSOR)
        self.matched = MatchedGate(self.pub, p("min_subscribers", 0).value)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, QOS_SENSOR)
        self.create_subscription(RadarTrack, TOPIC_RADAR, self.on_radar, QOS_SENSOR)
        self.create_subscription(DesiredState, TOPIC_DESIRED, self.on_desired, QOS_NEWEST)
        self.create_subscription(VehicleState, TOPIC_STATE, self.on_state, QOS_NEWEST)
        self.step_s = p("step_s", 0.02).value
        # a wall-time gap between states this long is logged as a pause of the graph (or of this node)
        self.pause_log_s = p("pause_log_s", 0.25).value
        self.create_timer(0.05, self.on_watch, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.desired: DesiredState | None = None
        self.pending: VehicleState | None = None
        self._pending_since = 0.0
        self._answer_since = 0.0
        self._last_desired_wall: float | None = None     # wall time of the newest plan (None: none yet)
        self._last_diag = -math.inf
        self._fallback_steps = 0
        self._was_fallback = False
        self._held = False
        # lockstep exactness: states answered without the plan of their stamp (planning silent or slower
        # than lockstep_wait_s), and radar samples that arrived after the step that should have used them
        self._unmatched = 0
        self._late_radar = 0
        self._radar_cut = -math.inf
        self._last_cmd: ActuatorCommand | None = None     # the newest command (a resent state gets it again)
        self._duplicates = 0
        self._plan_age: list[float] = []    # state time - plan stamp at each command [s]
        self._old_plan = 0                  # commands from a plan older than one step
        self._answered_late = 0             # commands published more than one step after their state arrived
        self._dropped_states = 0            # states that went by unanswered (the reader keeps only the newest)
        self._pauses: list[dict] = []       # wall-time gaps between states longer than pause_log_s
        self._last_state_wall: float | None = None
        self._last_state_t: float | None = None

    def on_radar(self, msg: RadarTrack) -> None:
        """The guard's own view of the vehicle ahead (used from ``input_delay_s`` after its stamp)."""
        self.stats.received[TOPIC_RADAR] += 1
        if from_time(msg.header.stamp) <= self._radar_cut:
            self._late_radar += 1
        self._radar_queue.append(msg)

    def _release_radar(self, t: float) -> None:
        """Feed the guard the radar samples stamped at or before t - input_delay, in stamp order (lockstep:
        a sample of step k-1 has surely arrived by step k, so the run is deterministic)."""
        cut = t - self.input_delay + 1e-9
        self._radar_cut = max(self._radar_cut, cut)
        ready = sorted((m for m in self._radar_queue if from_time(m.header.stamp) <= cut),
                       key=lambda m: from_time(m.header.stamp))
        self._radar_queue = [m for m in self._radar_queue if from_time(m.header.stamp) > cut]
        for msg in ready:
            if msg.valid:
                self.radar = msg
                self.guard.observe_radar(from_time(msg.header.stamp), msg.range_rate, self._own_accel)
            else:
                self.radar = None

    def on_desired(self, msg: DesiredState) -> None:
        """Keep the newest plan; answer a state that waits for exactly this plan."""
        self.stats.received[TOPIC_DESIRED] += 1
        self.desired = msg
        self._last_desired_wall = time.monotonic()
        if self.pending is not None and same_stamp(self.pending.header.stamp, msg.header.stamp):
            self._answer()

    def on_state(self, msg: VehicleState) -> None:
        """Answer at once, or (lockstep) when the plan for this stamp is there."""
        self.stats.received[TOPIC_STATE] += 1
        last = self._last_cmd
        if last is not None and not_newer(msg.header.stamp, last.header.stamp):
            # the sim resent a state (it waited > lockstep_resend_s): the one just answered gets the same
            # command again, an older one nothing; the controller never steps twice at one time or backwards,
            # and a state waiting for its plan is not displaced (the run stays exact)
            self._duplicates += 1
            if same_stamp(last.header.stamp, msg.header.stamp):
                self.pub.publish(last)
                self.stats.published[TOPIC_COMMAND] += 1
            return
        self._account_state(msg)
        self.pending = msg
        self._pending_since = time.monotonic()
        d = self.desired
        # lockstep waits for the plan of this stamp while planning is alive (it sent a plan within the wait);
        # once it has been silent that long, states are answered at once (fallback) until plans come again
        silent = self._last_desired_wall is not None and time.monotonic() - self._last_desired_wall > self.wait_s
        if not self.lockstep or silent or (d is not None and same_stamp(d.header.stamp, msg.header.stamp)):
            self._answer()

    def _account_state(self, msg: VehicleState) -> None:
        """Count the states that went by between two read ones and log a wall-time pause."""
        now, t = time.monotonic(), from_time(msg.header.stamp)
        if self._last_state_t is not None:
            missed = int(round((t - self._last_state_t) / self.step_s)) - 1
            if missed > 0:
                self._dropped_states += missed
            gap = now - self._last_state_wall
            if gap > self.pause_log_s:
                self._pauses.append({"t": t, "wall_gap_s": gap, "dropped_states": max(0, missed)})
                self.get_logger().warning(f"t = {t:.2f} s: no state for {gap:.2f} s of wall time; "
                                          f"{max(0, missed)} states went by unanswered, answering the newest")
        self._last_state_t, self._last_state_wall = t, now

    def on_watch(self) -> None:
        """Lockstep: do not block the world forever when planning is gone; answer with the newest plan."""
        wait = self.first_wait_s if self.lockstep and self._last_desired_wall is None else self.wait_s
        if self.pending is not None and (time.monotonic() - self._pending_since > wait
                                         or self._held and self.matched.ready()):
            self._answer()

    def _answer(self) -> None:
        # a (re)started node holds the state until the sim and the recorder both hear its commands
        self._held = not self.matched.ready()
        if self._held:
            return
        st, self.pending = self.pending, None
        self._answer_since = self._pending_since
        if st is None:
            return
        d = self.desired
        if self.lockstep and (d is None or not same_stamp(d.header.stamp, st.header.stamp)):
            self._unmatched += 1
        desired = None if d is None else Desired(from_time(d.header.stamp), d.position, d.speed, d.acceleration,
                                                 d.accel_law_actual)
        t = from_time(st.header.stamp)
        self._own_accel = st.acceleration
        self._release_radar(t)
        limit = math.inf
        decision = None
        if self.guard_enabled and self.radar is not None and t - from_time(self.radar.header.stamp) < 0.5:
            decision = self.guard.decide(st.speed, self.radar.range, self.radar.range_rate)
            limit = decision.accel_limit
        c0 = time.perf_counter()
        cmd = self.level.step(t, st.position, st.speed, st.grade, desired, accel_limit=limit,
                              held=Actuator(st.engine_torque, int(st.gear), st.brake_force))
        self._cost.append(time.perf_counter() - c0)
        if desired is not None:
            age = t - desired.time
            self._plan_age.append(age)
            self._old_plan += age > self.step_s + 1e-6
        self._guard_steps += cmd.controller == "guard"
        self._last_cmd = ActuatorCommand(header=Header(stamp=st.header.stamp, frame_id="truck"),
                                         engine_torque=cmd.engine_torque, gear=cmd.gear,
                                         brake_force=cmd.brake_force, axle_torque_demand=cmd.axle_torque_demand,
                                         controller=cmd.controller, fallback=cmd.fallback)
        self.pub.publish(self._last_cmd)
        self.stats.published[TOPIC_COMMAND] += 1
        now = time.monotonic()
        self._t_pub.append(now)
        self._stamps.append(t)
        self._latency.append(now - self._answer_since)
        self._answered_late += now - self._answer_since > self.step_s
        self._fallback_steps += cmd.fallback
        changed = cmd.fallback != self._was_fallback
        if changed:
            self.get_logger().warning(f"t = {t:.2f} s: " + ("desired state stale: fallback deceleration"
                                                            if cmd.fallback else "planning back: recovered"))
        self._was_fallback = cmd.fallback
        if changed or t - self._last_diag >= 1.0 - 1e-9:
            self._last_diag = t
            theta = self.level.theta_hat
            self.pub_diag.publish(diagnostic(self, st.header.stamp, 1 if cmd.fallback else 0,
                                             "fallback deceleration" if cmd.fallback else "tracking", {
                                                 "controller": cmd.controller, "gear": cmd.gear,
                                                 "engine_torque_nm": cmd.engine_torque,
                                                 "brake_force_n": cmd.brake_force,
                                                 "fallback": cmd.fallback, "fallback_steps": self._fallback_steps,
                                                 "guard_steps": self._guard_steps,
                                                 "ttc_s": decision.ttc if decision else math.inf,
                                                 "theta_hat_1": theta[0], "theta_hat_2": theta[1],
                                                 "theta_hat_3": theta[2], "theta_hat_4": theta[3]}))
            self.stats.published[TOPIC_DIAGNOSTICS] += 1


    def _timing_stats(self) -> dict:
        """Loop timing for the stats file: wall period between commands, step cost, state->command latency."""
        import numpy as np

        def q(x, scale):
            x = np.asarray(x, dtype=float) * scale
            if not x.size:
                return {}
            return {"n": int(x.size), "mean": float(x.mean()), "std": float(x.std()), "p1": float(np.percentile(x, 1)),
                    "p50": float(np.percentile(x, 50)), "p99": float(np.percentile(x, 99)), "max": float(x.max())}
        wall = np.diff(self._t_pub) if len(self._t_pub) > 1 else []
        stamps = np.diff(self._stamps) if len(self._stamps) > 1 else []
        return {"lockstep_unmatched": self._unmatched, "late_radar": self._late_radar,
                "duplicate_states": self._duplicates, "fallback_steps": self._fallback_steps,
                "deadlines": {"plan_age_ms": q(self._plan_age, 1e3), "commands_from_old_plan": self._old_plan,
                              "answered_late": self._answered_late, "dropped_states": self._dropped_states,
                              "pauses": self._pauses[:100], "n_pauses": len(self._pauses)},
                "timing": {"period_wall_ms": q(wall, 1e3), "period_stamp_ms": q(stamps, 1e3),
                           "step_cost_us": q(self._cost, 1e6), "state_to_command_ms": q(self._latency, 1e3),
                           "sim_time_s": float(self._stamps[-1] - self._stamps[0]) if self._stamps else 0.0}}


def main(args=None) -> int:
    """Entry point: ``execution_node --ros-args --params-file PARAMS.yaml``."""
    return run_node(ExecutionNode, args)


if __name__ == "__main__":
    sys.exit(main())
