"""The fault matrix of docs/faults.md: every node × SIGKILL / SIGSTOP 0.2 / 1 / 5 s × links mode × clock mode.

Each cell is one ``ccc run scenarios/cruise_opening_gap.yaml --duration 30`` with the fault injected once the
sim has passed 10 s (:mod:`ccc_ros.launch.faults`), measured from its bag by
:func:`ccc_ros.bag.summary.fault_metrics` (outside guard steps). Usage::

    python docs/figures/faults/matrix.py [--clock lockstep,realtime] [--links configured,perception]
                                         [--nodes planning_node,...] [--out docs/figures/faults]
"""
from __future__ import annotations

import argparse
import json
import shutil
import sys
import tempfile
import time
from pathlib import Path

from ccc_ros.bag.summary import fault_metrics, realtime_deadlines
from ccc_ros.launch.faults import Fault, run_with_fault

REPO = Path(__file__).resolve().parents[3]
SCENARIO = REPO / "scenarios" / "cruise_opening_gap.yaml"
NODES = ("sim_node", "planning_node", "execution_node", "perception_node", "recorder_node")
FAULTS = (("kill", 0.0), ("stop", 0.2), ("stop", 1.0), ("stop", 5.0))


def cell(node: str, kind: str, pause: float, links: str, clock: str, work: Path) -> dict:
    run_dir = work / f"{clock}_{links}_{node}_{kind}_{pause:g}"
    args = ["--duration", "30", "--links", links] + (["--realtime"] if clock == "realtime" else [])
    fault = Fault(node, kind, 10.0, pause)
    code, summary, err = run_with_fault(SCENARIO, run_dir, fault, *args)
    row = {"node": node, "fault": fault.label(), "links": links, "clock": clock, "exit": code,
           "dead_nodes": [d["node"] for d in summary.get("dead_nodes", [])],
           "completed": summary.get("completed")}
    if not (run_dir / "metadata.yaml").exists():
        # a SIGKILLed recorder never closed its bag: measure what `ccc bag reindex` recovers, as a user would
        from ccc_ros.launch.graph import find_executable
        import subprocess
        rc = subprocess.run([sys.executable, str(find_executable("ccc_ros", "ccc")), "bag", "reindex", str(run_dir)],
                            capture_output=True, text=True).returncode
        row["reindexed"] = rc == 0
    try:
        row |= fault_metrics(run_dir, run_dir / "stats")
    except Exception as exc:          # a bag that could not be recovered either
        row["bag"] = f"{type(exc).__name__}: {exc}"
    if clock == "realtime":
        rt = realtime_deadlines(run_dir / "stats")
        row["plant_gap_s"] = (rt.get("plant") or {}).get("max_wall_gap_s")
        row["plant_fallback_steps"] = (rt.get("plant") or {}).get("plant_fallback_steps")
    return row


def table(rows: list[dict]) -> str:
    """The matrix as a Markdown table."""
    cols = ("clock", "links", "fault", "exit", "collision", "max decel [m/s²]", "max brake [kN]", "min gap [m]",
            "no plan [s]", "no command [s]", "plant gap [s]", "lost in bag")
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]

    def num(r: dict, key: str, scale: float = 1.0) -> str:
        x = r.get(key)
        return f"{x * scale:.2f}" if isinstance(x, (int, float)) else "–"
    for r in rows:
        lost = r.get("lost_in_bag")
        lost = "none" if lost == {} else (", ".join(f"{t} {n}" for t, n in lost.items()) if lost else
                                          r.get("bag", "–"))
        if r.get("reindexed"):
            lost = f"(after `ccc bag reindex`) {lost}"
        cells = (r["clock"], r["links"], r["fault"], str(r["exit"]), str(r.get("collision", "–")),
                 num(r, "max_decel_mps2"), num(r, "max_brake_n", 1e-3), num(r, "min_gap_m"), num(r, "no_plan_s"),
                 num(r, "no_command_s"), num(r, "plant_gap_s"), lost)
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--clock", default="lockstep,realtime")
    ap.add_argument("--links", default="configured,perception")
    ap.add_argument("--nodes", default=",".join(NODES))
    ap.add_argument("--faults", default="kill,stop", help="fault kinds to run (kill, stop)")
    ap.add_argument("--out", type=Path, default=REPO / "docs" / "figures" / "faults")
    ap.add_argument("--merge", action="store_true",
                    help="replace the same cells in OUT/results.json and keep the others")
    ap.add_argument("--resume", action="store_true", help="with --merge: skip the cells OUT/results.json holds")
    a = ap.parse_args(argv)
    work = Path(tempfile.mkdtemp(prefix="ccc_faults_"))
    kinds = a.faults.split(",")
    plan = [(n, k, p, lk, c) for c in a.clock.split(",") for lk in a.links.split(",")
            for n in a.nodes.split(",") for k, p in FAULTS if k in kinds]
    a.out.mkdir(parents=True, exist_ok=True)
    key = lambda r: (r["clock"], r["links"], r["fault"])
    done = {}
    if a.merge and (a.out / "results.json").exists():
        done = {key(r): r for r in json.loads((a.out / "results.json").read_text())}
    rows = []
    t0 = time.monotonic()
    for i, args in enumerate(plan):
        n, k, p, lk, c = args
        if a.resume and (c, lk, Fault(n, k, 10.0, p).label()) in done:
            continue
        rows.append(cell(*args, work))
        r = rows[-1]
        done[key(r)] = r
        # written after every cell: a long matrix that stops half-way keeps what it measured (--merge --resume)
        (a.out / "results.json").write_text(json.dumps(list(done.values()), indent=1) + "\n")
        print(f"[{i + 1}/{len(plan)} {time.monotonic() - t0:.0f} s] {r['clock']} {r['links']} {r['fault']}: exit {r['exit']}, "
              f"max decel {r.get('max_decel_mps2', float('nan')):.2f}, no command {r.get('no_command_s')}", flush=True)
    rows = list(done.values())
    (a.out / "table.md").write_text(table(rows) + "\n")
    shutil.rmtree(work, ignore_errors=True)
    print(table(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
