"""perception_node: the perception level (ch. 5) at 10 Hz of state time → /perception/links.

For every broadcaster heard (after the same signature and plausibility gate as planning): the causality
detector, the link-length estimator and the network-dynamics identifier in the activation sequence of
Fig. 5.2 (:class:`ccc_ros.perception.pipeline.PerceptionPipeline`). The vehicle right ahead is seen by radar
(gap, and its speed = own speed + range rate); the sender's along-road distance is its BSM road position minus
the truck's own position. Each tick looks at the world ``sample_delay_s`` (0.5 s) ago, so that late BSMs count
at the time they describe (:class:`ccc_ros.perception.observation.ObserverInputs`). Reported link lengths are
counted from the truck (the pipeline's n + 1), the number the law's average distance (2.15) divides by.
"""
from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections import deque
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import scipy.special  # noqa: F401  the link posterior's logsumexp: loaded at start-up, not in the first tick
from ccc_msgs.msg import BasicSafetyMessage, PerceptionReport, RadarTrack, SenderLink, VehicleState
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_msgs.msg import Header

from ..perception.identifier import worker_identifier
from ..perception.observation import (SAMPLE_DELAY_S, ObserverInputs, TickSchedule, perceive, sender_link_fields,
                                      truck_pipeline_config)
from ..perception.pipeline import PerceptionPipeline
from .. import topics
from .common import MatchedGate, TopicStats, diagnostic, drain, from_time, run_node
from .qos import QOS_BSM_BACKLOG, QOS_SENSOR, QOS_SENSOR_BACKLOG
from .input_gate import InputGate


def _fit_worker_init(node: int, config, orders) -> None:
    """The fit worker process: below the nodes' priority, its identifier's candidate pools built, and gone
    within a second of its node (a SIGKILLed node cannot shut its pool down: the worker would live on)."""
    os.nice(10)
    signal.signal(signal.SIGINT, signal.SIG_IGN)    # Ctrl-C in a terminal reaches it too: its node stops it

    def watch() -> None:       # ``node`` is its pid, given by the node: one killed before this ran is gone too
        while os.getppid() == node:
            time.sleep(1.0)
        os._exit(0)
    threading.Thread(target=watch, name="fit-worker-watch", daemon=True).start()
    worker_identifier(config, orders)


class PerceptionNode(Node):
    """Thin shell around :class:`PerceptionPipeline`; ``node_kwargs`` go to rclpy's Node (``namespace="truck_3"``,
    ``context``): its truck's topics are relative names, resolved in the namespace."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__("perception_node", **node_kwargs)
        self.topic_names = {name: self.resolve_topic_name(name) for name in
                            (topics.BSM, topics.RADAR, topics.STATE, topics.LINKS, topics.DIAGNOSTICS)}
        p = self.declare_parameter
        config = truck_pipeline_config(
            method=p("method", "posterior").value, own_gap_is_traffic=p("own_gap_is_traffic", True).value,
            penetration=p("penetration", 0.0).value,
            # not set: LinkPosteriorConfig resolves it (0.1, or 0 when ``penetration`` fixes p)
            penetration_prior_mean=p("penetration_prior_mean", Parameter.Type.DOUBLE).value,
            calibrate_h_av=p("calibrate_h_av", False).value)
        # the identifier's fits (1-4 s of CPU each) run in a worker process beside the ticks, so the reports keep
        # pace with the state (planning applies them by stamp: one held back by a fit would come too late). It
        # starts now, builds the candidate pools of every order it may be asked for, and runs at a lower
        # priority than the nodes, so a fit takes the cores' idle share, not the graph's.
        self._fits = None
        if p("fit_in_worker", True).value and config.identify:
            top = config.identify_max_link_length or 8
            self._fits = ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn"),
                                             initializer=_fit_worker_init,
                                             initargs=(os.getpid(), config.identifier,
                                                       tuple(2 * n for n in range(1, top + 1))))
            self._fits.submit(int)                  # start it (and its pools) before the first fit is due
        # lockstep: each model is attached this long (of state time) after the tick that asked for it, so the
        # reports do not depend on the worker's pace; 0: at the first tick after the fit is done
        after = p("fit_attach_after_s", 0.0).value
        if not (math.isfinite(after) and after >= 0):
            raise ValueError(f"parameter fit_attach_after_s: {after!r} must be >= 0 s")
        self.pipeline = PerceptionPipeline(config, fit_executor=self._fits, fit_attach_after_s=after or None)
        self.pipeline.h_av(0.0)     # its lookup table now (0.26 s), not in the first tick that has a radar gap
        # a tick looks at the world sample_delay_s ago (V2V latency up to about that long is absorbed)
        self.inputs = ObserverInputs(p("max_bsm_age_s", 0.3).value, p("sample_delay_s", SAMPLE_DELAY_S).value)
        # lockstep: a tick at t uses BSMs and radar stamped by t − one control step (all surely arrived)
        self.input_delay = p("input_delay_s", 0.0).value
        self.gate = InputGate(p("trust_anchor", "").value)
        self.stats = TopicStats("perception_node", p("stats_file", "").value)
        self._tick_cost: list[tuple[float, float]] = []     # (wall seconds, state time) per tick
        self.stats.extra_fn = self._tick_stats
        self.pub = self.create_publisher(PerceptionReport, topics.LINKS, QOS_SENSOR)
        # no report before planning and the recorder hear this publisher: states are held until then and
        # ticked in order afterwards (the inputs are used by stamp, so the reports are the same)
        self.matched = MatchedGate(self.pub, p("min_subscribers", 0).value)
        self._held: deque = deque()
        self.pub_diag = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, QOS_SENSOR)
        # deep queues: while the identifier fits, the sim runs on; every state is then ticked late, with the
        # BSMs and radar received by its time (not newer ones), so no tick and no input is lost
        self._sub_bsm = self.create_subscription(BasicSafetyMessage, topics.BSM, self.on_bsm, QOS_BSM_BACKLOG)
        self._sub_radar = self.create_subscription(RadarTrack, topics.RADAR, self.on_radar, QOS_SENSOR_BACKLOG)
        self.create_subscription(VehicleState, topics.STATE, self.on_state, QOS_SENSOR_BACKLOG)
        self.state: VehicleState | None = None
        self._ticks = TickSchedule()
        self._last_diag = -math.inf

    def on_bsm(self, msg: BasicSafetyMessage) -> None:
        """Queue an accepted BSM (used from the first tick at or after its reception stamp)."""
        self.stats.received[self.topic_names[topics.BSM]] += 1
        if self.gate.check(msg) is None:
            self.inputs.add_bsm(msg.temporary_id, from_time(msg.header.stamp), from_time(msg.generation_time),
                                msg.road_position, msg.speed)

    def on_radar(self, msg: RadarTrack) -> None:
        """Queue an accepted radar measurement (used from the first tick at or after its stamp)."""
        self.stats.received[self.topic_names[topics.RADAR]] += 1
        if self.gate.check_radar(msg) is None:
            self.inputs.add_radar(from_time(msg.header.stamp), msg.range, msg.range_rate, msg.valid)

    def take_pending_inputs(self) -> None:
        """Take every BSM and radar sample waiting in the readers: at each state, and at shutdown what the last
        state left there (run_nodes calls it)."""
        drain(self._sub_bsm, lambda m, info: self.on_bsm(m))
        drain(self._sub_radar, lambda m, info: self.on_radar(m))

    def on_state(self, msg: VehicleState) -> None:
        """Tick the pipeline every 0.1 s of state time (deterministic in lockstep)."""
        self.stats.received[self.topic_names[topics.STATE]] += 1
        self.stats.hops.mark("state_received", msg.header.stamp)
        self.take_pending_inputs()
        self.state = msg
        self.inputs.add_state(from_time(msg.header.stamp), msg.position, msg.speed)
        self._held.append(msg)
        if not self.matched.ready():
            return
        while self._held:
            st = self._held.popleft()
            t = from_time(st.header.stamp)
            if not self._ticks.due(t):
                continue
            start = time.perf_counter()
            self._tick(t, st)
            if len(self._tick_cost) < 1_000_000:      # bounded (28 h of ticks), as planning's latency samples
                self._tick_cost.append((time.perf_counter() - start, t))

    def _tick_stats(self) -> dict:
        """Wall time of the ticks [ms] (median, 99th percentile, max) and the five slowest with their state time;
        the worker's fits (models attached, and attached later than ``fit_attach_after_s``)."""
        fits = {"fits": dict(self.pipeline.fit_counts)} if self._fits is not None else {}
        if not self._tick_cost:
            return fits
        ms = np.array([c for c, _ in self._tick_cost]) * 1e3
        slow = sorted(self._tick_cost, reverse=True)[:5]
        return {**fits, "tick_ms": {"n": int(ms.size), "p50": float(np.percentile(ms, 50)),
                            "p99": float(np.percentile(ms, 99)), "max": float(ms.max())},
                "slowest_ticks": [{"time": t, "ms": c * 1e3} for c, t in slow]}

    def _tick(self, t: float, st: VehicleState) -> None:
        reports = perceive(self.pipeline, self.inputs, t, t - self.input_delay)
        out = PerceptionReport(header=Header(stamp=st.header.stamp, frame_id="truck"))
        for sid, r in sorted(reports.items()):
            out.senders.append(SenderLink(temporary_id=int(sid), **sender_link_fields(r)))
        self.pub.publish(out)
        self.stats.hops.mark("report_published", st.header.stamp)
        self.stats.published[self.topic_names[topics.LINKS]] += 1
        if t - self._last_diag >= 1.0 - 1e-9:
            self._last_diag = t
            values = {"senders": len(out.senders),
                      **{f"rejected.{k}": n for k, n in self.gate.rejected().items()}}
            for s in out.senders:
                values[f"{s.temporary_id}.causal"] = s.causal
                values[f"{s.temporary_id}.link_length"] = s.link_length
                values[f"{s.temporary_id}.converged"] = s.converged
            self.pub_diag.publish(diagnostic(self, st.header.stamp, 0, "ok", values))
            self.stats.published[self.topic_names[topics.DIAGNOSTICS]] += 1

    def destroy_node(self) -> None:
        if self._fits is not None:
            self._fits.shutdown(wait=True, cancel_futures=True)   # joined: nothing writes to its pipes at exit
        super().destroy_node()


def main(args=None) -> int:
    """Entry point: ``perception_node --ros-args --params-file PARAMS.yaml``."""
    return run_node(PerceptionNode, args)


if __name__ == "__main__":
    sys.exit(main())
