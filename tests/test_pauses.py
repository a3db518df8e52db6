"""Paused and killed nodes during a cruise with an opening gap (scenarios/cruise_opening_gap.yaml), in lockstep
and in real time: nothing ahead asks the truck to brake, so outside the safety guard's steps the truck never
decelerates harder than the fallback (2 m/s^2) plus 0.3 m/s^2, its brake never gives more than that needs, and
commands never go silent (in real time the plant's own brake hold covers a paused execution node)."""
from __future__ import annotations

import pytest

from ccc_ros.bag.summary import fault_metrics, realtime_deadlines
from ccc_ros.launch.faults import Fault, run_with_fault
from ccc_ros.models.truck import TruckParams

from .conftest import REPO, unique_domain_id

pytestmark = pytest.mark.graph

SCENARIO = REPO / "scenarios" / "cruise_opening_gap.yaml"
FALLBACK = 2.0                     # [m/s^2] execution's and the plant's fallback deceleration
MARGIN = 0.3                       # [m/s^2] the allowance over it
# the brake force that decelerates the truck at FALLBACK + MARGIN with no help from drag, rolling resistance or
# the engine brake: more than any such deceleration needs
BRAKE_BOUND_N = TruckParams().effective_mass * (FALLBACK + MARGIN)
STEP = 0.02


def faulted_run(tmp_path, fault, *args, duration=15.0):
    run_dir = tmp_path / "run"
    code, summary, err = run_with_fault(SCENARIO, run_dir, fault, "--duration", str(duration),
                                        "--domain-id", str(unique_domain_id()), *args)
    return code, summary, err, run_dir


def assert_gentle(run_dir, m=None):
    m = m or fault_metrics(run_dir, run_dir / "stats")
    assert m["collision"] is False and m["guard_steps"] == 0, m
    assert m["max_decel_mps2"] <= FALLBACK + MARGIN, m
    assert m["max_brake_n"] <= BRAKE_BOUND_N, m
    return m


@pytest.mark.parametrize("node,pause,links", [
    ("planning_node", 0.2, "configured"), ("planning_node", 1.0, "configured"), ("planning_node", 5.0, "configured"),
    ("planning_node", 1.0, "perception"), ("perception_node", 1.0, "perception"), ("sim_node", 1.0, "configured"),
])
def test_lockstep_pause_keeps_the_truck_gentle_and_commanded(tmp_path, node, pause, links):
    code, summary, err, run_dir = faulted_run(tmp_path, Fault(node, "stop", 5.0, pause), "--links", links)
    assert code == 0 and summary["completed"], err[-3000:]
    m = assert_gentle(run_dir)
    # lockstep: the sim steps only on a command, so every 20 ms state has one (no gap in sim time) and the bag
    # lost nothing
    assert m["no_command_s"] == pytest.approx(STEP) and m["lost_in_bag"] == {}, m
    if node == "planning_node" and pause >= 1.0:
        # execution answered without a plan (after its 0.5 s wait) and went to its fallback; planning came back
        assert summary["fallback_steps"] > 0 and m["no_plan_s"] > 0.3, (summary["fallback_steps"], m)


def test_realtime_start_up_and_tracking(tmp_path):
    """No brake spike and no throttle the plan does not ask for at start-up; tracking as good as lockstep's."""
    from ccc_ros.bag.reader import read_messages, stamp_s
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


@pytest.mark.parametrize("node", ["planning_node", "perception_node", "sim_node", "execution_node"])
def test_realtime_pause_of_one_node(tmp_path, node):
    code, summary, err, run_dir = faulted_run(tmp_path, Fault(node, "stop", 4.0, 1.0), "--realtime", duration=10.0)
    assert code == 0 and summary["completed"], err[-3000:]
    m = assert_gentle(run_dir)
    plant = realtime_deadlines(run_dir / "stats")["plant"]
    if node == "execution_node":
        # the plant braked on its own after command_timeout_s (0.3 s) without a command, at the fallback rate
        assert plant["n_episodes"] >= 1 and plant["plant_fallback_steps"] >= (1.0 - 0.3) / STEP * 0.8, plant
        exe = summary["realtime"]["execution"]
        # on resume execution answered the newest state, not the 50 that went by while it was frozen
        assert exe["dropped_states"] >= 0.8 * 1.0 / STEP and exe["n_pauses"] >= 1, exe
    else:
        assert m["no_command_s"] <= 0.3 + STEP, m


def test_realtime_without_perception_runs_on_radar_and_configured_links(tmp_path):
    code, summary, err, run_dir = faulted_run(tmp_path, Fault("perception_node", "kill", 3.0), "--realtime",
                                              duration=8.0)
    assert code == 1 and summary["completed"] and "perception_node exited with code -9" in err, err[-3000:]
    assert [d["node"] for d in summary["dead_nodes"]] == ["perception_node"]
    m = assert_gentle(run_dir)
    assert m["no_command_s"] <= 0.3 + STEP, m
