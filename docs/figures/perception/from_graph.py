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

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccc_ros.bag.link_events import link_events, read_links  # noqa: E402

PAPER = {"t1_causal_s": 96.4, "t2_converged_s": 100.9}


def plot(run: dict, res: dict, path: Path, title: str, cut_in_s: float | None) -> None:
    """The eight panels. (d) is the histogram of the reported lag while R = 1 (the message carries argmax P,
    not the whole distribution); (h) the identifier's running prediction RMS (the message carries the
    model and its RMS, not the predicted trace)."""
    t, v, rt, rep = run["t"], run["v"], run["rt"], run["rep"]
    fig, ax = plt.subplots(4, 2, figsize=(11, 11))
    ax = ax.ravel()
    for i in range(v.shape[1]):
        ax[0].plot(t, v[:, i], lw=1, label=f"v{i}" + (" (truck)" if i == v.shape[1] - 1 else "")
                   + (" (next lane before the cut-in)" if cut_in_s is not None and i == 1 else ""))
    ax[0].set(ylabel="speed [m/s]", title="(a) velocities")
    ax[0].legend(fontsize=7)
    ax[1].plot(rt, rep[:, 0], "k")
    ax[1].set(ylim=(-0.5, 1.5), ylabel="R", title="(b) indicator (5.12)")
    causal = np.nan_to_num(rep[:, 0]) > 0
    ax[2].plot(rt, np.where(causal, rep[:, 2], np.nan), "k.", ms=2)
    ax[2].set(ylabel="lag [s]", title="(c) lag phase argmax P (while R = 1)")
    lags = rep[causal, 2]
    if lags.size:
        ax[3].hist(lags, bins=np.arange(0.0, max(6.0, lags.max()) + 0.1, 0.1), orientation="horizontal",
                   color="k")
    ax[3].set(xlabel="reports", ylabel="τ [s]", title="(d) reported lag while R = 1")
    ax[4].plot(rt, rep[:, 5], "k", lw=0.8)
    ax[4].set(ylabel="S", title="(e) discrepancy (5.13)")
    ax[5].plot(rt, rep[:, 1], "k")
    ax[5].axhline(0.5, ls="-.", c="gray")
    ax[5].set(ylabel="C", title="(f) concentration (5.11)")
    ax[6].plot(rt, np.where(rep[:, 4] > 0, rep[:, 3], np.nan), "k", lw=2, label="converged")
    ax[6].plot(rt, rep[:, 3], "k:", lw=0.8, label="estimate")
    ax[6].set(ylim=(0, 6), ylabel="n̂", title="(g) link length from the truck (5.26)")
    ax[6].legend(fontsize=7)
    ax[7].plot(rt, rep[:, 6], "k")
    ax[7].set(ylabel="RMS [m/s]", title="(h) identifier prediction RMS of the vehicle ahead")
    for k, a in enumerate(ax):
        if k != 3:
            a.set_xlabel("t [s]")
            if cut_in_s is not None:
                a.axvline(cut_in_s, color="tab:red", ls="--", lw=0.8)
            if res["t2_converged_s"] is not None:
                a.axvline(res["t2_converged_s"], color="k", ls=":", lw=0.8)
        a.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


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
