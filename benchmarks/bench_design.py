"""Time per online gain design (planning.design.design_gains): p50 / p99 over link sets and speeds the truck
meets (radar only, + the car 2 ahead, + 2 and 3 ahead; delays 0.1-0.3 s; 12-28 m/s), cold and warm-started.

    python benchmarks/bench_design.py [--repeats N]
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from ccc_ros.planning.design import DesignLink, DesignProblem, design_gains, vprime_at_speed


def problems(rng: np.random.Generator, count: int) -> list[DesignProblem]:
    out = []
    for _ in range(count):
        m = int(rng.integers(1, 4))
        links = [DesignLink(1, float(rng.uniform(0.1, 0.3)), True)]
        links += [DesignLink(n, float(rng.uniform(0.1, 0.3))) for n in range(2, m + 1)]
        out.append(DesignProblem(tuple(links), vprime_at_speed(float(rng.uniform(12, 28)), 30.0, 5.0, 35.0)))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    cold, warm, certified = [], [], 0
    for p in problems(rng, args.repeats):
        t0 = time.perf_counter()
        d = design_gains(p)
        cold.append(time.perf_counter() - t0)
        certified += d.certified
        t0 = time.perf_counter()
        design_gains(p, warm_start=d.gains.vector(p))
        warm.append(time.perf_counter() - t0)
    for name, x in (("cold", cold), ("warm-started", warm)):
        x = np.array(x) * 1000
        print(f"design {name}: p50 {np.percentile(x, 50):.0f} ms, p99 {np.percentile(x, 99):.0f} ms, "
              f"max {x.max():.0f} ms over {len(x)} designs")
    print(f"certified: {certified} of {len(cold)}")


if __name__ == "__main__":
    main()
