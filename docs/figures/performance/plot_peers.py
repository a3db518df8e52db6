"""Step time against chain length from bench_peers.py's JSON (ccc, numpy, SUMO).

    . tools/env.sh && python benchmarks/bench_peers.py --json docs/figures/performance/peers.json
    python docs/figures/performance/plot_peers.py docs/figures/performance/peers.json docs/figures/performance/peers.png
"""
import json
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def main(src, dst):
    rows = json.load(open(src))
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, style in (("ccc ChainSimulator", "o-"), ("numpy Heun (baseline)", "s--"),
                        ("SUMO libsumo IDM", "^-."), ("SUMO libsumo EIDM (treaction 0.5 s)", "v:")):
        pts = sorted((r["n"], r["step_us"], r["dt"]) for r in rows if r["solver"] == name and r["step_us"])
        if pts:
            n, us, dt = zip(*pts)
            ax.loglog(n, np.array(us) / 1e3, style, label=f"{name}, step {dt[0]} s")
    ax.set_xlabel("vehicles n")
    ax.set_ylabel("wall time per step [ms]")
    ax.set_title("Delayed OVM chain, 200 s (benchmarks/bench_peers.py)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(dst, dpi=120)


if __name__ == "__main__":
    main(*sys.argv[1:3])
