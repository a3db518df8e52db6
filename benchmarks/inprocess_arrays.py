"""Every array of an in-process run, saved from one tree and compared on another (do optimisations keep them?).

    . tools/env.sh && python benchmarks/inprocess_arrays.py save DIR [SCENARIO ...]     # on the tree before
    . tools/env.sh && python benchmarks/inprocess_arrays.py compare DIR [SCENARIO ...]  # on the changed tree

60 s of ``run_in_process`` per scenario (perception_5_4 with links=perception, as its figure runs it): time,
positions, speeds, and per truck the desired position, speed and acceleration, engine torque, gear, fallback
links, guard flags and the V2V link lengths in use. ``compare`` prints the largest difference per scenario and
the arrays that differ; it exits 1 if any differs by more than 1e-9 (or in shape or NaN pattern).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from ccc_ros.network import load_network
from ccc_studies.inprocess import run_in_process

SCENARIOS = ("default", "perception_5_6_cut_in", "chain41", "perception_5_4", "three_trucks")
TOLERANCE = 1e-9
TRUCK_FIELDS = ("desired_position", "desired_speed", "desired_acceleration", "engine_torque", "gear",
                "fallback_links", "guard")


def arrays(name: str, duration: float = 60.0) -> dict[str, np.ndarray]:
    """The run's arrays by name (the V2V link sets as one number a step: sum of lengths x 1000 + count)."""
    kw = dict(links="perception") if name == "perception_5_4" else {}
    r = run_in_process(load_network(f"scenarios/{name}.yaml"), duration=duration, **kw)
    out = {"t": r.t, "s": r.positions, "v": r.speeds, "collision": np.array([float(r.collision)])}
    for i, tr in r.trucks.items():
        for f in TRUCK_FIELDS:
            out[f"{i}_{f}"] = np.asarray(getattr(tr, f), dtype=float)
        out[f"{i}_v2v"] = np.array([sum(x) * 1000 + len(x) for x in tr.v2v_links], dtype=float)
    return out


def compare(saved: dict, now: dict) -> tuple[float, list[str]]:
    """(largest difference, names of the arrays that differ at all)."""
    if set(saved) != set(now):
        return np.inf, sorted(set(saved) ^ set(now))
    worst, differ = 0.0, []
    for k in sorted(saved):
        a, b = np.asarray(saved[k]), np.asarray(now[k])
        if a.shape != b.shape or not np.array_equal(np.isnan(a), np.isnan(b)):
            worst = np.inf
            differ.append(k)
            continue
        d = np.abs(a - b)[~np.isnan(a)]
        m = float(d.max()) if d.size else 0.0
        if m > 0.0:
            differ.append(k)
        worst = max(worst, m)
    return worst, differ


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mode", choices=("save", "compare"))
    ap.add_argument("dir", type=Path)
    ap.add_argument("scenarios", nargs="*", default=list(SCENARIOS))
    args = ap.parse_args()
    args.dir.mkdir(parents=True, exist_ok=True)
    failed = False
    for name in args.scenarios:
        now = arrays(name)
        path = args.dir / f"{name}.npz"
        if args.mode == "save":
            np.savez(path, **now)
            print(f"{name}: {len(now)} arrays saved to {path}")
            continue
        worst, differ = compare(dict(np.load(path)), now)
        failed |= worst > TOLERANCE
        print(f"{name}: max difference {worst:.3g}" + (f" in {', '.join(differ)}" if differ else " (bit-identical)"))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
