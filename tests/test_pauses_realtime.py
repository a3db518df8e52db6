"""Real time (what a truck runs): start-up, tracking with late plans, a stall of each node, perception's death."""
from __future__ import annotations

import pytest

from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.bag.summary import realtime_deadlines
from ccc_ros.launch.faults import Fault

from .pauses import STEP, assert_gentle, faulted_run

pytestmark = pytest.mark.graph


def test_realtime_start_up_and_tracking(tmp_path):
    """No brake spike and no throttle the plan does not ask for at start-up; tracking as good as lockstep's."""
    code, summary, err, run_dir = faulted_run(tmp_path, None, "--realtime", duration=12.0)
    assert code == 0 and summary["completed"], err[-3000:]
    m = assert_gentle(run_dir)
    cmds = sorted(((stamp_s(c.header.stamp), c) for _, _, c in read_messages(run_dir, ["/execution/command"])),
                  key=lambda x: x[0])
    first = cmds[0][1]
    assert first.controller in ("hold", "asmc") and first.brake_force == 0.0 and not first.fallback
    # a cruise behind an opening gap: the plan never asks to brake, so neither does any command
    assert m["max_brake_n"] == 0.0
    # lockstep tracks this scenario to < 0.01 m; the issue asks for at most 3x lockstep (0.03 m) while the graph
    # meets its deadlines (the plant had the command for its state at nearly every step). A machine so loaded
    # that the plant often held an older command tracks worse, but nowhere near the 0.46 m of a truck that used
    # a one-step-old plan as if it were current
    plant = summary["realtime"]["plant"]
    bound = 0.03 if plant["late_command_steps"] <= 0.01 * 12.0 / STEP else 0.15
    assert summary["tracking_rms_gap_m"] <= bound and summary["fallback_steps"] == 0, (summary, plant)
    rt = summary["realtime"]["execution"]
    # every command used a plan younger than the stale limit, carried to the state's time
    assert rt["plan_age_ms"]["max"] <= 300.0 and rt["fallback_steps"] == 0, rt


def test_realtime_stall_of_each_node(tmp_path):
    faults = [Fault("planning_node", "stop", 2.0, 1.0), Fault("perception_node", "stop", 4.0, 1.0),
              Fault("sim_node", "stop", 6.0, 1.0), Fault("execution_node", "stop", 8.0, 1.0)]
    code, summary, err, run_dir = faulted_run(tmp_path, faults, "--realtime", duration=11.0)
    assert code == 0 and summary["completed"], err[-3000:]
    assert_gentle(run_dir)
    plant = realtime_deadlines(run_dir / "stats")["plant"]
    # the frozen execution node: the plant braked on its own after command_timeout_s (0.3 s) without a command;
    # the sim's own 1 s stall did not count as a command gap
    assert plant["n_episodes"] >= 1 and plant["plant_fallback_steps"] >= (1.0 - 0.3) / STEP * 0.8, plant
    exe = summary["realtime"]["execution"]
    # on resume execution answered the newest state, not the 50 that went by while it was frozen
    assert exe["dropped_states"] >= 0.8 * 1.0 / STEP and exe["n_pauses"] >= 1, exe
    # the planning stall: execution fell back after 0.3 s without a plan and tracked again once it was back
    assert exe["fallback_steps"] > 0


def test_realtime_without_perception_runs_on_radar_and_configured_links(tmp_path):
    code, summary, err, run_dir = faulted_run(tmp_path, Fault("perception_node", "kill", 3.0), "--realtime",
                                              duration=8.0)
    assert code == 1 and summary["completed"] and "perception_node exited with code -9" in err, err[-3000:]
    assert [d["node"] for d in summary["dead_nodes"]] == ["perception_node"]
    m = assert_gentle(run_dir)
    assert m["no_command_s"] <= 0.3 + STEP, m
