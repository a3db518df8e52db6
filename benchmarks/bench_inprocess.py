"""Real-time factor of the in-process loop (ccc_studies.inprocess.run_in_process), run from the repo root:

    . tools/env.sh && python benchmarks/bench_inprocess.py [--duration 120] [--repeat 3]

For each scenario it times the whole loop (the world and every truck's stack: planner, execution, guard)
and, in the same run as the baseline, the world alone (the same chain, channel and BSMs, each truck holding
one constant command): the ratio says how much the trucks' software costs on top of simulating the road, a
figure that a loaded machine changes less than the absolute one. Best of ``--repeat`` runs each.
"""
from __future__ import annotations

import argparse
import time

from ccc_ros.launch.graph import CONTROL_STEP_S
from ccc_ros.network import load_network
from ccc_studies.inprocess import run_in_process
from sim_node.world import World

SCENARIOS = (("default", 100.0), ("chain41", 50.0))     # (scenario, the real-time factor it should reach)


def world_alone(network, duration: float) -> None:
    """The world of the in-process loop stepped without stacks: every truck on a constant command."""
    world = World(network, step=CONTROL_STEP_S)
    world.sense_initial()
    for _ in range(int(round(duration / CONTROL_STEP_S))):
        for i in world.truck_indices:
            world.apply_command(300.0, 10, 0.0, truck=i)
        world.advance()


def best_of(fn, repeat: int) -> tuple[float, float]:
    """(wall, CPU) seconds of the fastest of ``repeat`` runs: on a shared machine the process's CPU time is
    what the loop costs; the wall time includes waiting for the cores."""
    times = []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        times.append((time.perf_counter() - t0, time.process_time() - c0))
    return min(times, key=lambda tc: tc[1])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=120.0, help="sim time per run [s]")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    d = args.duration
    print(f"in-process loop, {d:g} s of sim time, best of {args.repeat}")
    print(f"{'scenario':<10} {'loop wall/CPU [s]':>18} {'x real time (CPU)':>18} {'goal':>5} "
          f"{'world alone CPU [s]':>20} {'x real time':>12} {'loop / world':>13}")
    for name, goal in SCENARIOS:
        net = load_network(f"scenarios/{name}.yaml")
        w_loop, c_loop = best_of(lambda: run_in_process(net, duration=d), args.repeat)
        _, c_world = best_of(lambda: world_alone(net, d), args.repeat)
        print(f"{name:<10} {w_loop:8.3f} / {c_loop:7.3f} {d / c_loop:18.1f} {goal:5.0f} {c_world:20.3f} "
              f"{d / c_world:12.1f} {c_loop / c_world:13.2f}")


if __name__ == "__main__":
    main()
