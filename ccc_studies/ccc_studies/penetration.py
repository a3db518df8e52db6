"""``ccc study penetration``: connected trucks penetrating a human chain (dissertation §3.4).

The chain is ``scenarios/chain41_penetration.yaml``: the head on v* + 6 cos(0.18 t) and 40 human drivers (2.8)
that amplify the head's wave into stop-and-go (3.74 at vehicle 40). For each truck count N, followers
``round((k - 1/2) 40 / N)``, k = 1..N, become CCC trucks — spread evenly, centred, so the last vehicle is a human
who drives behind all of them (N = 20 gives the odd positions: the alternation of Fig. 3.4).

Link rule (the gains of the dissertation's case B, Fig. 3.4, for which Theorem 10 certifies the chain): radar on
the predecessor (alpha 0.3, beta 0.5 1/s, delay 0.5 s), V2V to the vehicle two ahead (alpha 0, beta 1, 0.2 s)
and to the vehicle three ahead (alpha 0.25, beta 0.25, 0.2 s), where the chain has them. Every car of the chain
has a radio, so these senders exist wherever the truck is; a truck among them is one too.

Per N it reports the speed amplification max_{t in [100, 200]} |v_i - v*| / 6 of the last vehicle and of each
truck's follower, the smallest gap, the collisions, and plots amplification against penetration.
"""
from __future__ import annotations

import argparse
import copy
import json
import math
import sys
from pathlib import Path

from .sweep import sweep_arguments

# numpy is imported where used, so that `ccc --help` (which adds this parser) does not load it.

SCENARIO = "chain41_penetration.yaml"
TRUCK_LENGTH_M = 12.0
# (link length n, alpha, beta, delay): the case-B gains of Fig. 3.4
TRUCK_LINKS = ((1, 0.3, 0.5, 0.5), (2, 0.0, 1.0, 0.2), (3, 0.25, 0.25, 0.2))
V_STAR, AMPLITUDE = 22.5, 6.0        # the head's profile
WINDOW_S = (100.0, 200.0)            # the steady-state window of the amplification


def truck_positions(n_trucks: int, followers: int = 40) -> list[int]:
    """Vehicle indices of ``n_trucks`` trucks spread evenly among ``followers`` followers (centred)."""
    if not 0 <= n_trucks <= followers:
        raise ValueError(f"--trucks: {n_trucks} must be in 0..{followers}")
    return [int(round((k - 0.5) * followers / n_trucks)) for k in range(1, n_trucks + 1)]


def penetration_scenario(data: dict, n_trucks: int) -> dict:
    """The chain's scenario mapping with ``n_trucks`` of its followers made CCC trucks (the module's rule)."""
    out = copy.deepcopy(data)
    vehicles = out["vehicles"]
    for i in truck_positions(n_trucks, len(vehicles) - 1):
        v = vehicles[i]
        v["kind"] = "truck"
        v["length"] = TRUCK_LENGTH_M
        v["links"] = [{"from": i - n, "alpha": a, "beta": b, "delay": d, "via": "radar" if n == 1 else "v2v"}
                      for n, a, b, d in TRUCK_LINKS if i - n >= 0]
    out["name"] = f"{data.get('name', 'chain')}_{n_trucks}_trucks"
    return out


def amplification(t: np.ndarray, v: np.ndarray, window=WINDOW_S) -> float:
    """max over the window of |v - v*| / amplitude (the §3.4 ratio)."""
    import numpy as np
    late = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
    return float(np.abs(v[late] - V_STAR).max() / AMPLITUDE)


def run_point(scenario: Path, n_trucks: int, duration: float) -> dict:
    """One truck count, in process: the metrics of the module docstring."""
    import numpy as np

    from ccc_ros.network import parse_network, read_scenario
    from ccc_studies.inprocess import run_in_process
    data = penetration_scenario(read_scenario(scenario), n_trucks)
    network = parse_network(data, base_dir=scenario.parent, source=f"{scenario} ({n_trucks} trucks)")
    r = run_in_process(network, duration=duration)
    n = len(network.vehicles)
    gaps = r.positions[:, :-1] - r.lengths[None, :-1] - r.positions[:, 1:]
    trucks = [v.index for v in network.trucks]
    collided = sorted({int(i) + 1 for i in np.nonzero((gaps < 0).any(axis=0))[0]})
    return {"trucks": n_trucks, "penetration": n_trucks / (n - 1), "truck_indices": trucks,
            "amplification_last": amplification(r.t, r.speeds[:, n - 1]),
            "amplification_by_vehicle": [amplification(r.t, r.speeds[:, i]) for i in range(n)],
            "follower_amplification": {str(i): amplification(r.t, r.speeds[:, i + 1]) for i in trucks if i + 1 < n},
            "min_gap_m": float(gaps.min()),
            "min_gap_behind_truck_m": {str(i): float(gaps[:, i - 1].min()) for i in trucks},
            "collision": bool(collided), "collided_followers": collided,
            "min_speed_last_mps": float(r.speeds[r.t >= WINDOW_S[0], n - 1].min())}


def write_report(results: list[dict], out: Path, command: str, failed: list[dict] = ()) -> None:
    """results.json, table.md and the two figures under ``out``; ``failed``: the points that could not be
    computed (:class:`ccc_studies.sweep.SweepOutcome`), named in both."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .sweep import failed_points_markdown
    out.mkdir(parents=True, exist_ok=True)
    (out / "results.json").write_text(json.dumps({"command": command, "results": results,
                                                          "failed_points": list(failed)}, indent=1) + "\n")
    rows = ["| trucks | penetration | trucks at | amplification, vehicle 40 | truck followers' amplification "
            "(min … max) | min gap [m] | collision |", "|---|---|---|---|---|---|---|"]
    for r in results:
        f = list(r["follower_amplification"].values())
        rows.append(f"| {r['trucks']} | {r['penetration']:.3f} | {', '.join(map(str, r['truck_indices'])) or '—'} "
                    f"| {r['amplification_last']:.3f} | "
                    f"{(f'{min(f):.3f} … {max(f):.3f}') if f else '—'} | {r['min_gap_m']:.2f} | "
                    f"{'yes: ' + ', '.join(map(str, r['collided_followers'])) if r['collision'] else 'no'} |")
    missing = failed_points_markdown(failed)
    (out / "table.md").write_text(f"`{command}`\n\n" + "\n".join(rows) + "\n" + (f"\n{missing}" if missing else ""))
    fig, ax = plt.subplots(1, 2, figsize=(11, 4))
    p = [r["penetration"] * 100 for r in results]
    ax[0].plot(p, [r["amplification_last"] for r in results], "o-", label="vehicle 40 (last)")
    ax[0].axhline(1.0, color="k", lw=0.8, ls=":")
    ax[0].set_xlabel("CCC trucks among the 40 followers [%]")
    ax[0].set_ylabel("speed amplification max |v - v*| / 6")
    ax[0].set_title("amplification at the end of the chain")
    ax[0].legend()
    for r in results:
        ax[1].plot(range(len(r["amplification_by_vehicle"])), r["amplification_by_vehicle"], ".-",
                   label=f"{r['trucks']} trucks")
    ax[1].axhline(1.0, color="k", lw=0.8, ls=":")
    ax[1].set_xlabel("vehicle index")
    ax[1].set_ylabel("amplification")
    ax[1].set_title("along the chain")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "amplification.png", dpi=110)
    plt.close(fig)


def penetration(args: argparse.Namespace) -> int:
    """``ccc study penetration``: run every truck count (on a Dask cluster, :mod:`ccc_studies.sweep`) and write
    the report; a truck count that failed is named in it (exit 1)."""
    from ccc_ros.paths import scenario as shipped

    from .sweep import Point, check_sweep_arguments, run_study_sweep
    scenario = args.scenario or shipped(SCENARIO)
    try:
        for n in args.trucks:
            truck_positions(n)
        if not args.duration >= WINDOW_S[1]:
            raise ValueError(f"--duration: {args.duration:g} s ends before the amplification window "
                             f"{WINDOW_S[0]:g}-{WINDOW_S[1]:g} s")
        check_sweep_arguments(args)
    except ValueError as exc:
        print(f"ccc study penetration: {exc}", file=sys.stderr)
        return 2
    command = "ccc study penetration --trucks " + " ".join(map(str, args.trucks)) + \
        (f" --duration {args.duration:g}" if args.duration != WINDOW_S[1] else "")
    counts = sorted(set(args.trucks))
    points = [Point(run_point, (Path(scenario), n, args.duration), {"trucks": n}) for n in counts]
    outcome = run_study_sweep(points, args, "penetration", quiet=args.quiet)
    if outcome is None:
        return 2
    write_report(outcome.completed, args.out, command, outcome.failed)
    print((args.out / "table.md").read_text())
    return 1 if outcome.failed else 0


def add_parser(sub) -> None:
    """Add ``study penetration`` to the ``study`` sub-commands."""
    from . import study_subparsers
    p = study_subparsers(sub).add_parser("penetration", help="CCC trucks spread along the 41-vehicle human chain (section 3.4)",
                        description=__doc__.split("\n\n")[0])
    p.add_argument("--trucks", type=int, nargs="+", default=[0, 1, 5, 10, 20], help="truck counts (0..40)")
    p.add_argument("--duration", type=float, default=WINDOW_S[1], help="sim seconds per run (>= 200)")
    p.add_argument("--scenario", type=Path, default=None, help=f"the human chain (default scenarios/{SCENARIO})")
    sweep_arguments(p)
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--out", type=Path, default=Path("docs") / "studies" / "penetration")
    p.set_defaults(func=penetration)
