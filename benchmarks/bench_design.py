"""Time per online gain design (planning.design.design_gains) and the planner's CPU share with redesigns.

Designs: p50 / p99 over link sets and speeds the truck meets (radar only, + the car 2 ahead, + 2 and 3 ahead;
delays 0.1-0.3 s; 12-28 m/s), cold and warm-started, as CPU time of this process and as wall time (the two
differ by what the other processes on the machine take; the load average is printed). The first design of a
process (imports, caches) is timed apart.

Planner share: a :class:`~ccc_ros.planning.gain_schedule.GainSchedule` stepped at 10 Hz for ``--seconds`` of
simulated time while the link set changes every ``--change-s`` seconds (a slot fills or empties, a delay
drifts): CPU seconds of its update() and certificate() calls per simulated second.

With ``--baseline REV`` the design module of git revision REV is timed on the same problems in the same run
(cold designs, CPU time) and the ratio printed.

    python benchmarks/bench_design.py [--repeats N] [--seconds S] [--change-s S] [--baseline REV]
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from ccc_ros.planning.design import DesignLink, DesignProblem, design_gains, vprime_at_speed
from ccc_ros.planning.gain_schedule import GainSchedule
from ccc_ros.planning.planner import PlannerLink

RANGE_POLICY = (30.0, 5.0, 35.0)


def problems(rng: np.random.Generator, count: int) -> list[DesignProblem]:
    out = []
    for _ in range(count):
        m = int(rng.integers(1, 4))
        links = [DesignLink(1, float(rng.uniform(0.1, 0.3)), True)]
        links += [DesignLink(n, float(rng.uniform(0.1, 0.3))) for n in range(2, m + 1)]
        out.append(DesignProblem(tuple(links), vprime_at_speed(float(rng.uniform(12, 28)), *RANGE_POLICY)))
    return out


def timed(fn):
    c, w = time.process_time(), time.perf_counter()
    out = fn()
    return out, time.process_time() - c, time.perf_counter() - w


def percentiles(name: str, x: list[float]) -> str:
    x = np.array(x) * 1000
    return (f"{name}: p50 {np.percentile(x, 50):.1f} ms, p99 {np.percentile(x, 99):.1f} ms, "
            f"max {x.max():.1f} ms over {len(x)} designs")


def schedule_share(seconds: float, change_s: float, rng: np.random.Generator) -> dict:
    """CPU seconds per simulated second of a 10 Hz gain schedule whose link set changes every change_s."""
    sch = GainSchedule({0: (0.4, 0.2), 1: (0.0, 0.4), 2: (0.0, 0.4)}, (0.4, 0.5), RANGE_POLICY)
    dt = 0.1
    cpu = 0.0
    links = None
    for k in range(int(round(seconds / dt))):
        t = k * dt
        if k % int(round(change_s / dt)) == 0:
            sources = [int(s) for s in rng.choice([-2, 7, 8], size=2)]
            delays = rng.uniform(0.1, 0.3, size=3)
            links = [PlannerLink(-1, 0.4, 0.2, float(delays[0]), 1, 0.0)] + \
                [PlannerLink(s, 0.0, 0.4, float(d), n, 10.0) for s, d, n in zip(sources, delays[1:], (2, 3))]
        speed = 20.0 + 3.0 * np.sin(0.05 * t)
        c = time.process_time()
        sch.update(t, links, {}, speed)
        if k % 10 == 0:
            sch.certificate(t)
        cpu += time.process_time() - c
    return {"cpu_share": cpu / seconds, "designs": sch.designs, "switches": sch.switches,
            "design_p99_ms": float(np.percentile(np.array(sch.design_times) * 1000, 99)) if sch.design_times
            else 0.0}


def baseline_module(rev: str):
    """planning/design.py of git revision ``rev``, imported as a module of the installed package (its relative
    imports resolve against today's analysis modules)."""
    src = subprocess.run(["git", "-C", str(Path(__file__).resolve().parent), "show",
                          f"{rev}:ccc_ros/ccc_ros/planning/design.py"], capture_output=True, text=True, check=True).stdout
    path = Path(tempfile.mkdtemp()) / "design_baseline.py"
    path.write_text(src)
    name = "ccc_ros.planning._design_baseline"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[name] = mod
    spec.loader.exec_module(mod)
    return mod


def cold_cpu_of(mod, ps: list[DesignProblem]) -> list[float]:
    """CPU time of a cold design of every problem with design module ``mod`` (after one warm-up design)."""
    own = [mod.DesignProblem(tuple(mod.DesignLink(lk.link_length, lk.delay, lk.radar) for lk in p.links), p.vprime)
           for p in ps]
    mod.design_gains(own[0])
    return [timed(lambda: mod.design_gains(p))[1] for p in own]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=30)
    ap.add_argument("--seconds", type=float, default=300.0)
    ap.add_argument("--change-s", type=float, default=5.0)
    ap.add_argument("--baseline", help="git revision whose design module to time on the same problems")
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    ps = problems(rng, args.repeats)
    _, first_cpu, first_wall = timed(lambda: design_gains(ps[0]))
    print(f"first design of the process: {first_cpu * 1000:.0f} ms CPU, {first_wall * 1000:.0f} ms wall")
    cold_cpu, cold_wall, warm_cpu, warm_wall, certified = [], [], [], [], 0
    for p in ps:
        d, c, w = timed(lambda: design_gains(p))
        cold_cpu.append(c)
        cold_wall.append(w)
        certified += d.certified
        _, c, w = timed(lambda: design_gains(p, warm_start=d.gains.vector(p)))
        warm_cpu.append(c)
        warm_wall.append(w)
    for name, x in (("design cold, CPU", cold_cpu), ("design cold, wall", cold_wall),
                    ("design warm-started, CPU", warm_cpu), ("design warm-started, wall", warm_wall)):
        print(percentiles(name, x))
    print(f"certified: {certified} of {len(ps)}")
    s = schedule_share(args.seconds, args.change_s, rng)
    print(f"planner gain schedule at 10 Hz, link set changing every {args.change_s:g} s over {args.seconds:g} s: "
          f"{100 * s['cpu_share']:.2f} % of one core ({s['designs']} designs, {s['switches']} switches, "
          f"design p99 {s['design_p99_ms']:.1f} ms)")
    if args.baseline:
        base = cold_cpu_of(baseline_module(args.baseline), ps)
        print(percentiles(f"baseline {args.baseline} cold, CPU", base))
        print(f"ratio baseline / now (cold, CPU): p50 {np.percentile(base, 50) / np.percentile(cold_cpu, 50):.1f}x, "
              f"p99 {np.percentile(base, 99) / np.percentile(cold_cpu, 99):.1f}x")
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
