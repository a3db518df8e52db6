"""Benchmark of many trucks in one graph: the 41-vehicle chain of ``ccc study penetration`` with N CCC trucks
(default 20), through the graph with ``--processes one`` and ``--processes truck`` and in process.

Prints, per mode: the real-time factor (sim time / wall time; goals: >= 1x through the graph on 2 cores, >= 20x in
process), the CPU time per control step per truck (all processes of the run together, from the children's
rusage; the in-process loop's own CPU), and the resident memory of each truck's process (sampled from /proc
while the run goes; truck mode only: one process per truck).

Usage: . tools/env.sh && python benchmarks/bench_trucks.py [--trucks 20] [--duration 200] [--modes one truck inprocess]
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
STEP_S = 0.02


def scenario_file(trucks: int, folder: Path) -> Path:
    from ccc_ros.network import read_scenario
    from ccc_studies.penetration import penetration_scenario
    base = REPO / "scenarios" / "chain41_penetration.yaml"
    data = penetration_scenario(read_scenario(base), trucks)
    for v in data["vehicles"]:          # relative paths of the shipped file stay valid from the temp folder
        prof = v.get("profile") or {}
        if "path" in prof:
            prof["path"] = str((base.parent / prof["path"]).resolve())
    path = folder / f"chain41_{trucks}_trucks.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _rss_sampler(run_dir: Path, stop: threading.Event, peak: dict) -> None:
    """Peak VmRSS [MiB] of every process of the run whose command line names ``run_dir`` (its params files)."""
    while not stop.is_set():
        for pid in os.listdir("/proc"):
            if not pid.isdigit():
                continue
            try:
                cmd = open(f"/proc/{pid}/cmdline", "rb").read().replace(b"\0", b" ").decode(errors="replace")
                if str(run_dir) not in cmd or "graph_process" not in cmd and "_node" not in cmd:
                    continue
                rss = next(int(line.split()[1]) for line in open(f"/proc/{pid}/status") if line.startswith("VmRSS"))
            except (OSError, StopIteration, ValueError):
                continue
            words = cmd.split()
            spaces = [w.split("@", 1)[1] for w in words if "@truck_" in w]
            key = spaces[0] if spaces else Path(words[1] if words[0].endswith("python3") else words[0]).name
            peak[key] = max(peak.get(key, 0.0), rss / 1024.0)
        stop.wait(0.5)


def graph_run(scenario: Path, duration: float, processes: str, trucks: int) -> dict:
    from ccc_ros.launch.graph import find_executable
    run_dir = Path(tempfile.mkdtemp(prefix=f"bench_trucks_{processes}_"))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    stop, peak = threading.Event(), {}
    sampler = threading.Thread(target=_rss_sampler, args=(run_dir, stop, peak), daemon=True)
    sampler.start()
    t0 = time.monotonic()
    proc = subprocess.run([sys.executable, str(find_executable("ccc_ros", "ccc")), "run", str(scenario), "--bag",
                           str(run_dir / "run"), "--duration", str(duration), "--processes", processes, "--json",
                           "--quiet", "--allow-unstable"], capture_output=True, text=True)
    wall = time.monotonic() - t0
    stop.set()
    sampler.join()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"ccc run --processes {processes} failed ({proc.returncode}):\n{proc.stderr[-3000:]}")
    summary = json.loads(proc.stdout)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    steps = duration / STEP_S
    truck_rss = {k: v for k, v in peak.items() if k.startswith("truck_")}
    return {"mode": f"graph --processes {processes}", "realtime_factor": summary.get("realtime_factor"),
            "wall_s": wall, "cpu_s": cpu, "cpu_per_step_per_truck_ms": 1e3 * cpu / (steps * trucks),
            "truck_process_rss_mib": (min(truck_rss.values()), max(truck_rss.values())) if truck_rss else None,
            "process_rss_mib": dict(sorted(peak.items())), "exact": summary.get("lockstep", {}).get("exact")}


def inprocess_run(scenario: Path, duration: float, trucks: int) -> dict:
    from ccc_ros.network import load_network
    from ccc_studies.inprocess import run_in_process
    network = load_network(scenario)
    c0, t0 = time.process_time(), time.monotonic()
    run_in_process(network, duration=duration)
    cpu, wall = time.process_time() - c0, time.monotonic() - t0
    return {"mode": "in process", "realtime_factor": duration / wall, "wall_s": wall, "cpu_s": cpu,
            "cpu_per_step_per_truck_ms": 1e3 * cpu / (duration / STEP_S * trucks),
            "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--trucks", type=int, default=20)
    ap.add_argument("--duration", type=float, default=200.0)
    ap.add_argument("--modes", nargs="+", choices=("one", "truck", "inprocess"), default=["one", "truck", "inprocess"])
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args()
    folder = Path(tempfile.mkdtemp(prefix="bench_trucks_"))
    scenario = scenario_file(args.trucks, folder)
    results = []
    for mode in args.modes:
        r = inprocess_run(scenario, args.duration, args.trucks) if mode == "inprocess" else \
            graph_run(scenario, args.duration, mode, args.trucks)
        results.append(r)
        goal = 20.0 if mode == "inprocess" else 1.0
        print(f"{r['mode']:<24} {args.trucks} trucks, {args.duration:g} s: x{r['realtime_factor']:.3f} real time "
              f"(goal >= {goal:g}x: {r['realtime_factor'] / goal:.3f} of it), wall {r['wall_s']:.1f} s, "
              f"CPU {r['cpu_per_step_per_truck_ms']:.3f} ms per step per truck"
              + (f", truck process RSS {r['truck_process_rss_mib'][0]:.0f}..{r['truck_process_rss_mib'][1]:.0f} MiB"
                 if r.get("truck_process_rss_mib") else ""), flush=True)
    if args.json:
        args.json.write_text(json.dumps({"trucks": args.trucks, "duration_s": args.duration, "results": results},
                                        indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
