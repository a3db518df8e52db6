#!/usr/bin/env python3
"""Fig. 4.3 (benchmark) and Fig. 4.4 (ASMC) from the bags of two graph runs, plus the numbers of docs/execution.md.

    . tools/env.sh
    ./ccc run --controller benchmark --bag /tmp/exec/benchmark --json
    ./ccc run --controller asmc --bag /tmp/exec/asmc --json
    python docs/figures/execution/reproduce.py --benchmark /tmp/exec/benchmark --asmc /tmp/exec/asmc

Everything comes from the recorded topics: /sim/truth (gap, speeds, headwind, grade), /planning/desired (s_d,
v_d), /execution/command (engine torque, gear, brake, controller incl. "guard"), /diagnostics of execution_node
(theta_hat at 1 Hz). Writes fig43_benchmark.png, fig44_asmc.png, fig_compare.png and numbers.json next to this
script (or into --out) and prints the numbers.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parents[2] / "ccc_ros"))

from ccc_ros.bag.reader import read_messages, stamp_s  # noqa: E402
from ccc_ros.models.truck import TruckParams  # noqa: E402

THETA_NAMES = ("θ1 = m_eff R [kg m]", "θ2 = m g R [N m]", "θ3 = r m g R [N m]", "θ4 = k R [kg]")


def load(bag: str | Path) -> dict:
    """The time series of one run, on the common 50 Hz stamps of truth, desired state and command."""
    truth, desired, command, theta = {}, {}, {}, []
    for topic, _, msg in read_messages(bag, ["/sim/truth", "/planning/desired", "/execution/command",
                                             "/diagnostics"]):
        t = round(stamp_s(msg.header.stamp), 6)
        if topic == "/sim/truth":
            truth[t] = msg
        elif topic == "/planning/desired":
            desired[t] = (msg.position, msg.speed, msg.acceleration)
        elif topic == "/execution/command":
            command[t] = (msg.engine_torque, msg.gear, msg.brake_force, msg.controller, msg.axle_torque_demand)
        else:
            for st in msg.status:
                if "execution_node" not in st.name:
                    continue
                kv = {x.key: x.value for x in st.values}
                if "theta_hat_1" in kv:
                    theta.append((t, *(float(kv[f"theta_hat_{j}"]) for j in range(1, 5))))
    ts = sorted(set(truth) & set(desired) & set(command))
    if not ts:
        raise SystemExit(f"{bag}: no common stamps of /sim/truth, /planning/desired and /execution/command")
    m0 = truth[ts[0]]
    i = int(m0.truck_index)
    lead_len = float(m0.length[i - 1])
    out = {"t": np.array(ts)}
    pos = np.array([truth[t].position for t in ts])
    spd = np.array([truth[t].speed for t in ts])
    out.update(s=pos[:, i], v=spd[:, i], v_head=spd[:, 0], v_lead=spd[:, i - 1],
               ahead=pos[:, i - 1] - lead_len,
               headwind=np.array([truth[t].headwind for t in ts]), grade=np.array([truth[t].grade for t in ts]))
    d = np.array([desired[t] for t in ts])
    out.update(s_d=d[:, 0], v_d=d[:, 1], a_d=d[:, 2])
    out["gap"] = out["ahead"] - out["s"]
    out["gap_d"] = out["ahead"] - out["s_d"]
    out["engine_torque"] = np.array([command[t][0] for t in ts])
    out["gear"] = np.array([command[t][1] for t in ts], dtype=int)
    out["brake"] = np.array([command[t][2] for t in ts])
    out["controller"] = np.array([command[t][3] for t in ts])
    out["demand"] = np.array([command[t][4] for t in ts])
    th = np.array(sorted(theta)) if theta else np.zeros((0, 5))
    out["theta_t"], out["theta_hat"] = th[:, 0], th[:, 1:]
    out["collision"] = any(truth[t].collision for t in ts)
    return out


def shift_stats(t: np.ndarray, gear: np.ndarray, window: float = 2.0) -> dict:
    """Gear changes, and how many reverse the previous change (up then down or down then up) within window s."""
    k = np.flatnonzero(np.diff(gear) != 0) + 1
    reversals, min_gap = 0, math.inf
    for a, b in zip(k, k[1:]):
        if np.sign(gear[a] - gear[a - 1]) != np.sign(gear[b] - gear[b - 1]):
            dt = float(t[b] - t[a])
            min_gap = min(min_gap, dt)
            reversals += dt < window
    return {"gear_shifts": int(len(k)), "reversed_within_2s": int(reversals),
            "min_reversal_interval_s": None if math.isinf(min_gap) else round(min_gap, 3)}


def numbers(r: dict) -> dict:
    """The headline numbers of one run (same definitions as summary.json where it has them)."""
    e = r["s_d"] - r["s"]
    t = r["t"]
    dt = float(np.median(np.diff(t)))
    guard = r["controller"] == "guard"
    worst = int(np.argmax(np.abs(e)))
    # oscillation indicators (Fig. 4.3): torque activity, sign changes of the gap error, gear changes per minute
    dtorque = np.abs(np.diff(r["engine_torque"])) / dt
    zero_x = int(np.count_nonzero(np.diff(np.sign(e[np.abs(e) > 0.05])) != 0))
    out = {
        "duration_s": float(t[-1] - t[0]),
        "collision": bool(r["collision"]),
        "tracking_rms_gap_m": float(np.sqrt(np.mean(e ** 2))),
        "tracking_max_gap_m": float(np.abs(e[worst])),
        "tracking_max_at_s": float(t[worst]),
        "tracking_rms_speed_mps": float(np.sqrt(np.mean((r["v"] - r["v_d"]) ** 2))),
        "min_gap_m": float(r["gap"].min()),
        "torque_min_nm": float(r["engine_torque"].min()),
        "torque_max_nm": float(r["engine_torque"].max()),
        "brake_max_n": float(r["brake"].max()),
        "mean_abs_torque_rate_nm_s": float(dtorque.mean()),
        "gap_error_sign_changes": zero_x,
        "guard_steps": int(guard.sum()),
        "guard_first_s": float(t[guard][0]) if guard.any() else None,
    }
    out.update(shift_stats(t, r["gear"]))
    if len(r["theta_hat"]):
        out["theta_hat_end"] = [float(x) for x in r["theta_hat"][-1]]
    return out


def plot(r: dict, path: Path, title: str) -> None:
    """The Fig. 4.3 / 4.4 panels of one run."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    truth = TruckParams().theta()
    t = r["t"]
    fig, ax = plt.subplots(5, 2, figsize=(12, 14), sharex=True)
    ax = ax.ravel()
    ax[0].plot(t, r["gap"], label="gap h₃,₂ (truck)")
    ax[0].plot(t, r["gap_d"], "k-.", lw=0.9, label="desired gap (x_d)")
    ax[0].set_ylabel("gap [m]")
    ax[1].plot(t, r["v"], label="v₃ (truck)")
    ax[1].plot(t, r["v_d"], "k-.", lw=0.9, label="v₃,d")
    ax[1].plot(t, r["v_head"], ":", color="grey", lw=0.9, label="v₀ (head)")
    ax[1].set_ylabel("speed [m/s]")
    ax[2].plot(t, r["engine_torque"], lw=0.7)
    ax[2].axhline(TruckParams().max_engine_torque, color="r", ls=":", lw=0.8)
    ax[2].axhline(TruckParams().min_engine_torque, color="r", ls=":", lw=0.8)
    ax[2].set_ylabel("engine torque [N m]")
    ax[3].plot(t, r["gear"], drawstyle="steps-post")
    ax[3].set_ylabel("gear")
    ax[4].plot(t, r["brake"] / 1e3)
    ax[4].set_ylabel("service brake [kN]")
    e = r["s_d"] - r["s"]
    ax[5].plot(t, r["gap"] - r["gap_d"], lw=0.8)
    g = r["controller"] == "guard"
    if g.any():
        ax[5].plot(t[g], (r["gap"] - r["gap_d"])[g], "r.", ms=3, label="safety guard active")
        ax[5].legend(loc="best")
    ax[5].set_ylabel("gap − desired gap [m]")
    for j in range(4):
        a = ax[6 + j]
        if len(r["theta_hat"]):
            a.plot(r["theta_t"], r["theta_hat"][:, j], label="estimate θ̂ (/diagnostics, 1 Hz)")
        a.axhline(truth[j], color="k", ls="--", label="truth (Appendix B)")
        a.set_ylabel(THETA_NAMES[j])
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].legend(loc="best")
    ax[1].legend(loc="best")
    ax[6].legend(loc="best")
    ax[-1].set_xlabel("t [s]")
    ax[-2].set_xlabel("t [s]")
    fig.suptitle(f"{title}\nRMS gap error {np.sqrt(np.mean(e ** 2)):.3f} m")
    fig.tight_layout()
    fig.savefig(path, dpi=85)
    plt.close(fig)


def plot_compare(b: dict, a: dict, path: Path, window: tuple[float, float]) -> None:
    """Gap error and engine torque of both controllers on one axis (whole run and a zoom)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(2, 2, figsize=(12, 6))
    for col, (lo, hi) in enumerate(((b["t"][0], b["t"][-1]), window)):
        for r, name in ((b, "benchmark (4.6)"), (a, "ASMC (4.15)-(4.19)")):
            m = (r["t"] >= lo) & (r["t"] <= hi)
            ax[0, col].plot(r["t"][m], (r["s_d"] - r["s"])[m], lw=0.8, label=name)
            ax[1, col].plot(r["t"][m], r["engine_torque"][m], lw=0.7, label=name)
        ax[0, col].set_ylabel("s_d − s [m]")
        ax[1, col].set_ylabel("engine torque [N m]")
        ax[1, col].set_xlabel("t [s]")
        for x in ax[:, col]:
            x.grid(alpha=0.3)
    ax[0, 0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=85)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--benchmark", required=True, help="run folder (bag) of ccc run --controller benchmark")
    ap.add_argument("--asmc", required=True, help="run folder (bag) of ccc run --controller asmc")
    ap.add_argument("--out", default=str(HERE), help="where the PNGs and numbers.json go")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {"benchmark": load(args.benchmark), "asmc": load(args.asmc)}
    res = {name: numbers(r) for name, r in runs.items()}
    res["ratio_asmc_over_benchmark"] = res["asmc"]["tracking_rms_gap_m"] / res["benchmark"]["tracking_rms_gap_m"]
    plot(runs["benchmark"], out / "fig43_benchmark.png", "Fig. 4.3 through the graph: benchmark controller (4.6), "
         "wrong estimates of §4.2")
    plot(runs["asmc"], out / "fig44_asmc.png", "Fig. 4.4 through the graph: adaptive sliding-mode controller "
         "(4.15)-(4.19), tuned gains")
    plot_compare(runs["benchmark"], runs["asmc"], out / "fig_compare.png", (255.0, 285.0))
    (out / "numbers.json").write_text(json.dumps(res, indent=2) + "\n")
    print(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
