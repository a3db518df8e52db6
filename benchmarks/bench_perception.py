"""Benchmark (issue 9): cost per 10 Hz update of the detector and the estimator per sender (both methods), the
identifier's fit time, and perception_node's CPU share with 10 senders.

The node is measured in-process (discovery off): a feeder node publishes 120 s of a truck's inputs (states at
50 Hz, radar at 25 Hz, 10 BSM senders at 10 Hz, two of them causal) as fast as they are taken; the same feed into
a node that only counts the messages is the baseline, so the difference is what perception itself costs.

Usage: . tools/env.sh && python benchmarks/bench_perception.py
"""
import os
import time

os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")

import numpy as np  # noqa: E402
import rclpy  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.node import Node  # noqa: E402
from std_msgs.msg import Header  # noqa: E402

from ccc_msgs.msg import BasicSafetyMessage, RadarTrack, VehicleState  # noqa: E402
from ccc_ros.nodes.common import to_time  # noqa: E402
from ccc_ros.nodes.qos import QOS_BSM, QOS_BSM_BACKLOG, QOS_SENSOR, QOS_SENSOR_BACKLOG  # noqa: E402
from ccc_ros.topics import TOPIC_BSM, TOPIC_LINKS, TOPIC_RADAR, TOPIC_STATE  # noqa: E402
from ccc_ros.perception.pipeline import PerceptionPipeline, PipelineConfig  # noqa: E402
from ccc_studies.perception_study import benchmark  # noqa: E402

DURATION_S, STATE_HZ, RADAR_HZ, BSM_HZ, SENDERS = 120.0, 50, 25, 10, 10


def head_speed(t):
    return 20.0 + 2.0 * np.sin(0.3 * t) + np.sin(0.8 * t)


def feed(pub_state, pub_radar, pub_bsm, spin, k):
    """Publish the inputs of state step k: the truck 25 m behind a car that repeats the head 3 s later;
    senders 0 and 1 are the head and a car 1.5 s behind it, the other 8 drive their own profiles."""
    t = k / STATE_HZ
    own = 20.0 * t
    stamp = to_time(t)
    sent = 1
    if k % (STATE_HZ // BSM_HZ) == 0:
        sent += SENDERS
        for sid in range(SENDERS):
            if sid < 2:
                v, pos = float(head_speed(t - 1.5 * sid)), own + 25.0 + 60.0 * (2 - sid)
            else:
                v, pos = float(18.0 + 3.0 * np.sin(0.05 * sid * t + sid)), own + 30.0 * sid - 100.0
            pub_bsm.publish(BasicSafetyMessage(header=Header(stamp=stamp), generation_time=to_time(t - 0.01),
                                               temporary_id=100 + sid, msg_count=(k // 5) % 128, speed=v,
                                               road_position=pos, length=4.5, width=1.8))
    if k % (STATE_HZ // RADAR_HZ) == 0:
        sent += 1
        pub_radar.publish(RadarTrack(header=Header(stamp=stamp), range=25.0,
                                     range_rate=float(head_speed(t - 3.0)) - 20.0, valid=True))
    pub_state.publish(VehicleState(header=Header(stamp=stamp), position=own, speed=20.0))
    for _ in range(sent):          # one callback per spin: as many spins as messages, so no queue grows
        spin()


class Counter(Node):
    """The baseline: takes the same inputs and only counts them."""

    def __init__(self, ctx):
        super().__init__("counter", context=ctx)
        self.n = 0
        # the perception node's own subscriptions (deep queues), so DDS delivers the same way
        for cls, topic, qos in ((VehicleState, TOPIC_STATE, QOS_SENSOR_BACKLOG),
                                (RadarTrack, TOPIC_RADAR, QOS_SENSOR_BACKLOG),
                                (BasicSafetyMessage, TOPIC_BSM, QOS_BSM_BACKLOG)):
            self.create_subscription(cls, topic, self._count, qos)

    def _count(self, _msg):
        self.n += 1


def _fit_worker_cpu(node) -> float:
    """CPU seconds so far of perception_node's fit worker processes (/proc: utime + stime); 0 without one."""
    pool = getattr(node, "_fits", None)
    total = 0.0
    for pid in list(getattr(pool, "_processes", None) or {}):
        with open(f"/proc/{pid}/stat") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
        total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
    return total


def node_cpu(kind: str) -> tuple[float, int]:
    """Process CPU seconds to feed DURATION_S of inputs into perception_node (or the counter) until it has
    taken them all, with the CPU its fit worker process spent meanwhile (the identifier's fits run there); its
    reports published (messages counted, for the baseline)."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["bench", "--ros-args", "-p", "method:=" + kind] if kind != "baseline" else None)
    if kind == "baseline":
        target = Counter(ctx)
    else:
        from ccc_ros.nodes.perception_node import PerceptionNode
        target = PerceptionNode(context=ctx)
    feeder = Node("feeder", context=ctx)
    pubs = (feeder.create_publisher(VehicleState, TOPIC_STATE, QOS_SENSOR),
            feeder.create_publisher(RadarTrack, TOPIC_RADAR, QOS_SENSOR),
            feeder.create_publisher(BasicSafetyMessage, TOPIC_BSM, QOS_BSM))
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(target)
    ex.add_node(feeder)
    try:
        deadline = time.monotonic() + 10
        while pubs[0].get_subscription_count() < 1 and time.monotonic() < deadline:
            ex.spin_once(timeout_sec=0.05)
        pool = getattr(target, "_fits", None)
        if pool is not None:
            pool.submit(int).result()           # the worker has started and built its pools
        c0 = time.process_time() + _fit_worker_cpu(target)
        for k in range(int(DURATION_S * STATE_HZ)):
            feed(*pubs, lambda: ex.spin_once(timeout_sec=0.0), k)      # each step's messages taken at once
        # drain: every state taken (baseline) / every 0.1 s tick published (perception)
        deadline, quiet, last = time.monotonic() + 120, time.monotonic(), -1
        while time.monotonic() < deadline and time.monotonic() - quiet < 2.0:
            got = target.n if kind == "baseline" else target.stats.published[TOPIC_LINKS]
            if got >= (int(DURATION_S * (STATE_HZ + RADAR_HZ + SENDERS * BSM_HZ)) if kind == "baseline"
                       else int(DURATION_S * BSM_HZ)):
                break
            if got != last:
                quiet, last = time.monotonic(), got
            ex.spin_once(timeout_sec=0.01)
        if pool is not None:
            pool.submit(int).result()           # one worker, first in first out: every fit asked for is done
        cpu = time.process_time() + _fit_worker_cpu(target) - c0
        ticks = target.n if kind == "baseline" else target.stats.published[TOPIC_LINKS]
        return cpu, ticks
    finally:
        ex.shutdown()
        target.destroy_node()
        feeder.destroy_node()
        rclpy.shutdown(context=ctx)


def posterior_cost(repeats: int = 3000) -> dict:
    """The product's default method: pipeline cost per tick with 1 and 10 senders (identifier off)."""
    t = np.arange(repeats) * 0.1
    vj = head_speed(t)
    vi = np.r_[np.full(30, vj[0]), vj[:-30]]
    out = {}
    for n in (1, 10):
        pipe = PerceptionPipeline(PipelineConfig(method="posterior", identify=False))
        c0 = time.process_time()
        for k in range(repeats):
            pipe.update(k * 0.1, 20.0, vi[k], 25.0, {sid: (60.0 + 25 * sid, vj[k]) for sid in range(n)})
        out[n] = (time.process_time() - c0) / repeats
    return out


def main():
    b = benchmark()
    print(f"paper detector update, N = 60 / 150 lags    {b['detector_us_N60']:8.1f} / {b['detector_us_N150']:.1f} us "
          "per sender")
    print(f"paper link-length estimator update (5.26)   {b['estimator_us']:8.2f} us per sender")
    fits = ", ".join(f"{b[f'identifier_fit_s_n{n}']['cached_pool']:.2f}" for n in range(1, 6))
    print(f"identifier fit, n = 1..5 (pool cached)      {fits} s")
    print(f"paper pipeline, 10 senders incl. fits       {b['pipeline_10_senders_cpu_s_per_tick'] * 1e3:8.2f} ms CPU "
          f"per tick = {100 * b['pipeline_10_senders_cpu_share_at_10Hz']:.1f} % of one core at 10 Hz")
    post = posterior_cost()
    print(f"posterior pipeline, 1 / 10 senders          {post[1] * 1e6:8.1f} / {post[10] * 1e6:.1f} us per tick")
    base, taken = node_cpu("baseline")
    print(f"baseline: feeding {DURATION_S:.0f} s of inputs ({taken} messages) to a counting node  {base:6.1f} s CPU")
    for method in ("posterior", "paper"):
        cpu, n = node_cpu(method)
        share = (cpu - base) / DURATION_S
        print(f"perception_node ({method:9s}), 10 senders  {100 * share:8.1f} % of one core at real time "
              f"({cpu:.1f} s CPU, {n} reports)")


if __name__ == "__main__":
    main()
