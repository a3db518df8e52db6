"""planning_node: the CCC law (2.12) on the BSMs and radar the truck actually receives → /planning/desired.

Links come from parameters (parallel arrays ``link_source`` (BSM temporary id, -1 = radar on the vehicle
ahead), ``link_alpha``, ``link_beta``, ``link_delay_s``, ``link_length``, ``link_length_sum_m``); the range
policy from ``v_max_mps``, ``h_st_m``, ``h_go_m``. Each /vehicle/state message triggers one step stamped
with the state's time, so the node is deterministic in lockstep and follows the clock in real time.

``gains: designed`` (``ccc run --gains designed``): the truck designs its gains for the links it has
(:mod:`ccc_ros.planning.gain_schedule`, the planner :class:`ccc_ros.stack.TruckStack` runs), and publishes their
certificate once a second on planning/certificate (GainCertificate) and on /diagnostics (status
``<node>/certificate``: OK certified, WARN unverified, ERROR uncertified), and on /diagnostics again at every
change of its state (docs/designed_gains.md).
"""
from __future__ import annotations

import math
import sys
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ccc_msgs.msg import (BasicSafetyMessage, DesiredState, GainCertificate, LinkUse, PerceptionReport, RadarTrack,
                          VehicleState)
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from std_msgs.msg import Header

from ..planning.planner import L_AV_M, PERCEPTION_TIMEOUT_S, RADAR, perceived_assignment
from ..planning.supervision import LinkSupervisor
from .input_gate import InputGate
from ..lockstep import NEW, REPEAT, PerceptionWait, PlanHold, ResentStateFilter
from ..stack import CertificateLog, observe_model_errors, planner_from_parameters
from .. import topics
from .common import MatchedGate, TopicStats, _fmt, diagnostic, drain, from_time, run_node
from .qos import QOS_BSM, QOS_NEWEST, QOS_SENSOR


class PlanningNode(Node):
    """Thin shell around :class:`CCCPlanner`; ``node_kwargs`` go to rclpy's Node (``namespace="truck_3"``,
    ``context``): its truck's topics are relative names, resolved in the namespace."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("planning_node", **node_kwargs)
        self.topic_names = {name: self.resolve_topic_name(name) for name in
                      (topics.BSM, topics.RADAR, topics.STATE, topics.LINKS, topics.DESIRED, topics.DIAGNOSTICS,
                       topics.CERTIFICATE)}
        p = self.declare_parameter
        sources = list(p("link_source", [RADAR]).value)
        n = len(sources)
        prm = {"link_source": sources,
               "link_alpha": list(p("link_alpha", [0.3] * n).value),
               "link_beta": list(p("link_beta", [0.5] * n).value),
               "link_delay_s": list(p("link_delay_s", [0.5] * n).value),
               "link_length": list(p("link_length", [1] * n).value),
               "link_length_sum_m": list(p("link_length_sum_m", [0.0] * n).value)}
        for name, arr in prm.items():
            if len(arr) != n:
                raise ValueError(f"parameter {name}: {len(arr)} values for {n} links (link_source = {sources})")
        prm |= {"v_max_mps": p("v_max_mps", 30.0).value, "h_st_m": p("h_st_m", 5.0).value,
                "h_go_m": p("h_go_m", 35.0).value,
                # launch/graph.py gain_parameters: configured gains, or the truck designs them (gain_schedule)
                "gains": p("gains", "configured").value,
                "predecessor_only_alpha": p("predecessor_only_alpha", -1.0).value,
                "predecessor_only_beta": p("predecessor_only_beta", -1.0).value}
        self.use_perception = p("use_perception", False).value
        # perception mode: a decision no report renewed for this long is dropped (0: kept until the next report)
        timeout = p("perception_timeout_s", PERCEPTION_TIMEOUT_S).value
        if not (math.isfinite(timeout) and timeout >= 0):
            raise ValueError(f"parameter perception_timeout_s: {timeout!r} must be >= 0 s")
        # designed gains in real time: designs run in a worker thread and the steps go on with the gains in use
        # (a design, 0.04 s of CPU, took 0.1-0.4 s of wall time beside other processes on 2 cores: inside the
        # step it made the plan stale); in lockstep inside the step, so the run is the in-process loop's
        self._designer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="design") \
            if p("design_in_background", False).value and prm["gains"] == "designed" else None
        # the planner TruckStack runs in process (one implementation of the law and of the gain schedule)
        self.planner = planner_from_parameters(prm, self.use_perception, input_delay=p("input_delay_s", 0.0).value,
                                               designer=self._designer,
                                               perception_timeout=timeout if timeout > 0 else None,
                                               supervisor=LinkSupervisor(p("link_timeout_s", 0.3).value,
                                                                         p("link_rejoin_s", 1.0).value),
                                               radar_lost_decel=p("radar_lost_decel_mps2", 1.5).value)
        links = list(self.planner.links)      # as configured (perception mode empties the slots below)
        self.certificates = CertificateLog() if self.planner.gain_schedule is not None else None
        if self.certificates is not None:
            from ..planning.design import preload_search   # only designed gains load the design's search
            preload_search()
        self.stats = TopicStats("planning_node", p("stats_file", "").value)
        self.gate = InputGate(p("trust_anchor", "").value)
        # designed gains: the certificate's own topic (created before the plan's, so a recorder that hears the
        # plans has discovered it too)
        self.pub_cert = self.create_publisher(GainCertificate, topics.CERTIFICATE, QOS_SENSOR) \
            if self.certificates is not None else None
        self.pub = self.create_publisher(DesiredState, topics.DESIRED, QOS_SENSOR)
        self.matched = MatchedGate(self.pub, p("min_subscribers", 0).value)
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, QOS_SENSOR)
        self.l_av = p("l_av_m", L_AV_M).value
        self._lengths: dict[int, float] = {}
        # perception mode: a report applies from the step this long after its stamp (in lockstep one perception
        # period, launch/graph.py PERCEPTION_REPORT_DELAY_S; 0 = from the first step after it arrives)
        self.perception_delay = p("perception_delay_s", 0.0).value
        # lockstep: a step waits (up to this long, wall time; 0 = never) until the reports it needs are there,
        # so the run does not depend on perception's pace; the first step up to perception_first_wait_s (the
        # node may still be starting). Both stay below execution's waits for the plan (0.5 s, 5 s).
        perception_wait = p("perception_wait_s", 0.0).value
        perception_first_wait = p("perception_first_wait_s", 4.0).value
        self.perception_period = p("perception_period_s", 0.1).value
        if not (math.isfinite(self.perception_delay) and self.perception_delay >= 0):
            raise ValueError(f"parameter perception_delay_s: {self.perception_delay!r} must be >= 0 s")
        if not (math.isfinite(self.perception_period) and self.perception_period > 0):
            raise ValueError(f"parameter perception_period_s: {self.perception_period!r} must be > 0 s")
        self.wait = PerceptionWait(perception_wait if self.use_perception else 0.0, perception_first_wait)
        self.resent = ResentStateFilter()
        self.hold = PlanHold()
        if self.use_perception:
            self.planner.late_inputs["perception"] = 0
            # the configured V2V links are slots keyed by link length, filled by the senders perception
            # marks causal with a converged link length of that value
            self.planner.empty_slots()
            self.create_subscription(PerceptionReport, topics.LINKS, self.on_perception, QOS_SENSOR)
        # BSMs are only ever taken by the planning step's drain, with their DDS message info (the transport
        # latency statistic): their subscription lives on a reader node that no executor spins (the
        # EventsExecutor would take them first and cannot hand over the info)
        self._bsm_reader = Node(f"{self.get_name()}_bsm_reader", namespace=self.get_namespace(), context=self.context)
        self._sub_bsm = self._bsm_reader.create_subscription(BasicSafetyMessage, topics.BSM, self.on_bsm, QOS_BSM)
        # data subscriptions first: when several are ready together, the executor serves them before the state
        self._sub_radar = self.create_subscription(RadarTrack, topics.RADAR, self.on_radar, QOS_SENSOR)
        self.create_subscription(VehicleState, topics.STATE, self.on_state, QOS_NEWEST)
        self._last_diag = -math.inf
        # a plan held at start-up (execution or the recorder not matched yet) goes out as soon as they are:
        # execution in lockstep waits for exactly that plan, so the run does not depend on discovery timing
        self.create_timer(0.01, self._release_held_plan, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._transport_ns: list[int] = []
        self.stats.extra_fn = self._latency_stats
        self._max_excess: dict[int, float] = {}
        self.get_logger().info("links: " + ", ".join(
            f"{'radar' if lk.source == RADAR else lk.source}(a={lk.alpha}, b={lk.beta}, xi={lk.delay}, "
            f"n={lk.link_length})" for lk in links))

    def take_pending_inputs(self) -> None:
        """Take every BSM and radar sample waiting in the readers: at each planning step, and at shutdown what
        the last state left there (run_nodes calls it)."""
        drain(self._sub_bsm, self.on_bsm)
        drain(self._sub_radar, lambda m, info: self.on_radar(m))

    def destroy_node(self) -> None:
        if self._designer is not None:
            self._designer.shutdown(wait=False, cancel_futures=True)
        self._bsm_reader.destroy_node()
        super().destroy_node()

    def on_bsm(self, msg: BasicSafetyMessage, info: dict) -> None:
        """Authenticate and validate, then keep the sender's along-road position and speed (``info``: the DDS
        message info that :func:`drain` takes with it)."""
        self.stats.received[self.topic_names[topics.BSM]] += 1
        if len(self._transport_ns) < 1_000_000:
            # DDS source → reception (both system clock): the transport latency of the BSM path
            self._transport_ns.append(info["received_timestamp"] - info["source_timestamp"])
        reason = self.gate.check(msg)
        if reason is not None:
            return
        self._lengths[msg.temporary_id] = msg.length
        self.planner.add_bsm(msg.temporary_id, from_time(msg.generation_time), msg.road_position, msg.speed,
                             received=from_time(msg.header.stamp))

    def on_perception(self, msg: PerceptionReport) -> None:
        """Fill each V2V link slot with the causal, converged sender of its link length (or empty it), from the
        step ``perception_delay_s`` after the report's stamp on (the planner holds it until then)."""
        self.stats.received[self.topic_names[topics.LINKS]] += 1
        self.stats.hops.mark("report_received", msg.header.stamp)
        observe_model_errors(self.planner, msg.senders)
        assignment = perceived_assignment(self.planner.links, msg.senders, self._lengths, self.l_av)
        self.planner.hold_assignment(from_time(msg.header.stamp), assignment, self.perception_delay)
        self.wait.report_arrived()
        if self.wait.stamp is not None and self._reports_complete(self.wait.stamp):
            self._end_wait(timed_out=False)

    def _reports_complete(self, t: float) -> bool:
        return self.planner.reports_complete(t, self.perception_delay, self.perception_period)

    def _end_wait(self, timed_out: bool, why: str = "") -> None:
        """Step the waiting state: its reports are there, or perception was silent for the whole wait or a newer
        state came first (then the step goes on without them, they count as late when they come, and no step
        waits until one arrives)."""
        msg, waited = self.wait.end(timed_out)
        if timed_out:
            self.get_logger().warning(f"t = {from_time(msg.header.stamp):.2f} s: "
                                      + (why or f"no perception report for {waited:.2f} s")
                                      + "; planning goes on without waiting until one arrives")
        self._step(msg)

    def _log_assignments(self) -> None:
        """Log and record the slot changes the planning step just applied."""
        for change in self.planner.take_slot_changes():
            sender = change["sender"]
            self.get_logger().warning(f"link of length {change['link_length']}: "
                                      + (f"sender {sender}" if sender is not None else "no sender"))
            self.stats.extra.setdefault("perception_assignments", []).append(change)

    def on_radar(self, msg: RadarTrack) -> None:
        """Validate, then keep the radar range and range rate at the measurement time."""
        self.stats.received[self.topic_names[topics.RADAR]] += 1
        if self.gate.check_radar(msg) is not None:
            return
        self.planner.add_radar(from_time(msg.header.stamp), msg.range, msg.range_rate, msg.valid)

    def _send_plan(self, plan: DesiredState | None) -> None:
        if plan is not None:
            self.pub.publish(plan)
            self.stats.hops.mark("plan_published", plan.header.stamp)
            self.stats.published[self.topic_names[topics.DESIRED]] += 1

    def _release_held_plan(self) -> None:
        """Send the newest plan once the gate opens if it was held (its state may be waiting at execution); end
        a wait for perception that ran out."""
        if self.wait.expired(any_report=self.planner.newest_report_stamp > -math.inf):
            self._end_wait(timed_out=True)
        self._send_plan(self.hold.release(self.matched.ready()))

    def on_state(self, msg: VehicleState) -> None:
        """One planning step at the state's time (lockstep perception mode: once the reports it needs are there)."""
        self.stats.received[self.topic_names[topics.STATE]] += 1
        self.stats.hops.mark("state_received", msg.header.stamp)
        t = from_time(msg.header.stamp)
        kind = self.resent.classify(t, self.wait.stamp)
        if kind == REPEAT:
            # the sim resent a state (it waited > lockstep_resend_s): the one just planned gets the same plan
            # again (or for the first time, if it was held)
            self._send_plan(self.hold.resend(self.matched.ready()))
        if kind != NEW:
            # an older state gets nothing, the one waiting for perception is stepped once, when it may be:
            # never a second step at one time, never a step backwards
            return
        if self.wait.stamp is not None:
            # a newer state: the sim went on without this step's plan (execution answered it, e.g. while this
            # node restarted), so the waiting one cannot wait longer
            self._end_wait(timed_out=True, why="a newer state came before the perception report")
        if self.wait.should_wait(self._reports_complete(t)):
            self.wait.start(t, msg)
            return
        self._step(msg)

    def _step(self, msg: VehicleState) -> None:
        """The planning step at the state's time: the plan, the link events and the diagnostics."""
        self.take_pending_inputs()
        t = from_time(msg.header.stamp)
        self.planner.add_state(t, msg.position, msg.speed, msg.acceleration)
        plan = self.planner.step(t)
        self._log_assignments()
        links = []
        for st in plan.links:
            lk = st.link
            links.append(LinkUse(source_id=max(lk.source, 0), radar=lk.source == RADAR,
                                 link_length=lk.link_length, alpha=lk.alpha, beta=lk.beta, delay=lk.delay,
                                 data_age=st.data_age if math.isfinite(st.data_age) else -1.0,
                                 delay_excess=st.delay_excess, active=st.active))
            self._max_excess[lk.source] = max(self._max_excess.get(lk.source, 0.0), st.delay_excess)
        self.resent.answer(t)
        # a (re)started planner publishes once execution and the recorder both hear it (until then the
        # truck is on the fallback, and the bag shows that instead of plans only execution saw)
        out = DesiredState(header=Header(stamp=msg.header.stamp, frame_id="road"),
                           position=plan.position, speed=plan.speed,
                           acceleration=plan.acceleration, accel_law_actual=plan.accel_law_actual,
                           desired_gap=plan.desired_gap if math.isfinite(plan.desired_gap) else -1.0,
                           links=links)
        self._send_plan(self.hold.new(out, self.matched.ready()))
        if self.certificates is not None:
            self._publish_certificate(msg.header.stamp, t)
        events = self.planner.supervisor.take_events()
        for ev in events:
            name = "radar" if ev.source == RADAR else f"bsm_{ev.source}"
            self.get_logger().warning(f"t = {ev.time:.2f} s: link {name} "
                                      f"{'rejoined' if ev.active else 'dropped'} (newest data {ev.age:.2f} s old)")
            self.stats.extra.setdefault("link_events", []).append(
                {"time": ev.time, "source": name, "active": ev.active})
        if events or t - self._last_diag >= 1.0 - 1e-9:
            self._last_diag = t
            values = {"links_active": sum(st.active for st in plan.links),
                      **{f"rejected.{k}": n for k, n in self.gate.rejected().items()},
                      "events": "; ".join(f"{'radar' if e.source == RADAR else e.source} "
                                          f"{'rejoined' if e.active else 'dropped'}" for e in events)}
            level = 0
            for st in plan.links:
                name = "radar" if st.link.source == RADAR else f"bsm_{st.link.source}"
                values[f"{name}.active"] = st.active
                values[f"{name}.data_age_s"] = st.data_age
                values[f"{name}.delay_excess_s"] = st.delay_excess
                values[f"{name}.max_delay_excess_s"] = self._max_excess.get(st.link.source, 0.0)
                if not st.active or st.delay_excess > 0:
                    level = 1
            self.pub_diag.publish(diagnostic(self, msg.header.stamp, level,
                                             "ok" if level == 0 else "link data missing or late", values))
            self.stats.published[self.topic_names[topics.DIAGNOSTICS]] += 1

    def _publish_certificate(self, stamp, t: float) -> None:
        """The gains' certificate after the step at ``t``: once a second on planning/certificate and
        /diagnostics, and on /diagnostics at every change of its state."""
        sample, change = self.certificates.step(self.planner.gain_schedule, t)
        if change is not None:
            self.get_logger().warning(f"t = {t:.2f} s: gains {change['from']} -> {change['to']}")
            self.stats.extra.setdefault("certificate_transitions", []).append(
                {k: v for k, v in change.items() if k != "certificate"})
            self.pub_diag.publish(DiagnosticArray(header=Header(stamp=stamp), status=[
                certificate_status(self.get_fully_qualified_name(), change["certificate"],
                                   f"{change['from']} -> {change['to']}")]))
            self.stats.published[self.topic_names[topics.DIAGNOSTICS]] += 1
        if sample is None:
            return
        self.pub_cert.publish(certificate_msg(stamp, sample))
        self.stats.published[self.topic_names[topics.CERTIFICATE]] += 1
        self.pub_diag.publish(DiagnosticArray(header=Header(stamp=stamp), status=[
            certificate_status(self.get_fully_qualified_name(), sample, sample.state)]))
        self.stats.published[self.topic_names[topics.DIAGNOSTICS]] += 1

    def _latency_stats(self) -> dict:
        out = {"rejected": self.gate.rejected(), "accepted_bsm": self.gate.bsm.accepted,
               "late_inputs": dict(self.planner.late_inputs),
               "late_reports_without_effect": self.planner.late_reports_without_effect}
        if self.use_perception:
            out["perception_timeouts"] = self.planner.perception_timeouts
        if self.wait.enabled:
            out["perception_wait"] = self.wait.stats.as_dict()
        sch = self.planner.gain_schedule
        if sch is not None:
            # as the in-process loop reports it (ccc_studies.inprocess): designs, adopted link sets, design times
            out["gain_schedule"] = {"designs": sch.designs, "switches": sch.switches, "events": sch.events,
                                    "design_times_s": sch.design_times}
        for key, n in (("duplicate_states", self.resent.duplicates), ("held_before_matched", self.hold.held),
                       ("released_after_matched", self.hold.released)):
            if n:
                out[key] = n
        if not self._transport_ns:
            return out
        ms = np.asarray(self._transport_ns) * 1e-6
        return {**out, "bsm_transport_latency_ms": {"n": int(ms.size), "p50": float(np.percentile(ms, 50)),
                                             "p99": float(np.percentile(ms, 99)), "max": float(ms.max())}}


# DiagnosticStatus level of a certificate state: certified OK, unverified (designed over the prior, the model not
# validated on the data) WARN, uncertified (configured or predecessor-only gains) ERROR
CERTIFICATE_LEVELS = {"certified": DiagnosticStatus.OK, "unverified": DiagnosticStatus.WARN,
                      "uncertified": DiagnosticStatus.ERROR}


def certificate_status(node_name: str, cert, message: str) -> DiagnosticStatus:
    """The certificate as a DiagnosticStatus named ``<planning node>/certificate``."""
    values = {"state": cert.state, "plant_stable": cert.plant_stable, "string_stable": cert.string_stable,
              "peak": cert.peak_gain, "peak_frequency": cert.peak_omega, "delay_margin": cert.delay_margin_s,
              "margin": cert.margin, "model": cert.model, "model_error": cert.model_error, "age": cert.age_s,
              "gains": "; ".join(f"n={n}: alpha {g[0]:.3g} beta {g[1]:.3g}" for n, g in cert.gains.items()),
              "reasons": "; ".join(cert.reasons)}
    return DiagnosticStatus(level=CERTIFICATE_LEVELS[cert.state], name=f"{node_name}/certificate", message=message,
                            hardware_id="ccc", values=[KeyValue(key=k, value=_fmt(v)) for k, v in values.items()])


def certificate_msg(stamp, cert) -> GainCertificate:
    """The certificate as a GainCertificate message (bag/summary.py certificate_from_msg reads it back)."""
    return GainCertificate(
        header=Header(stamp=stamp), state=cert.state, plant_stable=bool(cert.plant_stable),
        string_stable=bool(cert.string_stable), peak_gain=float(cert.peak_gain), peak_omega=float(cert.peak_omega),
        delay_margin_s=float(cert.delay_margin_s), margin=float(cert.margin), model=cert.model,
        model_error=float(cert.model_error), age_s=float(cert.age_s),
        link_length=[int(n) for n, _, _ in cert.links], link_delay_s=[float(d) for _, d, _ in cert.links],
        link_sender=[int(s) for _, _, s in cert.links],
        gain_link_length=[int(n) for n in cert.gains], gain_alpha=[float(g[0]) for g in cert.gains.values()],
        gain_beta=[float(g[1]) for g in cert.gains.values()], reasons=list(cert.reasons))


def main(args=None) -> int:
    """Entry point: ``planning_node --ros-args --params-file PARAMS.yaml``."""
    return run_node(PlanningNode, args)


if __name__ == "__main__":
    sys.exit(main())
