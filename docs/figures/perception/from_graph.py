"""Fig. 5.5 / 5.6-style panels from a graph run of scenarios/perception_5_4.yaml or perception_5_6_cut_in.yaml
(what the truck's perception_node published on /perception/links, and the sim's truth), with the times the
dissertation compares (first causal t1, converged t2; for the cut-in: drop, recovery, re-sizing).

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

from ccc_ros.bag.reader import read_messages, stamp_s  # noqa: E402
from ccc_studies.perception_study import switches  # noqa: E402

PAPER = {"t1_causal_s": 96.4, "t2_converged_s": 100.9}


def read_run(bag: Path, sender: int) -> dict:
    """Truth speeds and the sender's perception verdicts (NaN rows while perception does not list it)."""
    tt, speeds, rt, rep = [], [], [], []
    for topic, _, m in read_messages(bag, ["/sim/truth", "/perception/links"]):
        t = stamp_s(m.header.stamp)
        if topic == "/sim/truth":
            tt.append(t)
            speeds.append(list(m.speed))
        else:
            s = next((s for s in m.senders if s.temporary_id == sender), None)
            rt.append(t)
            rep.append((np.nan,) * 7 if s is None else
                       (s.causal, s.concentration, s.lag_phase, s.link_length, s.converged, s.discrepancy,
                        s.prediction_rms if s.prediction_rms >= 0 else np.nan))
    return {"t": np.array(tt), "v": np.array(speeds), "rt": np.array(rt), "rep": np.array(rep, dtype=float)}


def summary(run: dict, cut_in_s: float | None) -> dict:
    """First causal / converged times; with a cut-in, the link length before it, the drop, recovery and the
    first time the link is converged at the new length."""
    rt, rep = run["rt"], run["rep"]
    on, off = switches(rt, rep[:, 0])
    conv_on, _ = switches(rt, rep[:, 4])
    res = {"t1_causal_s": on[0] if on else None, "t2_converged_s": conv_on[0] if conv_on else None,
           "indicator_on_s": on, "indicator_off_s": off}
    n = rep[:, 3]
    conv = rep[:, 4] > 0
    res["n_final"] = int(n[conv][-1]) if conv.any() else None
    if cut_in_s is not None:
        before = conv & (rt < cut_in_s)
        res["n_before_cut_in"] = int(n[before][-1]) if before.any() else None
        res["drop_after_cut_in_s"] = next((x for x in off if x >= cut_in_s), None)
        res["recover_after_cut_in_s"] = next((x for x in on if x > cut_in_s), None)
        new = conv & (rt > cut_in_s) & (n != res["n_before_cut_in"])
        res["converged_new_length_s"] = float(rt[new][0]) if new.any() else None
    return res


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
    run = read_run(args.bag, args.sender)
    res = summary(run, args.cut_in)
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
