"""The execution level through the graph: benchmark (4.6) vs ASMC (4.15)-(4.19) on the default scenario, shortened.

Both runs are the real multi-process graph (`ccc run`, lockstep) on scenarios/default.yaml with its seed, cut to
DURATION s so the pair (run side by side) stays near a minute. The full 300 s numbers are in docs/execution.md
(docs/figures/execution/reproduce.py); here the bound is a robust one for the short run.
"""
from __future__ import annotations

import json

import numpy as np
import pytest

from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.models.truck import TruckParams

from .conftest import REPO, ccc_parallel, unique_domain_id

DURATION = 60.0


def _result(proc, bag) -> tuple[dict, list]:
    assert proc.returncode == 0, proc.stderr[-2000:]
    cmds = [(stamp_s(m.header.stamp), m.engine_torque, int(m.gear), m.controller)
            for _, _, m in read_messages(bag, ["/execution/command"])]
    return json.loads(proc.stdout), sorted(cmds)


def _reversals_within(cmds: list, window: float = 2.0) -> int:
    t = np.array([c[0] for c in cmds])
    gear = np.array([c[2] for c in cmds])
    k = np.flatnonzero(np.diff(gear) != 0) + 1
    return sum(1 for a, b in zip(k, k[1:])
               if np.sign(gear[a] - gear[a - 1]) != np.sign(gear[b] - gear[b - 1]) and t[b] - t[a] < window)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("execution_graph")
    controllers = ("benchmark", "asmc")
    procs = ccc_parallel({c: ("run", str(REPO / "scenarios" / "default.yaml"), "--controller", c, "--duration",
                              str(DURATION), "--bag", str(tmp / c), "--json", "--domain-id", str(unique_domain_id()))
                          for c in controllers}, timeout=300.0)
    return {c: _result(procs[c], tmp / c) for c in controllers}


def test_asmc_tracks_the_plan_far_better_than_the_benchmark(runs):
    bench, asmc = runs["benchmark"][0], runs["asmc"][0]
    for s in (bench, asmc):
        assert s["completed"] and s["collision"] is False and s["duration_s"] >= DURATION - 0.1
    assert asmc["tracking_rms_gap_m"] < bench["tracking_rms_gap_m"] / 3, (asmc, bench)


@pytest.mark.parametrize("controller", ["benchmark", "asmc"])
def test_torque_stays_inside_the_engine_limits_and_no_shift_is_reversed_within_2s(runs, controller):
    summary, cmds = runs[controller]
    p = TruckParams()
    torque = np.array([c[1] for c in cmds])
    assert len(cmds) >= DURATION / 0.02 and {c[3] for c in cmds} <= {controller, "guard"}
    assert p.min_engine_torque - 1e-9 <= torque.min() and torque.max() <= p.max_engine_torque + 1e-9
    assert p.min_engine_torque - 1e-9 <= summary["torque_min_nm"] and summary["torque_max_nm"] <= 2314.3 + 1e-9
    assert summary["gear_shifts"] >= 1                 # the truck really changes gear on this profile
    assert _reversals_within(cmds) == 0
