"""``ccc design``: planning-level stability analysis of a network file (chapter 2).

    ccc design diagram NETWORK.yaml --vary K --out DIR     stability diagram of the CCC links of length K
    ccc design check NETWORK.yaml [--bode FILE.png]       plant / string stability verdict as JSON
    ccc design critical-delay NETWORK.yaml [--xi XI]      anchor points (2.63) and xi_cr (2.64) of M1
    ccc design vanishing-delay NETWORK.yaml --vary K      V2V delay at which the string-stable domain vanishes
"""
from __future__ import annotations

import argparse
import json
import sys

# numpy and the analysis modules are imported inside each command, so that `ccc --help` does not load them.


def add_parser(subparsers) -> None:
    """Add the ``design`` sub-command and its sub-sub-commands to the ``ccc`` parser."""
    p = subparsers.add_parser("design", help="stability analysis and gain design (chapter 2)",
                              description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="design_command", required=True)

    d = sub.add_parser("diagram", help="stability diagram in the (beta, alpha) plane (Fig. 2.6 style)")
    d.add_argument("--h-star", type=float, default=None, metavar="H",
                   help="equilibrium gap h* [m] (overrides the file's h_star)")
    d.add_argument("network", help="network YAML (range_policy, vehicles, links, h_star)")
    d.add_argument("--vary", type=int, required=True, metavar="K",
                   help="vary the gains of the links of length K of the CCC vehicles (kind ccc/truck)")
    d.add_argument("--out", required=True, metavar="DIR", help="output folder for diagram.png and diagram.json")
    d.add_argument("--beta-range", type=float, nargs=2, default=(-1.0, 3.0), metavar=("LO", "HI"),
                   help="beta axis [1/s] (default -1 3)")
    d.add_argument("--alpha-range", type=float, nargs=2, default=(-1.5, 4.5), metavar=("LO", "HI"),
                   help="alpha axis [1/s] (default -1.5 4.5)")
    d.add_argument("--points", type=int, nargs="+", default=[200], metavar="N",
                   help="grid points per axis (one value, or n_beta n_alpha; default 200)")
    d.add_argument("--omega-points", type=int, default=300, help="frequencies of the string scan (default 300)")
    d.add_argument("--theorem6", action="store_true",
                   help="also shade the infinite-chain attenuation domain of Theorem 6 (2.42)")
    d.add_argument("--trace", choices=("auto", "yes", "no"), default="auto",
                   help="trace every w_cr branch of the string boundary numerically (2.36) (auto: only when "
                        "the network is not a motif M1/Mn with closed forms)")
    d.add_argument("--no-progress", action="store_true", help="no progress bar")
    d.set_defaults(func=run_diagram)

    c = sub.add_parser("check", help="plant and string stability of the network (Theorems 3 and 4)")
    c.add_argument("--h-star", type=float, default=None, metavar="H",
                   help="equilibrium gap h* [m] (overrides the file's h_star)")
    c.add_argument("network", help="network YAML")
    c.add_argument("--vehicle", type=int, default=None, help="judge G_i,0 of this vehicle (default: the tail)")
    c.add_argument("--bode", metavar="FILE.png", help="plot |G_n,0(jw)| and every |G_i,0(jw)|")
    c.set_defaults(func=run_check)

    k = sub.add_parser("critical-delay", help="anchor points (2.63) and critical delay (2.64) of motif M1")
    k.add_argument("--h-star", type=float, default=None, metavar="H",
                   help="equilibrium gap h* [m] (overrides the file's h_star)")
    k.add_argument("network", help="network YAML (V'(h*) of the tail vehicle; xi of its predecessor link)")
    k.add_argument("--xi", type=float, default=None, help="delay xi [s] (default: the tail's predecessor link)")
    k.set_defaults(func=run_critical_delay)

    v = sub.add_parser("vanishing-delay", help="V2V delay sigma at which the string-stable domain of the links of "
                                               "length K vanishes (Fig. 2.9 / 2.11 table)")
    v.add_argument("--h-star", type=float, default=None, metavar="H",
                   help="equilibrium gap h* [m] (overrides the file's h_star)")
    v.add_argument("network", help="network YAML (a motif such as docs/figures/analysis/networks/m2.yaml)")
    v.add_argument("--vary", type=int, required=True, metavar="K",
                   help="search the gains of the links of length K of the CCC vehicles (kind ccc/truck)")
    v.add_argument("--delay-range", type=float, nargs=2, default=(0.2, 0.8), metavar=("LO", "HI"),
                   help="bisection bracket [s]: the domain must exist at LO and not at HI (default 0.2 0.8)")
    v.add_argument("--beta-range", type=float, nargs=2, default=(-1.0, 4.0), metavar=("LO", "HI"),
                   help="beta box [1/s] of the gain search (default -1 4)")
    v.add_argument("--alpha-range", type=float, nargs=2, default=(0.0, 8.0), metavar=("LO", "HI"),
                   help="alpha box [1/s] of the gain search (default 0 8: alpha >= 0)")
    v.add_argument("--points", type=int, default=41, help="grid points per axis of the gain search (default 41)")
    v.add_argument("--tol", type=float, default=2e-3, help="bisection tolerance [s] (default 0.002)")
    v.set_defaults(func=run_vanishing_delay)

    try:  # chapter-3 sub-command, maintained in its own module
        from .design_nonlinear import add_nonlinear_parser
    except ImportError:
        add_nonlinear_parser = None
    if add_nonlinear_parser is not None:
        add_nonlinear_parser(sub)


def _fail(exc: Exception) -> int:
    print(f"ccc design: error: {exc}", file=sys.stderr)
    return 2


def run_diagram(args) -> int:
    """``ccc design diagram``: write DIR/diagram.png and DIR/diagram.json."""
    from ..network import NetworkError
    from ..analysis.diagram import compute_diagram, write_diagram
    from ..analysis.linear_network import LinearNetwork, load_design_network

    try:
        net = load_design_network(args.network, args.h_star)
        lin = LinearNetwork.from_network(net)
        rows = lin.ccc_links(args.vary)
        if args.vary < 1:
            raise NetworkError(f"--vary: {args.vary} must be a link length >= 1")
        if rows.size == 0:
            raise NetworkError(f"{args.network}: vehicles: no CCC vehicle (kind 'ccc' or 'truck') has a link of "
                               f"length {args.vary} (from vehicle i-{args.vary})")
        pts = args.points * 2 if len(args.points) == 1 else args.points[:2]
        if min(pts) < 3:
            raise NetworkError(f"--points: {pts} must be >= 3")
    except NetworkError as exc:
        return _fail(exc)
    d = compute_diagram(lin, rows, tuple(args.beta_range), tuple(args.alpha_range), tuple(pts),
                        omega_points=args.omega_points, progress=not args.no_progress, theorem6=args.theorem6,
                        trace={"auto": None, "yes": True, "no": False}[args.trace])
    d.meta.update({"network": args.network, "h_star": net.h_star, "vary": args.vary})
    png, js = write_diagram(d, args.out, title=f"{args.network}: links of length {args.vary}")
    print(json.dumps({"png": str(png), "json": str(js), "motif": d.motif, "links": d.links,
                      "plant_stable_fraction": float(d.plant_stable.mean()),
                      "string_stable_fraction": float(d.string_stable.mean())}))
    return 0


def run_check(args) -> int:
    """``ccc design check``: JSON with plant_stable, rightmost_root_real, string_stable, sup_gain, peak_omega."""
    from ..network import NetworkError
    from ..analysis.linear_network import LinearNetwork, load_design_network
    from ..analysis.string_stability import string_stability

    try:
        net = load_design_network(args.network, args.h_star)
        lin = LinearNetwork.from_network(net)
        if args.vehicle is not None and not 1 <= args.vehicle <= lin.tail:
            raise NetworkError(f"--vehicle: {args.vehicle} is not a follower (1..{lin.tail})")
    except NetworkError as exc:
        return _fail(exc)
    res = string_stability(lin, args.vehicle)
    out = {"network": args.network, "h_star": net.h_star, **res.as_dict()}
    if args.bode:
        plot_bode(lin, args.bode, res.max_local_omega)
        out["bode"] = args.bode
    print(json.dumps(out, indent=2))
    # the user asked for a verdict: exit 1 when it is "unstable" (README, Commands: exit codes)
    return 0 if res.plant_stable and res.string_stable else 1


def plot_bode(lin, path: str, peak: float) -> None:
    """|G_i,0(jw)| of every follower, the tail bold (Fig. 2.6(c) style)."""
    import matplotlib
    import numpy as np

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..analysis.string_stability import gain_bound_frequency
    from ..analysis.transfer import httf

    w = np.geomspace(1e-2, max(10.0, gain_bound_frequency(lin)), 2000)
    G = httf(lin, 1j * w, "all")
    fig, ax = plt.subplots(figsize=(6, 3.6))
    for i in range(1, lin.tail):
        ax.plot(w, np.abs(G[i][0]), lw=0.8, alpha=0.7, label=f"|G_{i},0|" if lin.tail <= 8 else None)
    ax.plot(w, np.abs(G[lin.tail][0]), "k", lw=1.8, label=f"|G_{lin.tail},0| (tail)")
    ax.axhline(1.0, color="grey", ls=":")
    ax.set_xscale("log")
    ax.set_xlabel("omega [rad/s]")
    ax.set_ylabel("amplification |G_i,0(j omega)|")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def run_critical_delay(args) -> int:
    """``ccc design critical-delay``: anchor points (2.63) and xi_cr (2.64) as JSON."""
    from ..network import NetworkError
    from ..analysis.critical_delay import network_anchor_report
    from ..analysis.linear_network import load_design_network

    try:
        net = load_design_network(args.network, args.h_star)
        rep = network_anchor_report(net, args.xi)
    except (NetworkError, ValueError) as exc:
        return _fail(exc)
    print(json.dumps({"network": args.network, "h_star": net.h_star, **rep.as_dict()}, indent=2))
    return 0


def v2v_delay_rows(lin) -> "np.ndarray":
    """Rows of the links whose delay is the V2V delay sigma: every link of a CCC vehicle (kind ccc/truck) longer
    than one vehicle (the predecessor link carries the sensor's / driver's delay, the longer ones the BSMs')."""
    import numpy as np
    return np.concatenate([lin.ccc_links(k) for k in range(2, lin.n_vehicles)]).astype(int)


def motif_delay_builder(lin, rows):
    """``build(sigma)`` for :func:`~ccc_ros.analysis.robustness.vanishing_delay`: the network with every V2V link
    (:func:`v2v_delay_rows`) delayed by sigma, and the varied rows."""
    from dataclasses import replace
    sweep = v2v_delay_rows(lin)

    def build(sigma: float):
        delay = lin.delay.copy()
        delay[sweep] = sigma
        return replace(lin, delay=delay), rows
    return build


def run_vanishing_delay(args) -> int:
    """``ccc design vanishing-delay``: JSON with sigma_vanish and the most string-stable gains just below it."""
    from ..network import NetworkError
    from ..analysis.linear_network import LinearNetwork, load_design_network
    from ..analysis.robustness import best_gains, vanishing_delay

    try:
        net = load_design_network(args.network, args.h_star)
        lin = LinearNetwork.from_network(net)
        if args.vary < 1:
            raise NetworkError(f"--vary: {args.vary} must be a link length >= 1")
        rows = lin.ccc_links(args.vary)
        if rows.size == 0:
            raise NetworkError(f"{args.network}: vehicles: no CCC vehicle (kind 'ccc' or 'truck') has a link of "
                               f"length {args.vary} (from vehicle i-{args.vary})")
        if v2v_delay_rows(lin).size == 0:
            raise NetworkError(f"{args.network}: vehicles: no CCC vehicle has a V2V link (length >= 2) whose "
                               "delay could be swept")
        lo, hi = args.delay_range
        if not 0 <= lo < hi:
            raise NetworkError(f"--delay-range: {lo} {hi} must satisfy 0 <= LO < HI")
        if args.points < 5 or not args.tol > 0:
            raise NetworkError(f"--points {args.points} must be >= 5 and --tol {args.tol} > 0")
        build = motif_delay_builder(lin, rows)
        sigma = vanishing_delay(build, lo, hi, tuple(args.beta_range), tuple(args.alpha_range), tol=args.tol,
                                points=args.points)
    except (NetworkError, ValueError) as exc:
        return _fail(exc)
    below, _ = build(max(lo, sigma - 2.5 * args.tol))
    bg = best_gains(below, rows, tuple(args.beta_range), tuple(args.alpha_range), points=args.points)
    print(json.dumps({"network": args.network, "h_star": net.h_star, "vary": args.vary,
                      "sigma_vanish_s": round(sigma, 4), "tolerance_s": args.tol,
                      "last_gains": {"beta": bg.beta, "alpha": bg.alpha, "at_sigma_s": round(max(lo, sigma - 2.5 * args.tol), 4)},
                      "box": {"beta": list(args.beta_range), "alpha": list(args.alpha_range)}}, indent=2))
    return 0
