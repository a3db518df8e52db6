"""The chapter-4 offline loop (:mod:`ccc_studies.offline_execution`): chain + planner + execution level + plant."""
import numpy as np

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
