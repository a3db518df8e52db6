"""Bag player: republish a rosbag2 bag's messages on their topics, like ``ros2 bag play``, on rclpy.

* Messages go out as the recorded CDR bytes (``Publisher.publish(bytes)``: no deserialisation), in log-time order,
  with the recorded spacing of their log times divided by ``rate``.
* Each topic's publisher offers the recorded QoS reliability and durability (the first offered profile in the
  metadata; a topic recorded from several publishers is best effort if any of them was). The history depth is
  ``max(recorded depth, 1000)`` so that a fast playback does not overwrite reliable samples before they are
  acknowledged (a deviation from rosbag2, which uses the recorded depth).
* ``start_s``: skip the first S seconds of the bag (rosbag2's ``--start-offset``). ``topics``: play only these.
  ``loop``: start again at the end until stopped.
* ``clock``: publish ``rosgraph_msgs/Clock`` on /clock with the bag time - at ``clock_hz`` while waiting and at the
  time of each message just before it is published - so nodes started with ``use_sim_time`` follow the bag.
  The bag's own /clock topic (``ccc run`` records one) is then not replayed (two clocks would fight).
* ``wait_subscribers``: before the first message, wait up to ``wait_timeout_s`` until every publisher has at least
  one matched subscription (a recorder or the nodes under test), so the first messages are not lost to discovery;
  ``expect`` ({topic: N}) asks for N on a topic that several nodes must hear from the start.
* At the end, wait (up to 5 s) until reliable publishers' samples are acknowledged before returning.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import yaml

from .reader import open_bag, sim_time_offset_ns
from .writer import BagError

CLOCK_TOPIC = "/clock"


@dataclass
class PlayStats:
    """What a playback published."""

    published: dict[str, int] = field(default_factory=dict)
    loops: int = 0
    wall_s: float = 0.0
    bag_s: float = 0.0
    max_lateness_s: float = 0.0   # worst delay of a publish behind its scheduled wall time
    clock_msgs: int = 0
    matched: dict[str, int] = field(default_factory=dict)

    def as_dict(self) -> dict:
        return {"published": self.published, "loops": self.loops, "wall_s": round(self.wall_s, 3),
                "bag_s": round(self.bag_s, 3), "max_lateness_s": round(self.max_lateness_s, 4),
                "clock_messages": self.clock_msgs, "matched_subscriptions": self.matched}


def recorded_qos(offered: str | list | None):
    """(reliability, durability, depth) from a topic's offered_qos_profiles (YAML text or list)."""
    profiles = yaml.safe_load(offered) if isinstance(offered, str) else offered
    profiles = profiles or []
    if isinstance(profiles, dict):
        profiles = [profiles]
    rel = "reliable"
    dur = "volatile"
    depth = 10
    for p in profiles:
        r = str(p.get("reliability", "reliable")).lower()
        if r in ("best_effort", "2"):
            rel = "best_effort"
        d = str(p.get("durability", "volatile")).lower()
        if d in ("transient_local", "1"):
            dur = "transient_local"
        depth = max(depth, int(p.get("depth", 10) or 10))
    return rel, dur, depth


def _qos_profile(rel: str, dur: str, depth: int):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=max(depth, 1000),
                      reliability=ReliabilityPolicy.BEST_EFFORT if rel == "best_effort" else ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if dur == "transient_local"
                      else DurabilityPolicy.VOLATILE)


class BagPlayer:
    """Plays one bag through publishers of ``node`` (see the module doc). Call :meth:`play`."""

    def __init__(self, node, bag: str | Path, *, rate: float = 1.0, start_s: float = 0.0,
                 topics: list[str] | None = None, loop: bool = False, clock: bool = False, clock_hz: float = 100.0,
                 wait_subscribers: bool = False, wait_timeout_s: float = 10.0,
                 expect: dict[str, int] | None = None) -> None:
        if not rate > 0:
            raise BagError(f"--rate {rate}: must be > 0")
        if start_s < 0:
            raise BagError(f"--start {start_s}: must be >= 0")
        if clock and not clock_hz > 0:
            raise BagError(f"--clock-hz {clock_hz}: must be > 0")
        self.node = node
        self.bag = Path(bag)
        self.rate, self.start_s, self.loop, self.clock = float(rate), float(start_s), loop, clock
        self.clock_period = 1.0 / clock_hz
        self.wait_subscribers, self.wait_timeout_s = wait_subscribers, wait_timeout_s
        self.expect = dict(expect or {})
        self.stop_requested = False
        from ..nodes.recorder_node import message_class
        reader = open_bag(self.bag)
        try:
            if not reader.message_count:
                raise BagError(f"{self.bag}: the bag holds no messages: nothing to play")
            self.t_start = reader.start_time
            self.t_end = reader.end_time
            # a ccc sim bag's log time is its scenario's start_time + sim time: /clock gets the sim time back
            self.clock_offset_ns = sim_time_offset_ns(self.bag)
            conns = list(reader.connections)
        finally:
            reader.close()
        known = {c.topic for c in conns}
        if topics:
            unknown = [t for t in topics if t not in known]
            if unknown:
                raise BagError(f"{self.bag}: no topic {', '.join(unknown)} in the bag (has: {', '.join(sorted(known))})")
        self.topics = sorted({c.topic for c in conns if (not topics or c.topic in topics)
                              and not (clock and c.topic == CLOCK_TOPIC)})
        if not self.topics:
            raise BagError(f"{self.bag}: nothing to play")
        self.publishers = {}
        self.types = {}
        for c in conns:
            if c.topic not in self.topics or c.topic in self.publishers:
                continue
            try:
                cls = message_class(c.msgtype)
            except (ImportError, AttributeError, ValueError):
                raise BagError(f"{self.bag}: topic {c.topic}: message type {c.msgtype!r} is not known to this "
                               "ROS environment (not built / not on AMENT_PREFIX_PATH)") from None
            offered = getattr(c.ext, "offered_qos_profiles", None)
            rel, dur, depth = recorded_qos(offered if not isinstance(offered, list) or not offered
                                           or isinstance(offered[0], dict) else _qos_objs(offered))
            self.publishers[c.topic] = node.create_publisher(cls, c.topic, _qos_profile(rel, dur, depth))
            self.types[c.topic] = (c.msgtype, rel, dur)
        self.clock_pub = None
        if clock:
            from rosgraph_msgs.msg import Clock
            from ..nodes.qos import QOS_CLOCK
            self.clock_pub = node.create_publisher(Clock, CLOCK_TOPIC, QOS_CLOCK)
        self.stats = PlayStats(published={t: 0 for t in self.topics})

    # ---- helpers -----------------------------------------------------------------------------------------------
    def _publish_clock(self, ns: int) -> None:
        from builtin_interfaces.msg import Time
        from rosgraph_msgs.msg import Clock
        sim = ns - self.clock_offset_ns
        self.clock_pub.publish(Clock(clock=Time(sec=sim // 1_000_000_000, nanosec=sim % 1_000_000_000)))
        self.stats.clock_msgs += 1
        self._last_clock = ns

    def _ok(self) -> bool:
        if self.stop_requested:
            return False
        try:
            return self.node.context.ok()
        except Exception:  # noqa: BLE001
            return False

    def wait_for_subscribers(self) -> dict[str, int]:
        """Wait until every publisher has its matched subscriptions (``expect``, else 1) or the timeout; returns
        the counts."""
        deadline = time.monotonic() + self.wait_timeout_s
        while self._ok() and time.monotonic() < deadline:
            counts = {t: p.get_subscription_count() for t, p in self.publishers.items()}
            if all(n >= self.expect.get(t, 1) for t, n in counts.items()):
                break
            time.sleep(0.05)
        counts = {t: p.get_subscription_count() for t, p in self.publishers.items()}
        self.stats.matched = counts
        return counts

    def _sleep_until(self, wall_target: float, bag_ns_at: Callable[[float], int]) -> None:
        while self._ok():
            now = time.monotonic()
            left = wall_target - now
            if left <= 0:
                return
            if self.clock_pub is not None:
                ns = bag_ns_at(now)
                if ns > self._last_clock and now - self._last_clock_wall >= self.clock_period:
                    self._publish_clock(ns)
                    self._last_clock_wall = now
                time.sleep(min(left, self.clock_period))
            else:
                time.sleep(min(left, 0.05))

    # ---- playing -----------------------------------------------------------------------------------------------
    def play(self) -> PlayStats:
        """Play (each loop) until the end, or forever with ``loop`` until :attr:`stop_requested` / shutdown."""
        if self.wait_subscribers:
            self.wait_for_subscribers()
        wall0 = time.monotonic()
        first_ns = self.t_start + int(self.start_s * 1e9)
        if first_ns > self.t_end:
            raise BagError(f"--start {self.start_s}: the bag lasts only {(self.t_end - self.t_start) / 1e9:.3f} s")
        while self._ok():
            self._play_once(first_ns)
            self.stats.loops += 1
            if not self.loop:
                break
        self.stats.wall_s = time.monotonic() - wall0
        self._wait_acked()
        return self.stats

    def _play_once(self, first_ns: int) -> None:
        reader = open_bag(self.bag)
        self._last_clock, self._last_clock_wall = -1, -1e9
        try:
            conns = [c for c in reader.connections if c.topic in self.publishers]
            wall0 = time.monotonic()

            def bag_ns_at(now: float) -> int:
                return first_ns + int((now - wall0) * self.rate * 1e9)

            if self.clock_pub is not None:
                self._publish_clock(first_ns)
            last_ns = first_ns
            for conn, ns, raw in reader.messages(connections=conns, start=first_ns):
                if not self._ok():
                    break
                target = wall0 + (ns - first_ns) / 1e9 / self.rate
                self._sleep_until(target, bag_ns_at)
                if not self._ok():
                    break
                late = time.monotonic() - target
                if late > self.stats.max_lateness_s:
                    self.stats.max_lateness_s = late
                if self.clock_pub is not None and ns > self._last_clock:
                    self._publish_clock(ns)
                self.publishers[conn.topic].publish(bytes(raw))
                self.stats.published[conn.topic] += 1
                last_ns = ns
            self.stats.bag_s += (last_ns - first_ns) / 1e9
        finally:
            reader.close()

    def _wait_acked(self) -> None:
        from rclpy.duration import Duration
        deadline = time.monotonic() + 5.0
        for topic, pub in self.publishers.items():
            if self.types[topic][1] != "reliable":
                continue
            left = deadline - time.monotonic()
            if left <= 0:
                break
            try:
                pub.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
            except Exception:  # noqa: BLE001 - a context already shut down: nothing more to wait for
                break


def _qos_objs(profiles) -> list[dict]:
    """rosbags may give QoS objects instead of dicts: map them to the dict form."""
    out = []
    for p in profiles:
        rel = getattr(p, "reliability", None)
        dur = getattr(p, "durability", None)
        out.append({"reliability": "best_effort" if "BEST" in str(rel).upper() or str(getattr(rel, "value", "")) == "2"
                    else "reliable",
                    "durability": "transient_local" if "TRANSIENT" in str(dur).upper() else "volatile",
                    "depth": int(getattr(p, "depth", 10) or 10)})
    return out


def run_player(bag: str | Path, *, rate: float = 1.0, start_s: float = 0.0, topics: list[str] | None = None,
               loop: bool = False, clock: bool = False, clock_hz: float = 100.0, wait_subscribers: bool = False,
               wait_timeout_s: float = 10.0, node_name: str = "bag_player", args: list[str] | None = None,
               domain_id: int | None = None, expect: dict[str, int] | None = None) -> PlayStats:
    """init rclpy, play ``bag`` with a ``bag_player`` node, shut down. SIGINT/SIGTERM stop the playback."""
    import signal

    import rclpy
    from rclpy.node import Node
    from rclpy.signals import SignalHandlerOptions
    ctx = rclpy.Context()
    kwargs = {} if domain_id is None else {"domain_id": domain_id}
    rclpy.init(args=args, context=ctx, signal_handler_options=SignalHandlerOptions.NO, **kwargs)
    player = None
    previous = {}

    def stop(signum, frame):
        if player is not None:
            player.stop_requested = True
    try:
        for sig in (signal.SIGINT, signal.SIGTERM):
            try:
                previous[sig] = signal.signal(sig, stop)
            except ValueError:  # not the main thread
                pass
        node = Node(node_name, context=ctx)
        try:
            player = BagPlayer(node, bag, rate=rate, start_s=start_s, topics=topics, loop=loop, clock=clock,
                               clock_hz=clock_hz, wait_subscribers=wait_subscribers, wait_timeout_s=wait_timeout_s,
                               expect=expect)
            return player.play()
        finally:
            node.destroy_node()
    finally:
        for sig, h in previous.items():
            signal.signal(sig, h)
        ctx.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    """``player_node BAG [--rate R] ...`` - the same as ``ccc bag play``."""
    import sys

    from ..cli.bag_tools import build_play_parser, cmd_play
    from rclpy.utilities import remove_ros_args
    argv = remove_ros_args(sys.argv if argv is None else argv)[1:]
    return cmd_play(build_play_parser().parse_args(argv))


if __name__ == "__main__":
    import sys
    sys.exit(main())
