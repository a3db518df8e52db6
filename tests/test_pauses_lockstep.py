"""Stalled nodes (SIGSTOP, SIGCONT later) during a lockstep cruise: the truck stays gentle and commanded."""
from __future__ import annotations

import pytest

from ccc_ros.launch.faults import Fault

from .pauses import STEP, assert_gentle, faulted_run

pytestmark = pytest.mark.graph


def test_stalls_of_planning_perception_and_the_sim_in_configured_mode(tmp_path):
    faults = [Fault("planning_node", "stop", 3.0, 0.2), Fault("perception_node", "stop", 5.0, 1.0),
              Fault("sim_node", "stop", 7.0, 1.0), Fault("planning_node", "stop", 9.0, 1.0),
              Fault("planning_node", "stop", 11.0, 5.0)]
    code, summary, err, run_dir = faulted_run(tmp_path, faults, duration=16.0)
    assert code == 0 and summary["completed"], err[-3000:]
    m = assert_gentle(run_dir)
    # lockstep: the sim steps only on a command, so every 20 ms state has one (no gap in sim time) and the bag
    # lost nothing
    assert m["no_command_s"] == pytest.approx(STEP) and m["lost_in_bag"] == {}, m
    # execution answered without a plan (after its 0.5 s wait) and went to its fallback; planning came back
    assert summary["fallback_steps"] > 0 and m["no_plan_s"] > 0.3, (summary["fallback_steps"], m)


def test_stalls_of_planning_and_perception_in_perception_mode(tmp_path):
    faults = [Fault("planning_node", "stop", 3.0, 1.0), Fault("perception_node", "stop", 6.0, 1.0)]
    code, summary, err, run_dir = faulted_run(tmp_path, faults, "--links", "perception", duration=10.0)
    assert code == 0 and summary["completed"], err[-3000:]
    m = assert_gentle(run_dir)
    assert m["no_command_s"] == pytest.approx(STEP) and m["lost_in_bag"] == {}, m
