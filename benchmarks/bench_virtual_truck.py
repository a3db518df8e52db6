"""Benchmark of the virtual-truck study (issue 7): wall time per simulated minute with the 11 replayed vehicles of
short_setting_dynamic_part4 in lockstep through the graph (sim with replay + perception + planning + execution +
recorder), per variant, next to the in-process loop (no DDS) on the same scenarios (ratio of the totals).

"wall per sim minute (stepping)" is the sim node's own measure (first step to last); "total" includes process start,
DDS discovery, the replay's GNSS along-road pre-processing, shutdown and reading the bag for the metrics.

Usage: . tools/env.sh && python benchmarks/bench_virtual_truck.py [CSV] [--duration S]
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
DEFAULT_CSV = REPO.parent / "shared" / "data" / "openacc" / "short_setting_dynamic_part4.csv"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("csv", nargs="?", type=Path, default=DEFAULT_CSV)
    ap.add_argument("--duration", type=float, default=60.0, help="sim seconds per run")
    ap.add_argument("--variants", nargs="+", default=["predecessor_only", "ccc_configured", "ccc_perceived"])
    args = ap.parse_args()
    from ccc_ros.network import load_network
    from ccc_studies import virtual_truck as vt
    from ccc_studies.inprocess import run_in_process
    from sim_node.world import ReplayTraffic
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for variant in args.variants:
            scen = vt.build_scenario(args.csv, variant, duration=args.duration)
            sp = tmp / f"{variant}.yaml"
            sp.write_text(yaml.safe_dump(scen, sort_keys=False))
            n_replay = sum(v["kind"] == "replay" for v in scen["vehicles"])
            t0 = time.monotonic()
            summary = vt.run_graph(sp, tmp / variant, vt.variant_links(variant))
            vt.series_from_bag(tmp / variant)
            total = time.monotonic() - t0
            sim_s = args.duration
            rows.append({"variant": variant, "loop": "graph", "replayed": n_replay, "sim_s": sim_s,
                         "wall_per_sim_min_stepping_s": summary["wall_time_s"] / sim_s * 60.0,
                         "wall_per_sim_min_total_s": total / sim_s * 60.0,
                         "realtime_factor": summary["realtime_factor"]})
            print(json.dumps(rows[-1]), flush=True)
        graph_total = {r["variant"]: r["wall_per_sim_min_total_s"] for r in rows}
        for variant in args.variants:               # the same scenarios without DDS (perception mode too)
            net = load_network(tmp / f"{variant}.yaml")
            t0 = time.monotonic()
            ReplayTraffic(net)
            prep = time.monotonic() - t0
            t0 = time.monotonic()
            run_in_process(net, links=vt.variant_links(variant))
            total = time.monotonic() - t0
            per_min = total / args.duration * 60.0
            rows.append({"variant": variant, "loop": "inprocess", "replayed": len(net.vehicles) - 1,
                         "sim_s": args.duration, "wall_per_sim_min_total_s": per_min,
                         "replay_preprocessing_s": prep, "ratio_to_graph_total": per_min / graph_total[variant]})
            print(json.dumps(rows[-1]), flush=True)
    print(f"\n{'variant':18s} {'loop':9s} {'replayed':>8s} {'wall/sim-min stepping':>22s} {'total':>8s} "
          f"{'/ graph':>8s}")
    for r in rows:
        step = r.get("wall_per_sim_min_stepping_s")
        ratio = r.get("ratio_to_graph_total")
        print(f"{r['variant']:18s} {r['loop']:9s} {r['replayed']:8d} "
              f"{(f'{step:.1f} s') if step else '—':>22s} {r['wall_per_sim_min_total_s']:7.1f} s "
              f"{(f'{ratio:.3f}') if ratio else '':>8s}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
