"""Small shared pieces of the node shells: time stamps, diagnostics, stats, executors, main() (the topic contract:
:mod:`ccc_ros.topics`, its rclpy QoS profiles: :mod:`ccc_ros.nodes.qos`)."""
from __future__ import annotations

import json
import math
import os
import signal
import sys
import threading
import time
from collections import Counter
from typing import Callable

import rclpy
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.task import Future
from rclpy.qos import ReliabilityPolicy

def to_time(t: float) -> Time:
    """builtin_interfaces/Time of ``t`` seconds (rounded to the nanosecond)."""
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def from_time(stamp: Time) -> float:
    """Seconds of a builtin_interfaces/Time."""
    return stamp.sec + stamp.nanosec * 1e-9


def same_stamp(a: Time, b: Time) -> bool:
    """True when two stamps name the same instant."""
    return a.sec == b.sec and a.nanosec == b.nanosec


def diagnostic(node: Node, stamp: Time, level: int, message: str, values: dict) -> DiagnosticArray:
    """A DiagnosticArray with one status named after the node."""
    status = DiagnosticStatus(level=bytes([level]), name=node.get_fully_qualified_name(), message=message,
                              hardware_id="ccc",
                              values=[KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()])
    return DiagnosticArray(header=_header(stamp), status=[status])


def _fmt(value) -> str:
    if isinstance(value, float):
        return "nan" if math.isnan(value) else f"{value:.6g}"
    return str(value)


def _header(stamp: Time):
    from std_msgs.msg import Header
    return Header(stamp=stamp)


def stamp_ns(stamp: Time) -> int:
    """Integer nanoseconds of a builtin_interfaces/Time (a key that names one step exactly)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


HOP_TRACE_ENV = "CCC_HOP_TRACE"


class HopTrace:
    """Wall-clock marks of the lockstep messages a node handles, for the hop-by-hop table of
    ``benchmarks/bench_graph.py``: per event name, (header stamp [ns], CLOCK_MONOTONIC [ns]) pairs.

    On only when the environment has ``CCC_HOP_TRACE=1`` (a mark then costs one list append); CLOCK_MONOTONIC is
    one clock for every process of the machine, so the marks of different nodes subtract. Written once, at exit,
    next to the node's stats file (``<stats>.hops.json``).
    """

    def __init__(self, stats_path: str) -> None:
        self.path = f"{stats_path[:-5] if stats_path.endswith('.json') else stats_path}.hops.json" \
            if stats_path and os.environ.get(HOP_TRACE_ENV) == "1" else ""
        self.marks: dict[str, list] = {}
        self.cpu: list[float] = []       # this process's CPU time [s] at the first and the newest mark

    def mark(self, event: str, stamp: Time) -> None:
        if self.path:
            self.mark_ns(event, stamp_ns(stamp))

    def mark_ns(self, event: str, stamp: int) -> None:
        if self.path:
            self.marks.setdefault(event, []).append((stamp, time.monotonic_ns()))
            self.cpu[1:] = [time.process_time()] if self.cpu else []
            if not self.cpu:
                self.cpu.append(time.process_time())

    def write(self) -> None:
        if self.path:
            with open(self.path, "w") as fh:
                json.dump({**self.marks, "cpu_s": self.cpu}, fh)


STATS_FLUSH_S = 1.0   # [s] of wall time between two writes of a node's stats file while it runs


class TopicStats:
    """Per-topic counts of messages a node published and received, written to a JSON file every
    STATS_FLUSH_S while the node runs and at exit."""

    def __init__(self, node_name: str, path: str) -> None:
        self.node_name = node_name
        self.path = path
        self.published: Counter = Counter()
        self.received: Counter = Counter()
        self.extra: dict = {}
        self.extra_fn: Callable[[], dict] | None = None
        self.hops = HopTrace(path)

    def write(self) -> None:
        """Write the counts (atomically) when a stats file was asked for."""
        if not self.path:
            return
        tmp = f"{self.path}.tmp"
        with open(tmp, "w") as fh:
            extra = {**self.extra, **(self.extra_fn() if self.extra_fn else {})}
            json.dump({"node": self.node_name, "published": dict(self.published),
                       "received": dict(self.received), **extra}, fh, indent=1)
        os.replace(tmp, self.path)


def drain(subscription, callback) -> int:
    """Hand every message already waiting in ``subscription``'s reader to ``callback(msg, info)``.

    An rclpy executor takes one message per subscription per wait; a node that computes on one topic (the
    state) while another floods in (BSMs of many senders, faster than real time in lockstep) falls behind on
    the flood. Draining before each step keeps every delivered message in the step, as the design assumes.
    """
    n = 0
    with subscription.handle:
        while True:
            got = subscription.handle.take_message(subscription.msg_type, subscription.raw)
            if got is None:
                return n
            callback(got[0], got[1])
            n += 1


class MatchedGate:
    """Open once a publisher has matched its expected subscribers; stays open afterwards.

    A restarted node's publisher is discovered by each subscriber on its own schedule; in lockstep the sim
    can run seconds of sim time on the commands it already hears while the recorder has not matched the new
    publisher yet, and those messages are lost from the bag. A node holds its output until the gate opens.
    """

    def __init__(self, publisher, expected: int) -> None:
        if expected < 0:
            raise ValueError(f"parameter min_subscribers: {expected} must be >= 0")
        self.publisher = publisher
        self.expected = int(expected)
        self.is_open = self.expected == 0

    def ready(self) -> bool:
        if not self.is_open:
            self.is_open = self.publisher.get_subscription_count() >= self.expected
        return self.is_open


def parse_topic_counts(where: str, items: list[str]) -> dict[str, int]:
    """``["/topic=2", ...]`` → {"/topic": 2} (how many subscribers a publisher waits for); ValueError naming
    ``where`` and the item otherwise."""
    out = {}
    for item in items:
        if not item:
            continue
        topic, _, count = item.partition("=")
        if not topic or not count.isdigit():
            raise ValueError(f"{where}: {item!r} must look like '/topic=N'")
        out[topic] = int(count)
    return out


EXECUTORS = ("events", "single")


def make_executor(context=None):
    """The executor every node process spins: rclpy's C++ EventsExecutor by default, the pure-Python
    SingleThreadedExecutor with ``CCC_EXECUTOR=single``.

    Measured on the default scenario, 60 s lockstep, 2 cores: the whole graph took 92 s of CPU and 55 s of
    wall time with the SingleThreadedExecutor, 46 s and 33 s with the EventsExecutor, with an identical
    summary (same plan, same commands). Its one limitation that matters here: it cannot call a subscription
    callback that takes the message info (rclpy 7.1.5 raises SystemError), so callbacks take the message only
    (planning reads its BSMs, with their info, only through :func:`drain`).
    """
    name = os.environ.get("CCC_EXECUTOR", "events")
    if name not in EXECUTORS:
        raise ValueError(f"CCC_EXECUTOR: {name!r} is not one of {', '.join(EXECUTORS)}")
    if name == "single":
        return SingleThreadedExecutor(context=context)
    from rclpy.experimental import EventsExecutor
    return EventsExecutor(context=context)


SPIN_SLICE_S = 0.1    # [s] of wall time the executor runs callbacks before run_nodes looks at its nodes again


def spin_slice(executor, timeout_sec: float = SPIN_SLICE_S) -> None:
    """Run the executor's callbacks for ``timeout_sec`` of wall time.

    One call serves every event of the slice: rclpy's EventsExecutor.spin_once returns after each single
    callback and pays its set-up again on the next call, which in lockstep (one message chain per step) is on
    every hop; a two-process ping-pong round trip takes about 0.8 ms spun that way and 0.3 ms in slices
    (benchmarks/bench_graph.py measures the trip as the nodes spin).
    """
    executor.spin_until_future_complete(Future(), timeout_sec=timeout_sec)


def run_node(factory: Callable[[], Node], args=None) -> int:
    """One node in its own process: :func:`run_nodes` of one factory."""
    return run_nodes([factory], args)


def run_nodes(factories: list[Callable[[], Node]], args=None, drain_s: float = 0.0) -> int:
    """init → create the nodes → spin them in one executor until one of them is done, Ctrl-C / SIGTERM or
    external shutdown → write stats → the first non-zero exit code (else 0).

    A node may set ``node.done = True`` to end the spin and ``node.exit_code`` for the process result. When
    several nodes share the process (``ccc run --processes truck|one``), the others spin on for ``drain_s``
    after one is done, so that what it published last reaches them (the recorder among them).

    In the main thread SIGINT and SIGTERM only ask the loop to stop after the callback that runs: rclpy's own
    handlers shut the context down at once, so a callback caught mid-way died on "publisher's context is
    invalid" or a KeyboardInterrupt, and Ctrl-C of ``ccc run`` left a FATAL traceback in the node's log.
    """
    stop = []
    own_signals = threading.current_thread() is threading.main_thread()
    rclpy.init(args=args if args is not None else sys.argv,
               signal_handler_options=SignalHandlerOptions.NO if own_signals else SignalHandlerOptions.ALL)
    previous = {}
    if own_signals:
        for sig in (signal.SIGINT, signal.SIGTERM):
            previous[sig] = signal.signal(sig, lambda signum, frame: stop.append(signum))
    nodes: list[Node] = []
    code = 0
    try:
        for factory in factories:
            nodes.append(factory())
        executor = make_executor()
        for node in nodes:
            executor.add_node(node)
        flushed = time.monotonic()
        done_at = None
        while rclpy.ok() and not stop:
            if done_at is None and any(getattr(n, "done", False) for n in nodes):
                done_at = time.monotonic()
            if done_at is not None and time.monotonic() - done_at >= drain_s:
                break
            spin_slice(executor)
            if time.monotonic() - flushed >= STATS_FLUSH_S:
                # a node that is SIGKILLed never reaches the write below: its counts up to the last second stay
                for node in nodes:
                    if getattr(node, "stats", None) is not None:
                        node.stats.write()
                flushed = time.monotonic()
        code = next((c for c in (int(getattr(n, "exit_code", 0)) for n in nodes) if c), 0)
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        for node in nodes:
            _take_pending_inputs(node)
        for node in nodes:
            if getattr(node, "stats", None) is not None:
                node.stats.write()
                node.stats.hops.write()
        for node in nodes:
            _deliver_what_was_published(node)
        for node in nodes:
            node.destroy_node()
        if rclpy.ok():
            rclpy.try_shutdown()
    return code


def _take_pending_inputs(node: Node) -> None:
    """Let a node take what still waits in the readers it drains only at its next state (``take_pending_inputs``).

    The sim publishes a step's BSMs and radar behind its state, and planning and perception take them at the
    following state; after the last state there is none, so without this the last step's BSMs were delivered
    but never taken (and the run's "every BSM sent is heard by every subscriber" count came up short).
    """
    take = getattr(node, "take_pending_inputs", None)
    if take is None:
        return
    try:
        take()
    except Exception:          # a context already shut down (external shutdown): the readers are gone
        return


def _deliver_what_was_published(node: Node, timeout_s: float = 1.0) -> None:
    """Wait (at most ``timeout_s`` in all) until every reliable publisher's samples are acknowledged: a node
    destroyed right after its last publish could take that message with it (a Ctrl-C test saw the bag hold
    479 of the sim's 480 /sim/truth messages; the recorder is stopped last and still listening)."""
    deadline = time.monotonic() + timeout_s
    for pub in list(node.publishers):
        left = deadline - time.monotonic()
        if left <= 0:
            return
        if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
            try:
                pub.wait_for_all_acked(Duration(seconds=left))
            except Exception:          # a context already shut down (external shutdown): nothing to wait for
                return
