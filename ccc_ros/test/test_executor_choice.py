"""The executor every node process spins (nodes/common.make_executor): rclpy's EventsExecutor by default, the
Python SingleThreadedExecutor on request, a clear error for anything else; and a node spun by the default one
delivers every message to a message-only callback and drains the rest with their info (the planning node's
BSM path). In-process, discovery off."""
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64

from ccc_ros.nodes.common import drain, make_executor
from ccc_ros.nodes.qos import QOS_SENSOR


@pytest.fixture
def ctx(monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    c = rclpy.Context()
    rclpy.init(context=c, args=["executor_test"])
    yield c
    rclpy.shutdown(context=c)


def test_an_unknown_executor_is_a_clear_error(monkeypatch, ctx):
    monkeypatch.setenv("CCC_EXECUTOR", "multi")
    with pytest.raises(ValueError, match=r"CCC_EXECUTOR: 'multi' is not one of events, single"):
        make_executor(context=ctx)


def test_single_selects_the_python_executor(monkeypatch, ctx):
    monkeypatch.setenv("CCC_EXECUTOR", "single")
    ex = make_executor(context=ctx)
    assert isinstance(ex, SingleThreadedExecutor)
    ex.shutdown()


@pytest.mark.parametrize("name", ["events", "single"])
def test_every_message_arrives_through_callback_or_drain(monkeypatch, ctx, name):
    monkeypatch.setenv("CCC_EXECUTOR", name)
    node = rclpy.create_node("executor_probe", context=ctx)
    got = []
    sub = node.create_subscription(Float64, "probe", lambda m: got.append(("callback", m.data)), QOS_SENSOR)
    pub = node.create_publisher(Float64, "probe", QOS_SENSOR)
    ex = make_executor(context=ctx)
    ex.add_node(node)
    for k in range(20):
        pub.publish(Float64(data=float(k)))
        if k % 3 == 0:
            drain(sub, lambda m, info: got.append(("drain", m.data, info["received_timestamp"] > 0)))
        ex.spin_once(timeout_sec=0.2)
    for _ in range(10):
        ex.spin_once(timeout_sec=0.05)
    assert sorted(g[1] for g in got) == [float(k) for k in range(20)]          # none lost, none twice
    assert all(g[2] for g in got if g[0] == "drain") and any(g[0] == "drain" for g in got)
    ex.shutdown()
    node.destroy_node()
