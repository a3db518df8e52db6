"""Fig. 5.5-style panels from a graph run of scenarios/perception_5_4.yaml (the truck's /perception/links).

Usage: ./ccc run scenarios/perception_5_4.yaml --bag DIR && . tools/env.sh &&
       python docs/figures/perception/from_graph.py DIR [--out docs/figures/perception/fig5_5_graph.png]
"""
import argparse
from pathlib import Path

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccc_ros.bag.reader import read_messages, stamp_s  # noqa: E402


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("bag", type=Path)
    ap.add_argument("--sender", type=int, default=1, help="BSM temporary id (1 = the head)")
    ap.add_argument("--out", type=Path, default=Path(__file__).with_name("fig5_5_graph.png"))
    args = ap.parse_args()
    tt, speeds, rt, rep = [], [], [], []
    for topic, _, m in read_messages(args.bag, ["/sim/truth", "/perception/links"]):
        t = stamp_s(m.header.stamp)
        if topic == "/sim/truth":
            tt.append(t)
            speeds.append(list(m.speed))
        else:
            s = next((s for s in m.senders if s.temporary_id == args.sender), None)
            if s is not None:
                rt.append(t)
                rep.append((s.causal, s.concentration, s.lag_phase, s.link_length, s.converged, s.discrepancy))
    speeds, rep, rt = np.array(speeds), np.array(rep, dtype=float), np.array(rt)
    fig, ax = plt.subplots(3, 2, figsize=(11, 8), sharex=True, constrained_layout=True)
    for i in range(speeds.shape[1]):
        ax[0, 0].plot(tt, speeds[:, i], label=f"v{i}" + (" (truck)" if i == speeds.shape[1] - 1 else ""))
    ax[0, 0].set_ylabel("speed [m/s]")
    ax[0, 0].legend(fontsize=8)
    panels = [(ax[0, 1], 0, "indicator R (5.12)"), (ax[1, 0], 1, "concentration C (5.11)"),
              (ax[1, 1], 2, "lag phase [s]"), (ax[2, 0], 3, "link length from the truck"),
              (ax[2, 1], 5, "discrepancy S (5.13)")]
    for a, col, label in panels:
        a.plot(rt, rep[:, col], lw=1)
        a.set_ylabel(label)
    conv = rt[rep[:, 4] > 0]
    if conv.size:
        for a in ax.flat:
            a.axvline(conv[0], color="k", ls=":", lw=0.8)
    for a in ax[-1]:
        a.set_xlabel("t [s]")
    first = rt[rep[:, 0] > 0][0] if (rep[:, 0] > 0).any() else float("nan")
    fig.suptitle(f"Section 5.4 through the graph, sender {args.sender}: first causal {first:.1f} s, "
                 f"converged {conv[0] if conv.size else float('nan'):.1f} s (paper t1 = 96.4 s, t2 = 100.9 s)")
    fig.savefig(args.out, dpi=110)
    print(f"{args.out}: first causal {first:.1f} s, converged {conv[0] if conv.size else float('nan'):.1f} s")


if __name__ == "__main__":
    main()
