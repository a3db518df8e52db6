#!/usr/bin/env python3
"""Execution level in the graph: cost of one ASMC update and the execution loop's period jitter.

1. Cost: one AdaptiveSlidingModeController.update and one full ExecutionLevel.step (controller + shift map +
   split + guard ceiling), in-process, mean / p99 over many calls on realistic inputs.
2. Jitter: `ccc run --realtime --duration 60` (wall-clock pace, 50 Hz states) on the default scenario; the
   execution node records the wall (monotonic) time of every command it publishes, its stamp, the cost of the
   step and the state -> command latency, and writes them to stats/execution_node.json ("timing"). Also the
   lockstep run for comparison (there the period is set by the graph, as fast as it goes).

    . tools/env.sh && python benchmarks/bench_execution_graph.py [--duration 60] [--no-graph]
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "ccc_ros"))

from ccc_ros.execution.asmc import TUNED_GAINS, AdaptiveSlidingModeController  # noqa: E402
from ccc_ros.execution.level import Desired, ExecutionLevel  # noqa: E402


def update_cost(n: int = 20000) -> dict:
    rng = np.random.default_rng(0)
    x = rng.normal(size=(n, 3)).tolist()
    c = AdaptiveSlidingModeController(TUNED_GAINS)
    per = np.empty(n)
    for k in range(n):
        t0 = time.perf_counter()
        c.update(x[k][0], 20.0 + x[k][1], 0.0, 20.0, 0.1 * x[k][2], 0.01, 0.02, axle_torque_limits=(-4e4, 6e3))
        per[k] = time.perf_counter() - t0
    lvl = ExecutionLevel("asmc")
    per_step = np.empty(n)
    for k in range(n):
        t = 0.02 * k
        d = Desired(t, 20.0 * t + 0.1 * x[k][0], 20.0, 0.1 * x[k][2], 0.1 * x[k][2])
        t0 = time.perf_counter()
        lvl.step(t, 20.0 * t, 20.0 + 0.5 * x[k][1], 0.005, d)
        per_step[k] = time.perf_counter() - t0
    return {"asmc_update_us": {"mean": per.mean() * 1e6, "p50": np.percentile(per, 50) * 1e6,
                               "p99": np.percentile(per, 99) * 1e6},
            "execution_level_step_us": {"mean": per_step.mean() * 1e6, "p50": np.percentile(per_step, 50) * 1e6,
                                        "p99": np.percentile(per_step, 99) * 1e6}}


def graph_timing(duration: float, realtime: bool) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "run"
        cmd = [str(ROOT / "ccc"), "run", "--controller", "asmc", "--duration", str(duration), "--bag", str(bag),
               "--json"] + (["--realtime"] if realtime else [])
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=duration * 6 + 120)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            raise SystemExit(f"ccc run failed ({proc.returncode}): {proc.stderr[-1500:]}")
        stats = json.loads((bag / "stats" / "execution_node.json").read_text())
        summary = json.loads(proc.stdout)
    return {"mode": "realtime" if realtime else "lockstep", "wall_s": wall,
            "tracking_rms_gap_m": summary["tracking_rms_gap_m"], **stats.get("timing", {})}


def fmt(q: dict, unit: str) -> str:
    if not q:
        return "n/a"
    return (f"mean {q['mean']:.3f} {unit}, std {q['std']:.3f}, p1 {q['p1']:.3f}, p50 {q['p50']:.3f}, "
            f"p99 {q['p99']:.3f}, max {q['max']:.3f} (n = {q['n']})")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=60.0, help="sim seconds of the graph runs (default 60)")
    ap.add_argument("--no-graph", action="store_true", help="only the in-process cost")
    ap.add_argument("--json", metavar="FILE", help="also write the numbers as JSON")
    args = ap.parse_args(argv)
    out = {"cost": update_cost()}
    c = out["cost"]
    a, s = c["asmc_update_us"], c["execution_level_step_us"]
    print(f"ASMC update: mean {a['mean']:.1f} us, p50 {a['p50']:.1f} us, p99 {a['p99']:.1f} us; "
          f"ExecutionLevel.step: mean {s['mean']:.1f} us, p50 {s['p50']:.1f} us, p99 {s['p99']:.1f} us", flush=True)
    if not args.no_graph:
        for realtime in (True, False):
            r = graph_timing(args.duration, realtime)
            out[r["mode"]] = r
            print(f"graph, {r['mode']}, {r.get('sim_time_s', 0):.1f} s of sim time in {r['wall_s']:.1f} s wall:")
            print(f"  command period (wall):   {fmt(r.get('period_wall_ms', {}), 'ms')}")
            print(f"  command period (stamps): {fmt(r.get('period_stamp_ms', {}), 'ms')}")
            print(f"  step cost in the node:   {fmt(r.get('step_cost_us', {}), 'us')}")
            print(f"  state -> command:        {fmt(r.get('state_to_command_ms', {}), 'ms')}", flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=float) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
