"""``ccc study degraded-v2v``: loss (Bernoulli and bursty) x latency sweeps of the truck loop (issue 4).

Each grid point runs the in-process loop (:mod:`ccc_studies.inprocess`: the same planner, guard and execution
objects as the nodes, without DDS; with ``--links perception`` the perception pipeline fills the V2V links,
as in the graph's perception mode) and reports the truck's min gap, tracking error, speed amplification,
time with V2V links dropped (perception mode: also while no perceived sender fills a link) and guard time; a
markdown table, results.json and heatmaps are written. The points run on a Dask cluster, local or given
(:mod:`ccc_studies.sweep`); a point that failed is named under the table and in results.json.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import sys
from pathlib import Path

from .sweep import sweep_arguments

# numpy, the network loader and the in-process loop (scipy) are imported where used, so that `ccc --help` does
# not load them.

METRICS = (("min_gap_m", "min gap [m]"), ("tracking_rms_gap_m", "tracking RMS [m]"),
           ("speed_amplification", "speed amplification"), ("time_in_fallback_s", "time with links dropped [s]"))


def _point(job):
    from ccc_ros.network import load_network

    from .inprocess import run_in_process
    scenario, model, loss, latency, duration, burst, links = job
    net = load_network(scenario)
    channel = dataclasses.replace(net.channel, model=model, loss=loss, latency=latency,
                                  burst_length=burst if model == "gilbert_elliott" else 1.0)
    net = dataclasses.replace(net, channel=channel)
    res = run_in_process(net, duration=duration, links=links)
    out = {"scenario": Path(scenario).stem, "links": links or "scenario", "model": model, "loss": loss,
           "latency": latency, **res.metrics()}
    if "perception_assignments" in res.extra:
        out["perception_assignments"] = res.extra["perception_assignments"]
    return out


def add_parser(sub) -> None:
    """Add ``study`` with ``degraded-v2v``."""
    p = sub.add_parser("study", help="parameter studies of the truck loop")
    ssub = p.add_subparsers(dest="study", required=True)
    d = ssub.add_parser("degraded-v2v", help="loss x latency sweep, Bernoulli and bursty loss")
    d.add_argument("scenarios", nargs="*", type=Path, default=None,
                   help="scenario YAMLs (default: the shipped default.yaml and chain41.yaml)")
    d.add_argument("--loss", type=float, nargs="+", default=[0.0, 0.3, 0.6, 0.9])
    d.add_argument("--latency", type=float, nargs="+", default=[0.0, 0.2, 0.4, 0.6])
    d.add_argument("--burst-length", type=float, default=5.0, help="mean burst length of the bursty model")
    d.add_argument("--duration", type=float, default=120.0, help="sim seconds per point")
    d.add_argument("--links", choices=("configured", "perception"), default=None,
                   help="V2V links as configured, or chosen and sized by perception (default: the scenario's)")
    sweep_arguments(d)
    # Under the current directory: from a checkout's root this is the committed study's folder.
    d.add_argument("--out", type=Path, default=Path("docs") / "studies" / "degraded_v2v")
    d.set_defaults(func=degraded_v2v)


def degraded_v2v(args: argparse.Namespace) -> int:
    """Run the sweep, write table, JSON and heatmaps."""
    from ccc_ros.network import NetworkError, load_network
    from ccc_ros.paths import scenario as shipped_scenario

    from .sweep import check_sweep_arguments, failed_points_markdown, run_study_sweep
    if not args.scenarios:
        args.scenarios = [shipped_scenario("default"), shipped_scenario("chain41")]
    for s in args.scenarios:
        try:
            load_network(s)
        except NetworkError as exc:
            print(f"ccc study: {exc}", file=sys.stderr)
            return 2
    bad = [x for x in args.loss if not 0 <= x < 1] + [x for x in args.latency if x < 0]
    if bad:
        print(f"ccc study: loss must be in [0, 1) and latency >= 0, got {bad}", file=sys.stderr)
        return 2
    try:
        if not args.duration > 0:
            raise ValueError(f"--duration: {args.duration:g} s must be > 0")
        check_sweep_arguments(args)
    except ValueError as exc:
        print(f"ccc study: {exc}", file=sys.stderr)
        return 2
    outcome = run_study_sweep(sweep_points(args), args, "degraded-v2v")
    if outcome is None:
        return 2
    rows = outcome.completed
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "results.json").write_text(json.dumps({"results": rows, "failed_points": outcome.failed}, indent=1))
    lines = ["| scenario | loss model | loss | latency [s] | collision | min gap [m] | tracking RMS [m] | "
             "speed ampl. | links dropped [s] | guard [s] |", "|" + "---|" * 10]
    for r in rows:
        name = f"{r['scenario']} ({r['links']})" if args.links else r["scenario"]
        lines.append(f"| {name} | {r['model']} | {r['loss']:.1f} | {r['latency']:.1f} | "
                     f"{'YES' if r['collision'] else 'no'} | {r['min_gap_m']:.2f} | {r['tracking_rms_gap_m']:.3f} | "
                     f"{r['speed_amplification']:.3f} | {r['time_in_fallback_s']:.1f} | {r['guard_time_s']:.1f} |")
    failed = failed_points_markdown(outcome.failed)
    table = "\n".join(lines) + "\n" + (f"\n{failed}" if failed else "")
    (args.out / "table.md").write_text(table)
    _heatmaps(rows, args)
    print(table, end="")
    collisions = [r for r in rows if r["collision"]]
    print(f"\n{len(rows)} runs, {len(collisions)} with a collision, {len(outcome.failed)} failed; "
          f"written to {args.out}")
    # a sweep measures: a collision at a grid point is a result in the table, not a failure of the study; a
    # point that could not be computed is one
    return 1 if outcome.failed else 0


def sweep_points(args: argparse.Namespace) -> list:
    """The grid (scenario x loss model x loss x latency) as sweep points, in the table's order."""
    from .sweep import Point
    points = []
    for s in args.scenarios:
        for m in ("bernoulli", "gilbert_elliott"):
            for loss in args.loss:
                for lat in args.latency:
                    job = (str(s), m, loss, lat, args.duration, args.burst_length, args.links)
                    points.append(Point(_point, (job,), {"scenario": Path(s).stem, "model": m, "loss": loss,
                                                         "latency": lat}))
    return points


def _heatmaps(rows, args) -> None:
    import matplotlib
    import numpy as np
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    for scen in sorted({r["scenario"] for r in rows}):
        fig, axes = plt.subplots(2, len(METRICS), figsize=(4.2 * len(METRICS), 7), constrained_layout=True)
        for row, model in enumerate(("bernoulli", "gilbert_elliott")):
            sel = {(r["loss"], r["latency"]): r for r in rows if r["scenario"] == scen and r["model"] == model}
            for col, (key, label) in enumerate(METRICS):
                # a failed point is a blank cell (it is named under the table)
                grid = np.array([[sel[(lo, la)][key] if (lo, la) in sel else np.nan
                                  for la in args.latency] for lo in args.loss], dtype=float)
                ax = axes[row, col]
                im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")
                ax.set_xticks(range(len(args.latency)), [f"{x:.1f}" for x in args.latency])
                ax.set_yticks(range(len(args.loss)), [f"{x:.0%}" for x in args.loss])
                ax.set_xlabel("latency [s]")
                ax.set_ylabel("loss")
                ax.set_title(f"{label}\n{model.replace('_', '-')}", fontsize=9)
                for (a, b), v in np.ndenumerate(grid):
                    if np.isfinite(v):
                        ax.text(b, a, f"{v:.2g}", ha="center", va="center", color="w", fontsize=8)
                fig.colorbar(im, ax=ax, shrink=0.8)
        links = f", links: {args.links}" if args.links else ""
        fig.suptitle(f"degraded V2V — {scen} ({args.duration:.0f} s per run, bursts of {args.burst_length:g}{links})")
        fig.savefig(args.out / f"heatmap_{scen}.png", dpi=110)
        plt.close(fig)
