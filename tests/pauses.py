"""What the pause tests share: the cruise scenario, a faulted ``ccc run`` and the 'gentle truck' check.

In scenarios/cruise_opening_gap.yaml nothing ahead asks the truck to brake, so outside the safety guard's steps
the truck must never decelerate harder than the fallback (2 m/s^2) plus 0.3 m/s^2, nor command more brake than
that deceleration needs."""
from __future__ import annotations

from ccc_ros.bag.summary import fault_metrics
from ccc_ros.launch.faults import run_with_fault
from ccc_ros.models.truck import TruckParams

from .conftest import REPO, unique_domain_id

SCENARIO = REPO / "scenarios" / "cruise_opening_gap.yaml"
FALLBACK = 2.0                     # [m/s^2] execution's and the plant's fallback deceleration
MARGIN = 0.3                       # [m/s^2] the allowance over it
# the brake force that decelerates the truck at FALLBACK + MARGIN with no help from drag, rolling resistance or
# the engine brake: more than any such deceleration needs
BRAKE_BOUND_N = TruckParams().effective_mass * (FALLBACK + MARGIN)
STEP = 0.02


def faulted_run(tmp_path, faults, *args, duration=15.0):
    """``ccc run`` of the cruise with ``faults`` injected; (exit code, summary, stderr, run folder)."""
    run_dir = tmp_path / "run"
    code, summary, err = run_with_fault(SCENARIO, run_dir, faults, "--duration", str(duration),
                                        "--domain-id", str(unique_domain_id()), *args)
    return code, summary, err, run_dir


def assert_gentle(run_dir) -> dict:
    """No collision, no guard step, deceleration and brake within the fallback's; the metrics."""
    m = fault_metrics(run_dir, run_dir / "stats")
    assert m["collision"] is False and m["guard_steps"] == 0, m
    assert m["max_decel_mps2"] <= FALLBACK + MARGIN, m
    assert m["max_brake_n"] <= BRAKE_BOUND_N, m
    return m
