"""Import speed of the ROS-free log readers (rows/s) and of the GNSS -> along-road tracker (estimates/s).

    PYTHONPATH=ccc_ros python benchmarks/bench_import.py [--spmd-rows N] [--repeat R]

* SPMD: a generated 19-column BSM CSV (two receivers, 10 transmitters, header row) read whole, and with a trip
  filter that keeps 1/4 of it.
* OpenACC: every file of ../shared/data/openacc - parse only, then the observer case of the last vehicle without
  and (one file, or all with --along-road-all) with the along-road positions (the tracker run per broadcaster).
* Road experiments: every .mat of ../shared/data/ccc-road-experiments, read + observer case of the last vehicle.
Best of R runs is reported, as rows per wall second and per CPU second of this process (the machine is shared:
on a loaded host the CPU figure is the one to compare).
"""
from __future__ import annotations

import argparse
import glob
import os
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "ccc_ros"))

from ccc_ros.io.openacc import openacc_case, read_openacc  # noqa: E402
from ccc_ros.io.road_experiment import read_road_experiment, road_experiment_case  # noqa: E402
from ccc_ros.io.spmd import COLUMNS, GENTIME_EPOCH_UNIX, read_spmd  # noqa: E402

SHARED = os.path.normpath(os.path.join(HERE, "..", "..", "shared", "data"))


CPU = {}


def best(fn, repeat):
    """Best wall time of ``repeat`` runs; the CPU time of that run goes to CPU['last'] (stable on a loaded host)."""
    out, dt = None, float("inf")
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        w, c = time.perf_counter() - t0, time.process_time() - c0
        if w < dt:
            dt, CPU["last"] = w, c
    return out, dt


def write_spmd(path, n):
    t0 = 1350302400.0
    with open(path, "w") as fh:
        fh.write(",".join(COLUMNS) + "\n")
        for i in range(n):
            tx = 100 + i % 10
            t = t0 + 0.1 * (i // 10) + 0.001 * (i % 10)
            g = int(round((t - GENTIME_EPOCH_UNIX) * 1e6))
            fh.write(f"{30 + (i // 1000) % 2},{500 + (i // 5000) % 2},{tx},{g},{tx * 7},{(i // 10) % 128},"
                     f"{int(round((t % 60) * 1000)) % 60000},42.{280000 + i % 9999:07d},-83.{740000 + i % 7777:07d},"
                     f"250.5,12.34,90.125,0.10,0.00,9.81,0.50,5,3276.7,95\n")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--spmd-rows", type=int, default=200_000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--along-road-all", action="store_true",
                    help="time the along-road positions on every OpenACC file (default: short_setting_dynamic_part4)")
    a = ap.parse_args(argv)
    print(f"{'reader':58s} {'rows':>9s} {'wall s':>8s} {'rows/s':>10s} {'rows/cpu-s':>11s}")

    def line(name, rows, dt):
        c = max(CPU.get("last", dt), 1e-9)
        print(f"{name:58s} {rows:9d} {dt:8.3f} {rows / dt:10.0f} {rows / c:11.0f}")

    with tempfile.TemporaryDirectory() as d:
        p = os.path.join(d, "bsm.csv")
        write_spmd(p, a.spmd_rows)
        mb = os.path.getsize(p) / 1e6
        (recs, st), dt = best(lambda: read_spmd(p), a.repeat)
        line(f"SPMD read_spmd ({mb:.0f} MB)", st.rows_read, dt)
        (recs, st), dt = best(lambda: read_spmd(p, rx_device=30, file_id=500), a.repeat)
        line(f"SPMD read_spmd, trip filter (kept {st.rows_ok})", st.rows_read, dt)

    for path in sorted(glob.glob(os.path.join(SHARED, "openacc", "*.csv"))):
        name = os.path.basename(path)
        f, dt = best(lambda: read_openacc(path), a.repeat)
        line(f"OpenACC read  {name}", len(f.time), dt)
        ego = f.present[-1]
        c, dt = best(lambda: openacc_case(f, ego=ego, along_road=False), a.repeat)
        line(f"OpenACC case  ego {ego}, {len(c.meta['broadcasters'])} bsm senders", len(f.time), dt)
        if a.along_road_all or name == "short_setting_dynamic_part4.csv":
            c, dt = best(lambda: openacc_case(f, ego=ego, along_road=True), 1)
            line(f"  + along-road ({len(c.bsm)} gap estimates: {len(c.bsm) / dt:.0f}/s)", len(f.time), dt)

    for path in sorted(glob.glob(os.path.join(SHARED, "ccc-road-experiments", "*.mat"))):
        name = os.path.basename(path)

        def run():
            g = read_road_experiment(path)
            return g, road_experiment_case(g, ego=g.present[-1])
        (g, c), dt = best(run, a.repeat)
        rows = sum(len(v.time) for v in g.vehicles.values())
        line(f"road-exp read+case {name} (vehicle samples)", rows, dt)
    return 0


if __name__ == "__main__":
    sys.exit(main())
