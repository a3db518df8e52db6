"""Fig. 5.5 / 5.6-style panels from a graph run of scenarios/perception_5_4.yaml or perception_5_6_cut_in.yaml
(what the truck's perception_node published on /perception/links, and the sim's truth), with the times the
dissertation compares (first causal t1, converged t2; for the cut-in: drop, recovery, re-sizing), computed by
ccc_ros.bag.link_events (the code behind ``ccc replay --report``; ``ccc reproduce --chapters 5`` runs this).

Usage: ./ccc run scenarios/perception_5_6_cut_in.yaml --bag DIR && . tools/env.sh &&
       python docs/figures/perception/from_graph.py DIR --cut-in 70 [--out fig5_6_graph.png]
"""
import argparse
import json
from pathlib import Path

from ccc_ros.bag.link_events import link_events, read_links
from ccc_studies.figures.perception_graph import plot

PAPER = {"t1_causal_s": 96.4, "t2_converged_s": 100.9}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("bag", type=Path)
    ap.add_argument("--sender", type=int, default=1, help="BSM temporary id (1 = the head)")
    ap.add_argument("--cut-in", type=float, default=None, help="time of the scenario's cut-in [s]")
    ap.add_argument("--out", type=Path, default=None, help="PNG (default fig5_5_graph.png / fig5_6_graph.png)")
    args = ap.parse_args()
    out = args.out or Path(__file__).with_name("fig5_6_graph.png" if args.cut_in is not None
                                               else "fig5_5_graph.png")
    run = read_links(args.bag, args.sender)
    res = link_events(run["rt"], run["rep"], args.cut_in)
    fmt = lambda x: "never" if x is None else f"{x:.1f} s"  # noqa: E731
    if args.cut_in is None:
        title = (f"Section 5.4 (Fig. 5.5) through the graph, sender {args.sender}: first causal "
                 f"{fmt(res['t1_causal_s'])}, converged {fmt(res['t2_converged_s'])} "
                 f"(paper t1 = {PAPER['t1_causal_s']} s, t2 = {PAPER['t2_converged_s']} s)")
    else:
        title = (f"Cut-in at {args.cut_in:g} s (Fig. 5.6) through the graph, sender {args.sender}: causal "
                 f"{fmt(res['t1_causal_s'])}, n = {res['n_before_cut_in']}; R off {fmt(res['drop_after_cut_in_s'])}, "
                 f"back {fmt(res['recover_after_cut_in_s'])}; n = {res['n_final']} converged "
                 f"{fmt(res['converged_new_length_s'])}")
    plot(run, res, out, title, args.cut_in)
    out.with_suffix(".json").write_text(json.dumps(res, indent=1) + "\n")
    print(f"{out}: " + json.dumps({k: v for k, v in res.items() if not isinstance(v, list)}))


if __name__ == "__main__":
    main()
