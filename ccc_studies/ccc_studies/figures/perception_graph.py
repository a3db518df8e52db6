"""Fig. 5.5 / 5.6-style panels of a graph run (what perception_node published on /perception/links and the sim's
truth, as :func:`ccc_ros.bag.link_events.read_links` reads them), for docs/figures/perception/from_graph.py and
``ccc reproduce --chapters 5``."""
from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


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
