"""graph_process: several of the graph's nodes in one OS process, spun by one executor (manual composition).

``graph_process NODE[@NAMESPACE] ... --ros-args --params-file FILE ...`` creates each named node (in its
namespace) and spins them together until the sim among them is done, Ctrl-C or SIGTERM. ``ccc run --processes
truck`` starts one per truck (its perception, planning and execution nodes), ``--processes one`` one for the whole
graph; each node still reads its own ``--params-file``, keyed by its fully qualified name, so a node behaves the
same in its own process and beside others. Lockstep results do not depend on the placement: what a node waits
for is the same messages.
"""
from __future__ import annotations

import importlib
import sys

# The node classes by executable name (what ``ros2 run`` would start), imported only when asked for: the sim
# lives in the sim_node package, which depends on this one.
COMPONENTS = {"sim_node": "sim_node.node:SimNode",
              "recorder_node": "ccc_ros.nodes.recorder_node:RecorderNode",
              "foxglove_node": "ccc_ros.nodes.foxglove_node:FoxgloveNode",
              "perception_node": "ccc_ros.nodes.perception_node:PerceptionNode",
              "planning_node": "ccc_ros.nodes.planning_node:PlanningNode",
              "execution_node": "ccc_ros.nodes.execution_node:ExecutionNode"}
# after the sim is done the nodes beside it spin this long, so its last messages reach them (and the bag)
DRAIN_S = 1.0


def component(name: str):
    """The node class of executable ``name``."""
    if name not in COMPONENTS:
        raise ValueError(f"graph_process: unknown node {name!r} (known: {', '.join(COMPONENTS)})")
    module, cls = COMPONENTS[name].split(":")
    return getattr(importlib.import_module(module), cls)


def parse_specs(argv: list[str]) -> list[tuple[str, str]]:
    """``NODE[@NAMESPACE]`` words → (node, namespace) pairs, checked."""
    specs = []
    for word in argv:
        node, _, ns = word.partition("@")
        component(node)
        if ns and not ns.replace("_", "").isalnum():
            raise ValueError(f"graph_process: namespace {ns!r} of {node} must be a plain name (letters, digits, _)")
        specs.append((node, ns))
    if not specs:
        raise ValueError("graph_process: name at least one node (NODE[@NAMESPACE])")
    if len(set(specs)) != len(specs):
        raise ValueError(f"graph_process: a node is named twice in {argv}")
    return specs


def main(args=None) -> int:
    """Entry point (see the module docstring)."""
    from rclpy.utilities import remove_ros_args

    from .common import run_nodes
    argv = list(sys.argv if args is None else args)
    try:
        specs = parse_specs(remove_ros_args(argv)[1:])
    except ValueError as exc:
        print(exc, file=sys.stderr)
        return 2
    factories = []
    for node, ns in specs:
        cls = component(node)
        factories.append((lambda cls=cls, ns=ns: cls(namespace=ns)) if ns else cls)
    return run_nodes(factories, argv, drain_s=DRAIN_S)


if __name__ == "__main__":
    sys.exit(main())
