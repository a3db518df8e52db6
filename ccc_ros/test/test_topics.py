"""The topic contract (ccc_ros.topics): a truck's topics are relative names resolved in ``truck_<index>``, the
global ones absolute; recorded topics map back to their truck, today's un-namespaced ones to the single truck."""
from __future__ import annotations

import subprocess
import sys

import pytest

from ccc_ros import topics
from ccc_ros.topics import TruckTopic, parse_truck_topic, publisher_qos, truck_namespace, truck_topic


def test_truck_names_and_their_parse_back():
    assert truck_namespace(3) == "truck_3"
    assert truck_topic(3, topics.BSM) == truck_topic("truck_3", topics.BSM) == truck_topic("/truck_3", "v2x/bsm") \
        == "/truck_3/v2x/bsm"
    assert truck_topic(None, topics.STATE) == topics.TOPIC_STATE == "/vehicle/state"
    for k in (0, 3, 12):
        for name in topics.TRUCK_TOPICS:
            assert parse_truck_topic(truck_topic(k, name)) == TruckTopic(k, name)
    # a bag recorded before namespaces: its topics are the single truck's
    assert parse_truck_topic("/v2x/bsm") == TruckTopic(None, "v2x/bsm")
    assert parse_truck_topic("/execution/command") == TruckTopic(None, "execution/command")
    for other in ("/clock", "/sim/truth", "/diagnostics", "/rosout", "/truck_x/v2x/bsm", "/truck_03/v2x/bsm",
                  "/fleet/truck_3/v2x/bsm", "/v2x/bsm_raw"):
        assert parse_truck_topic(other) is None, other


@pytest.mark.parametrize("call, match", [
    (lambda: truck_namespace(-1), "truck index: -1"), (lambda: truck_namespace(True), "truck index: True"),
    (lambda: truck_topic(1, "/v2x/bsm"), "truck topic: '/v2x/bsm'"),
    (lambda: truck_topic("lorry_1", "v2x/bsm"), "truck namespace: 'lorry_1'")])
def test_bad_names_are_refused_naming_the_value(call, match):
    with pytest.raises(ValueError, match=match):
        call()


def test_the_offered_qos_is_the_contracts_in_every_namespace():
    assert publisher_qos("/v2x/bsm") == publisher_qos("/truck_7/v2x/bsm") == topics.SPEC_BSM
    assert (topics.SPEC_BSM.reliability, topics.SPEC_BSM.depth) == ("best_effort", 200)    # a radio drops
    assert publisher_qos("/truck_7/vehicle/state").reliability == "reliable"
    assert publisher_qos("/clock") == topics.SPEC_CLOCK and publisher_qos("/rosout") is None


def test_the_contract_loads_without_rclpy():
    code = "import sys, ccc_ros.topics, ccc_ros.lockstep; sys.exit('rclpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code]).returncode == 0


def test_truck_nodes_land_in_their_namespace_and_without_one_on_todays_names():
    import rclpy

    from ccc_ros.nodes.execution_node import ExecutionNode
    from ccc_ros.nodes.perception_node import PerceptionNode
    from ccc_ros.nodes.planning_node import PlanningNode

    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["ns", "--ros-args", "-p", "fit_in_worker:=false"])
    made = []
    try:
        for ns in ("truck_3", None):
            prefix = "/truck_3" if ns else ""
            kw = {"namespace": ns} if ns else {}
            planning = PlanningNode(context=ctx, **kw)
            execution = ExecutionNode(context=ctx, **kw)
            perception = PerceptionNode(context=ctx, **kw)
            made += [planning, execution, perception]
            assert {s.topic_name for s in planning.subscriptions} == {f"{prefix}/radar/lead", f"{prefix}/vehicle/state"}
            assert [s.topic_name for s in planning._bsm_reader.subscriptions] == [f"{prefix}/v2x/bsm"]
            assert planning.pub.topic_name == f"{prefix}/planning/desired"
            assert {p.topic_name for p in execution.publishers} >= {f"{prefix}/execution/command", "/diagnostics"}
            assert {s.topic_name for s in execution.subscriptions} == {
                f"{prefix}/radar/lead", f"{prefix}/planning/desired", f"{prefix}/vehicle/state"}
            assert perception.pub.topic_name == f"{prefix}/perception/links"
            # the stats files count by the resolved name, the name the bag records
            assert execution.topic_names[topics.COMMAND] == f"{prefix}/execution/command"
            assert perception.topic_names[topics.DIAGNOSTICS] == "/diagnostics"
    finally:
        for node in made:
            node.destroy_node()
        rclpy.shutdown(context=ctx)
