"""The chapter-4 offline loop (:mod:`ccc_studies.offline_execution`): chain + planner + execution level + plant."""
import numpy as np
import pytest

from ccc_ros.execution.asmc import TUNED_GAINS
from ccc_studies.offline_execution import run_closed_loop


def test_offline_loop_asmc_beats_benchmark_on_hard_speed_swings():
    times, speeds = [0, 2, 10, 18, 25, 40], [10, 10, 18, 18, 3, 12]

    def head(t):
        return float(np.interp(t, times, speeds))

    b = run_closed_loop(head, 32.0, "benchmark", dt=0.02).summary()
    a = run_closed_loop(head, 32.0, "asmc", gains=TUNED_GAINS, dt=0.02).summary()
    assert not a["collision"] and not b["collision"]
    assert a["tracking_rms_gap_m"] < 0.2 * b["tracking_rms_gap_m"]
    assert a["shift_reversals_within_2s"] == 0 and a["gear_shifts"] > 3
    assert -500.0 <= a["torque_min_nm"] and a["torque_max_nm"] <= 2314.3


def test_offline_loop_settles_the_truck_at_the_range_policy_gap_of_a_constant_head_speed():
    """Head at 10 m/s, the truck 30 m behind on radar alone: it closes to the uniform-flow gap of its range policy
    (2.9) (v_max = 30, h_st = 5, h_go = 35 m) V^-1(10) = h_st + (h_go - h_st) / pi * arccos(1 - 2 v / v_max)
    = 16.755 m, at 10 m/s, on its x_d."""
    from ccc_ros.network import parse_network
    net = parse_network({"range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0}, "vehicles": [
        {"length": 4.5, "profile": {"kind": "constant", "speed": 10.0}},
        {"kind": "truck", "length": 12.0, "initial_gap": 30.0, "initial_speed": 10.0,
         "links": [{"from": 0, "alpha": 0.4, "beta": 0.5, "delay": 0.3}]}]})
    r = run_closed_loop(lambda t: 10.0, 90.0, "asmc", network=net, gains=TUNED_GAINS, with_disturbances=False)
    h_star = 5.0 + 30.0 / np.pi * np.arccos(1.0 - 2.0 * 10.0 / 30.0)
    assert h_star == pytest.approx(16.755, abs=1e-3) and r.gap[0] == pytest.approx(30.0)
    assert r.gap[-1] == pytest.approx(h_star, abs=0.02) and r.v[-1] == pytest.approx(10.0, abs=0.01)
    assert abs(r.s[-1] - r.s_d[-1]) < 0.01 and r.collision is None


def test_offline_loop_needs_a_truck():
    from ccc_ros.network import parse_network
    human = {"length": 4.5, "links": [{"from": 0, "alpha": 0.4, "beta": 0.5, "delay": 0.3}]}
    net = parse_network({"vehicles": [{"length": 4.5, "profile": {"kind": "constant", "speed": 10.0}}, human]})
    with pytest.raises(ValueError, match="network: the offline loop needs a vehicle of kind 'truck'"):
        run_closed_loop(lambda t: 10.0, 1.0, network=net)
    with pytest.raises(ValueError, match="controller: 'pid'"):
        run_closed_loop(lambda t: 10.0, 1.0, "pid")
