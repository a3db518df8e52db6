"""``ccc design nonlinear``: the chapter-3 diagram of Fig. 3.2 for a network file.

    ccc design nonlinear NETWORK.yaml --vary K --out DIR [--d-h 15 25] [--v-amp 6] [--mark B=1,1] ...

writes DIR/nonlinear_diagram.png and DIR/nonlinear_diagram.json: the plant-stable region of Theorem 8 (LMIs
3.13-3.14 over D_h), the L-infinity string-stable region of Theorem 10 (Taylor approximation A.4, amplitude
v_amp), the eventual-string-stable region of Theorem 11 (3.22-3.23 over D_h) and the dashed linear boundaries
(plant: roots of 2.23's denominator; string: sup |G_n,0| at h*). ``--feasible`` adds the feasible regions
(Definition 6) of the marked points as DIR/feasible_regions.png and in the JSON.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

# numpy and the analysis modules are imported inside the command, so that `ccc --help` does not load them.


def _mark(text: str) -> tuple[str, tuple[float, float]]:
    try:
        label, rest = text.split("=", 1)
        beta, alpha = (float(x) for x in rest.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--mark {text!r}: expected LABEL=BETA,ALPHA (e.g. B=1,1)") from None
    return label, (beta, alpha)


def add_nonlinear_parser(design_subparsers) -> None:
    """Add ``nonlinear`` (Fig. 3.2: Theorems 8, 10, 11) to the sub-commands of ``ccc design``."""
    p = design_subparsers.add_parser("nonlinear", help="nonlinear stability diagram (ch. 3, Fig. 3.2 style)",
                                     description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("network", help="network YAML (range_policy, vehicles, links, h_star)")
    p.add_argument("--vary", type=int, required=True, metavar="K",
                   help="vary the gains of the links of length K of the CCC vehicles (kind ccc/truck)")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument("--d-h", type=float, nargs=2, default=(15.0, 25.0), metavar=("LO", "HI"),
                   help="operating domain D_h [m] (3.2) (default 15 25, as in 3.24)")
    p.add_argument("--d-v", type=float, nargs=2, default=(0.0, 30.0), metavar=("LO", "HI"),
                   help="operating domain D_v [m/s] (3.2), for --feasible (default 0 30)")
    p.add_argument("--h-star", type=float, default=None, help="equilibrium gap [m] (default: the file's h_star)")
    p.add_argument("--v-amp", type=float, default=6.0, help="disturbance amplitude [m/s] for Theorem 10 (3.18)")
    p.add_argument("--beta-range", type=float, nargs=2, default=(-1.0, 2.0), metavar=("LO", "HI"))
    p.add_argument("--alpha-range", type=float, nargs=2, default=(-1.0, 3.0), metavar=("LO", "HI"))
    p.add_argument("--points", type=int, nargs="+", default=[21], metavar="N",
                   help="grid per axis for the linear/Taylor/Thm 11 fields (N or N_beta N_alpha; default 21)")
    p.add_argument("--lmi-points", type=int, nargs="+", default=[13], metavar="N",
                   help="grid per axis for the Theorem 8 LMIs (default 13; ~0.3 s per solve)")
    p.add_argument("--lmi-grid", type=int, default=5, help="grid points per nonlinear link on D_h (default 5)")
    p.add_argument("--solver", default="CLARABEL", choices=["CLARABEL", "SCS"], help="SDP solver")
    p.add_argument("--no-lmi", action="store_true", help="skip Theorem 8 (regions then need the LMI mask)")
    p.add_argument("--mark", type=_mark, action="append", default=[], metavar="LABEL=BETA,ALPHA",
                   help="mark and report a gain point (repeatable)")
    p.add_argument("--feasible", action="store_true",
                   help="feasible regions (Definition 6) of the marked points on a 11 x 13 (h, v) grid")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run_nonlinear)


def _pair(values, name):
    from ..network import NetworkError
    pts = list(values) * 2 if len(values) == 1 else list(values[:2])
    if min(pts) < 2:
        raise NetworkError(f"{name}: {pts} must be >= 2")
    return pts


def run_nonlinear(args) -> int:
    """Write the Fig. 3.2 DIR/nonlinear_diagram.png/.json (and feasible_regions.png with --feasible)."""
    from ..analysis.feasible_region import feasible_region
    from ..analysis.nonlinear_diagram import (nonlinear_diagram, plot_feasible, point_verdicts, with_link_gains,
                                             write_outputs)
    import numpy as np

    from ..network import NetworkError, load_network

    try:
        net = load_network(args.network)
        h_star = args.h_star if args.h_star is not None else net.h_star
        if h_star is None:
            raise NetworkError(f"{args.network}: h_star: missing (or give --h-star)")
        if args.vary < 1 or not any(veh.index - lk.source == args.vary for veh in net.vehicles
                                    if veh.kind in ("ccc", "truck") for lk in veh.links):
            raise NetworkError(f"{args.network}: vehicles: no CCC vehicle (kind 'ccc' or 'truck') has a link of "
                               f"length {args.vary}")
        if not args.d_h[0] < args.d_h[1] or not args.d_v[0] < args.d_v[1]:
            raise NetworkError(f"--d-h {args.d_h} / --d-v {args.d_v}: need LO < HI")
        nb, na = _pair(args.points, "--points")
        lb, la = _pair(args.lmi_points, "--lmi-points")
    except NetworkError as exc:
        print(f"ccc design nonlinear: error: {exc}", file=sys.stderr)
        return 2
    betas, alphas = np.linspace(*args.beta_range, nb), np.linspace(*args.alpha_range, na)
    d = nonlinear_diagram(net, args.vary, betas, alphas, d_h=tuple(args.d_h), h_star=h_star, v_amp=args.v_amp,
                          lmi_betas=np.linspace(*args.beta_range, lb), lmi_alphas=np.linspace(*args.alpha_range, la),
                          lmi=not args.no_lmi, lmi_kwargs={"n_grid": args.lmi_grid, "solver": args.solver},
                          progress=not args.no_progress)
    points = dict(args.mark)
    extra = {"network": args.network, "vary": args.vary}
    if args.feasible and points:
        regions = {}
        for label, (b, a) in points.items():
            tested = with_link_gains(net, args.vary, a, b)
            # the first CCC vehicle with such a link: the vehicles ahead start in the uniform flow (Thm 8 setting)
            i = min(v.index for v in tested.vehicles if v.kind in ("ccc", "truck")
                    and any(v.index - lk.source == args.vary for lk in v.links))
            regions[label] = feasible_region(tested, tuple(args.d_h), tuple(args.d_v), n_h=11, n_v=13,
                                             h_star=h_star, vehicle=i, duration=60.0,
                                             progress=not args.no_progress)
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        plot_feasible(regions, out / "feasible_regions.png")
        extra["feasible_regions"] = {k: r.as_dict() for k, r in regions.items()}
    pdata = {k: point_verdicts(net, args.vary, b, a, d_h=tuple(args.d_h), h_star=h_star, v_amp=args.v_amp,
                               lmi_kwargs={"n_grid": args.lmi_grid, "solver": args.solver})
             for k, (b, a) in points.items()}
    png, js = write_outputs(d, args.out, points, extra, pdata)
    summary = {"png": str(png), "json": str(js), "timings_s": d.timings, "points": pdata}
    print(json.dumps(summary, indent=1))
    return 0
