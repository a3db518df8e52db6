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
from ..lockstep import NEW, REPEAT, DeadlineAccount, GuardGate, PlanWait, RadarDelayQueue, ResentStateFilter
from .. import topics
from .common import MatchedGate, TopicStats, diagnostic, from_time, run_node
from .qos import QOS_NEWEST, QOS_SENSOR


class ExecutionNode(Node):
    """Thin shell around :class:`ExecutionLevel`; ``node_kwargs`` go to rclpy's Node (``namespace="truck_3"``,
    ``context``): its truck's topics are relative names, resolved in the namespace."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("execution_node", **node_kwargs)
        self.topic_names = {name: self.resolve_topic_name(name) for name in
                            (topics.RADAR, topics.STATE, topics.DESIRED, topics.COMMAND, topics.DIAGNOSTICS)}
        p = self.declare_parameter
        self.level = ExecutionLevel(controller=p("controller", "asmc").value,
                                    stale_after=p("stale_after_s", 0.3).value,
                                    fallback_decel=p("fallback_decel_mps2", 2.0).value,
                                    gains=p("gains", "tuned").value,
                                    engine_braking=p("engine_braking", True).value)
        self.guard = GuardGate(SafetyGuard(min_gap_m=p("guard_min_gap_m", 3.0).value,
                                           ttc_min_s=p("guard_ttc_min_s", 3.0).value,
                                           engage_decel_mps2=p("guard_engage_decel_mps2", 3.0).value,
                                           max_decel_mps2=p("guard_max_decel_mps2", 5.5).value),
                               enabled=p("guard", True).value)
        # the guard's radar is used from input_delay_s after its stamp (lockstep: one control step)
        self.radar = RadarDelayQueue(p("input_delay_s", 0.0).value)
        self._own_accel = 0.0
        self._guard_steps = 0
        # lockstep: a state waits for its plan up to lockstep_wait_s; before the very first plan longer (a
        # starting planner holds its plans until execution and the recorder have matched it, about a second)
        self.wait = PlanWait(p("lockstep", False).value, p("lockstep_wait_s", 0.5).value,
                             p("lockstep_first_plan_wait_s", 5.0).value)
        self.resent = ResentStateFilter()
        self.stats = TopicStats("execution_node", p("stats_file", "").value)
        self.stats.extra_fn = self._timing_stats
        self.pub = self.create_publisher(ActuatorCommand, topics.COMMAND, QOS_SENSOR)
        self.matched = MatchedGate(self.pub, p("min_subscribers", 0).value)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, QOS_SENSOR)
        self.create_subscription(RadarTrack, topics.RADAR, self.on_radar, QOS_SENSOR)
        self.create_subscription(DesiredState, topics.DESIRED, self.on_desired, QOS_NEWEST)
        self.create_subscription(VehicleState, topics.STATE, self.on_state, QOS_NEWEST)
        self.step_s = p("step_s", 0.02).value
        # a wall-time gap between states this long is logged as a pause of the graph (or of this node)
        self.deadlines = DeadlineAccount(self.step_s, p("pause_log_s", 0.25).value)
        self.create_timer(0.05, self.on_watch, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.desired: DesiredState | None = None
        self._last_diag = -math.inf
        self._fallback_steps = 0
        self._was_fallback = False
        self._last_cmd: ActuatorCommand | None = None     # the newest command (a resent state gets it again)

    def on_radar(self, msg: RadarTrack) -> None:
        """The guard's own view of the vehicle ahead (used from ``input_delay_s`` after its stamp)."""
        self.stats.received[self.topic_names[topics.RADAR]] += 1
        self.radar.push(from_time(msg.header.stamp), msg)

    def on_desired(self, msg: DesiredState) -> None:
        """Keep the newest plan; answer a state that waits for exactly this plan."""
        self.stats.received[self.topic_names[topics.DESIRED]] += 1
        self.stats.hops.mark("plan_received", msg.header.stamp)
        self.desired = msg
        if self.wait.plan_arrived(from_time(msg.header.stamp)):
            self._answer()

    def on_state(self, msg: VehicleState) -> None:
        """Answer at once, or (lockstep) when the plan for this stamp is there."""
        self.stats.received[self.topic_names[topics.STATE]] += 1
        self.stats.hops.mark("state_received", msg.header.stamp)
        t = from_time(msg.header.stamp)
        kind = self.resent.classify(t)
        if kind == REPEAT and self._last_cmd is not None:
            # the sim resent a state (it waited > lockstep_resend_s): the one just answered gets the same
            # command again, an older one nothing; the controller never steps twice at one time or backwards,
            # and a state waiting for its plan is not displaced (the run stays exact)
            self.pub.publish(self._last_cmd)
            self.stats.published[self.topic_names[topics.COMMAND]] += 1
        if kind != NEW:
            return
        pause = self.deadlines.state_read(t, time.monotonic())
        if pause is not None:
            self.get_logger().warning(f"t = {t:.2f} s: no state for {pause['wall_gap_s']:.2f} s of wall time; "
                                      f"{pause['dropped_states']} states went by unanswered, answering the newest")
        if self.wait.state_arrived(t, msg):
            self._answer()

    def on_watch(self) -> None:
        """Lockstep: do not block the world forever when planning is gone; answer with the newest plan."""
        if self.wait.due(self.matched.ready()):
            self._answer()

    def _answer(self) -> None:
        # a (re)started node holds the state until the sim and the recorder both hear its commands
        taken = self.wait.take(self.matched.ready())
        if taken is None:
            return
        st, since = taken
        d = self.desired
        desired = None if d is None else Desired(from_time(d.header.stamp), d.position, d.speed, d.acceleration,
                                                 d.accel_law_actual)
        t = from_time(st.header.stamp)
        self._own_accel = st.acceleration
        for msg in self.radar.release(t):
            self.guard.observe(from_time(msg.header.stamp), msg.range, msg.range_rate, msg.valid, self._own_accel)
        decision = self.guard.decide(t, st.speed)
        limit = math.inf if decision is None else decision.accel_limit
        c0 = time.perf_counter()
        cmd = self.level.step(t, st.position, st.speed, st.grade, desired, accel_limit=limit,
                              held=Actuator(st.engine_torque, int(st.gear), st.brake_force))
        cost = time.perf_counter() - c0
        self._guard_steps += cmd.controller == "guard"
        self.resent.answer(t)
        self._last_cmd = ActuatorCommand(header=Header(stamp=st.header.stamp, frame_id="truck"),
                                         engine_torque=cmd.engine_torque, gear=cmd.gear,
                                         brake_force=cmd.brake_force, axle_torque_demand=cmd.axle_torque_demand,
                                         controller=cmd.controller, fallback=cmd.fallback)
        self.pub.publish(self._last_cmd)
        self.stats.hops.mark("command_published", st.header.stamp)
        self.stats.published[self.topic_names[topics.COMMAND]] += 1
        self.deadlines.command(t, None if desired is None else desired.time, cost, since, time.monotonic())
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
            self.stats.published[self.topic_names[topics.DIAGNOSTICS]] += 1


    def _timing_stats(self) -> dict:
        """Lockstep exactness, the realtime accounting and the loop timing for the stats file."""
        return {"lockstep_unmatched": self.wait.unmatched, "late_radar": self.radar.late,
                "duplicate_states": self.resent.duplicates, "fallback_steps": self._fallback_steps,
                **self.deadlines.stats()}


def main(args=None) -> int:
    """Entry point: ``execution_node --ros-args --params-file PARAMS.yaml``."""
    return run_node(ExecutionNode, args)


if __name__ == "__main__":
    sys.exit(main())
