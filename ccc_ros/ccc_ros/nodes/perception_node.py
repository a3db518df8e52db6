"""perception_node: the perception level (ch. 5) at 10 Hz → /perception/links.

For every broadcaster heard (after the same signature and plausibility gate as planning): the causality
detector, the link-length estimator and the network-dynamics identifier in the activation sequence of
Fig. 5.2 (:class:`ccc_ros.perception.pipeline.PerceptionPipeline`). The vehicle right ahead is seen by radar
(gap, and its speed = own speed + range rate); the sender's along-road distance is its BSM road position minus
the truck's own position. Reported link lengths are counted from the truck (the pipeline's n + 1), the
number the law's average distance (2.15) divides by.
"""
from __future__ import annotations

import math
import sys

from ccc_msgs.msg import BasicSafetyMessage, PerceptionReport, RadarTrack, SenderLink, VehicleState
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_msgs.msg import Header

from ..perception.pipeline import PerceptionPipeline, PipelineConfig
from .common import (QOS_BSM, QOS_SENSOR, TOPIC_BSM, TOPIC_DIAGNOSTICS, TOPIC_LINKS, TOPIC_RADAR, TOPIC_STATE,
                     TopicStats, diagnostic, drain, from_time, run_node)
from .input_gate import InputGate


class PerceptionNode(Node):
    """Thin shell around :class:`PerceptionPipeline`."""

    def __init__(self) -> None:
        super().__init__("perception_node")
        p = self.declare_parameter
        self.pipeline = PerceptionPipeline(PipelineConfig(calibrate_h_av=p("calibrate_h_av", False).value,
                                                          distance_reference="observer",
                                                          method=p("method", "posterior").value))
        self.max_bsm_age = p("max_bsm_age_s", 0.3).value
        self.gate = InputGate(p("trust_anchor", "").value)
        self.stats = TopicStats("perception_node", p("stats_file", "").value)
        self.pub = self.create_publisher(PerceptionReport, TOPIC_LINKS, QOS_SENSOR)
        self.pub_diag = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, QOS_SENSOR)
        self._sub_bsm = self.create_subscription(BasicSafetyMessage, TOPIC_BSM, self.on_bsm, QOS_BSM)
        self._sub_radar = self.create_subscription(RadarTrack, TOPIC_RADAR, self.on_radar, QOS_SENSOR)
        self.create_subscription(VehicleState, TOPIC_STATE, self.on_state, QOS_SENSOR)
        self.latest: dict[int, BasicSafetyMessage] = {}
        self.radar: RadarTrack | None = None
        self.state: VehicleState | None = None
        self._next_tick: float | None = None
        self._last_diag = -math.inf

    def on_bsm(self, msg: BasicSafetyMessage) -> None:
        """Keep the newest accepted BSM of each sender."""
        self.stats.received[TOPIC_BSM] += 1
        if self.gate.check(msg) is None and math.isfinite(msg.road_position):
            old = self.latest.get(msg.temporary_id)
            if old is None or from_time(msg.generation_time) >= from_time(old.generation_time):
                self.latest[msg.temporary_id] = msg

    def on_radar(self, msg: RadarTrack) -> None:
        """Keep the newest radar measurement."""
        self.stats.received[TOPIC_RADAR] += 1
        if self.gate.check_radar(msg) is None:
            self.radar = msg if msg.valid else None

    def on_state(self, msg: VehicleState) -> None:
        """Tick the pipeline every 0.1 s of state time (deterministic in lockstep)."""
        self.stats.received[TOPIC_STATE] += 1
        drain(self._sub_bsm, lambda m, info: self.on_bsm(m))
        drain(self._sub_radar, lambda m, info: self.on_radar(m))
        self.state = msg
        t = from_time(msg.header.stamp)
        if self._next_tick is None:
            self._next_tick = t
        if t + 1e-9 < self._next_tick:
            return
        self._next_tick += 0.1
        self._tick(t, msg)

    def _tick(self, t: float, st: VehicleState) -> None:
        radar = self.radar
        gap = radar.range if radar is not None else math.nan
        ahead_speed = st.speed + radar.range_rate if radar is not None else math.nan
        senders = {}
        for sid, b in self.latest.items():
            if t - from_time(b.generation_time) <= self.max_bsm_age:
                senders[sid] = (b.road_position - st.position, b.speed)
        reports = self.pipeline.update(t, st.speed, ahead_speed, gap, senders)
        out = PerceptionReport(header=Header(stamp=st.header.stamp, frame_id="truck"))
        for sid, r in sorted(reports.items()):
            out.senders.append(SenderLink(
                temporary_id=int(sid), causal=bool(r.causal),
                lag_phase=r.lag_phase if math.isfinite(r.lag_phase) else -1.0,
                concentration=float(r.concentration) if math.isfinite(r.concentration) else 0.0,
                discrepancy=float(r.discrepancy) if math.isfinite(r.discrepancy) else 0.0,
                link_length=int(r.link_length) + 1 if r.link_length > 0 else 0, converged=bool(r.converged),
                model_a=[float(x) for x in r.model_a], model_b=[float(x) for x in r.model_b],
                prediction_rms=float(r.prediction_rms_mps) if math.isfinite(r.prediction_rms_mps) else -1.0))
        self.pub.publish(out)
        self.stats.published[TOPIC_LINKS] += 1
        if t - self._last_diag >= 1.0 - 1e-9:
            self._last_diag = t
            values = {"senders": len(out.senders),
                      **{f"rejected.{k}": n for k, n in self.gate.rejected().items()}}
            for s in out.senders:
                values[f"{s.temporary_id}.causal"] = s.causal
                values[f"{s.temporary_id}.link_length"] = s.link_length
                values[f"{s.temporary_id}.converged"] = s.converged
            self.pub_diag.publish(diagnostic(self, st.header.stamp, 0, "ok", values))
            self.stats.published[TOPIC_DIAGNOSTICS] += 1


def main(args=None) -> int:
    """Entry point: ``perception_node --ros-args --params-file PARAMS.yaml``."""
    return run_node(PerceptionNode, args)


if __name__ == "__main__":
    sys.exit(main())
