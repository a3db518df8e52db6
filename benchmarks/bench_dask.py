"""Benchmark of the study sweeps on Dask: the wall time of one degraded-V2V grid with the local process pool
(``concurrent.futures``, what the studies used before the sweep runner), the local Dask cluster ``ccc study``
starts (``--jobs 2``), and a separate scheduler with 1 and 2 worker processes (``--scheduler``), all on the
same points; ratios to the local pool in one run, and a check that every runner gave the same numbers.

The wall times include each runner's start (pool / local cluster processes, imports in the workers); for the
separate-process clusters the cluster is started before the clock (a cluster across hosts is started once for
many sweeps) and its start time is printed apart.

Usage: . tools/env.sh && python benchmarks/bench_dask.py [--duration S] [--loss ...] [--latency ...]
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=10.0, help="sim seconds per point")
    ap.add_argument("--loss", type=float, nargs="+", default=[0.0, 0.3, 0.6, 0.9])
    ap.add_argument("--latency", type=float, nargs="+", default=[0.0, 0.2, 0.4, 0.6])
    a = ap.parse_args()
    from ccc_studies.degraded_v2v import sweep_points
    from ccc_studies.sweep import run_sweep
    from ccc_studies.sweep_cluster import ProcessCluster
    args = argparse.Namespace(scenarios=[REPO / "scenarios" / "default.yaml"], loss=a.loss, latency=a.latency,
                              duration=a.duration, burst_length=5.0, links=None)
    points = sweep_points(args)
    print(f"{len(points)} points (default.yaml, {a.duration:g} s each), {os.cpu_count()} cores, "
          f"load average {os.getloadavg()[0]:.1f}", flush=True)
    rows, outputs = [], {}

    t0 = time.monotonic()
    with ProcessPoolExecutor(max_workers=2) as pool:
        outputs["local pool, 2 processes"] = list(pool.map(_call, points))
    rows.append(("local pool, 2 processes", time.monotonic() - t0, None))

    t0 = time.monotonic()
    outputs["local Dask cluster, --jobs 2"] = run_sweep(points, jobs=2, quiet=True).results
    rows.append(("local Dask cluster, --jobs 2", time.monotonic() - t0, None))

    for n in (1, 2):
        name = f"scheduler + {n} worker process{'es' if n > 1 else ''}"
        t0 = time.monotonic()
        with ProcessCluster(workers=n) as cluster:
            start = time.monotonic() - t0
            t1 = time.monotonic()
            outputs[name] = run_sweep(points, scheduler=cluster.address, quiet=True).results
            rows.append((name, time.monotonic() - t1, start))

    base = rows[0][1]
    print(f"\n| runner | wall [s] | ratio to the local pool | points/s | cluster start [s] |\n|---|---|---|---|---|")
    for name, wall, start in rows:
        print(f"| {name} | {wall:.1f} | {wall / base:.2f} | {len(points) / wall:.2f} | "
              f"{'—' if start is None else f'{start:.1f}'} |")
    reference = outputs["local pool, 2 processes"]
    same = {name: out == reference for name, out in outputs.items()}
    print("\nsame numbers as the local pool: " + ", ".join(f"{k}: {v}" for k, v in same.items()))
    print(f"load average after: {os.getloadavg()[0]:.1f}")
    return 0 if all(same.values()) else 1


def _call(point):
    return point.fn(*point.args)


if __name__ == "__main__":
    sys.exit(main())
