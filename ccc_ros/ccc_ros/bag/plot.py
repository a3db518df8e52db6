"""``ccc bag plot``: speeds, gaps, accelerations and perception outputs of a bag over time (matplotlib Agg).

Panels (x = log time since the bag's start, seconds):

1. speed: /vehicle/state (ego), each BSM sender (/v2x/bsm by temporary id), /planning/desired, /sim/truth vehicles.
2. gap: /radar/lead range, each BSM sender's along-road gap ``road_position - ego position`` (from the BSMs'
   road_position and /vehicle/state position, matched to the latest ego sample), /planning/desired desired_gap,
   /sim/truth bumper-to-bumper gap ahead of the truck.
3. acceleration: ego, BSM accel_long, desired acceleration.
4. perception: /perception/links link length per sender (steps; dot = causal, square = converged) and its
   concentration C_k (dashed, right axis) - or "no perception output in this bag" when the topic is absent.
Topics a bag lacks are simply missing from the panels.
"""
from __future__ import annotations

import math
from collections import defaultdict
from pathlib import Path

import numpy as np

from .reader import open_bag, read_messages, stamp_s
from .writer import BagError

TOPICS = ["/vehicle/state", "/v2x/bsm", "/radar/lead", "/planning/desired", "/sim/truth", "/perception/links"]


def truck_choice(bag: str | Path, truck: int | None) -> tuple[int | None, str]:
    """(vehicle index, namespace) of the truck to show: ``truck`` (a vehicle index), else the bag's first truck;
    a single-truck bag's truck is at the root (index None: the one /sim/truth names)."""
    from .summary import bag_truck_namespaces
    spaces = bag_truck_namespaces(bag)
    if truck is None:
        return next(iter(spaces.items()), (None, ""))
    if truck not in spaces:
        raise BagError(f"{bag}: --truck {truck}: the bag has no truck {truck} "
                       f"(its trucks: {', '.join(map(str, spaces)) or 'one, at the root'})")
    return truck, spaces[truck]


def collect(bag: str | Path, truck: int | None = None) -> dict:
    """The plotted series of one truck (:func:`truck_choice`), as numpy arrays keyed by name (time in s since
    the bag's start)."""
    index, ns = truck_choice(bag, truck)
    prefix = f"/{ns}" if ns else ""
    reader = open_bag(bag)
    t0 = reader.start_time
    reader.close()
    ego_t, ego_v, ego_a, ego_p = [], [], [], []
    radar_t, radar_r = [], []
    des_t, des_v, des_a, des_g = [], [], [], []
    truth_t, truth_v, truth_gap = [], [], []
    bsm = defaultdict(lambda: {"t": [], "v": [], "a": [], "rp": []})
    links = defaultdict(lambda: {"t": [], "n": [], "causal": [], "conc": [], "converged": []})
    names = {(t if t == "/sim/truth" else prefix + t): t for t in TOPICS}
    for topic, ns, m in read_messages(bag, list(names)):
        t = (ns - t0) / 1e9
        topic = names[topic]
        if topic == "/vehicle/state":
            ego_t.append(t); ego_v.append(m.speed); ego_a.append(m.acceleration); ego_p.append(m.position)
        elif topic == "/v2x/bsm":
            b = bsm[int(m.temporary_id)]
            b["t"].append(t); b["v"].append(m.speed); b["a"].append(m.accel_long); b["rp"].append(m.road_position)
        elif topic == "/radar/lead":
            radar_t.append(t); radar_r.append(m.range if m.valid else math.nan)
        elif topic == "/planning/desired":
            des_t.append(t); des_v.append(m.speed); des_a.append(m.acceleration)
            des_g.append(m.desired_gap if m.desired_gap >= 0 else math.nan)
        elif topic == "/sim/truth":
            truth_t.append(t); truth_v.append(np.asarray(m.speed, float))
            k = int(m.truck_index) if index is None else index
            pos, length = np.asarray(m.position, float), np.asarray(m.length, float)
            truth_gap.append(pos[k - 1] - length[k - 1] - pos[k] if k > 0 else math.nan)
        elif topic == "/perception/links":
            for s in m.senders:
                lk = links[int(s.temporary_id)]
                lk["t"].append(t); lk["n"].append(int(s.link_length)); lk["causal"].append(bool(s.causal))
                lk["conc"].append(float(s.concentration)); lk["converged"].append(bool(s.converged))
    a = np.asarray
    out = {"t0_ns": t0, "ego": {"t": a(ego_t), "v": a(ego_v), "a": a(ego_a), "p": a(ego_p)},
           "radar": {"t": a(radar_t), "r": a(radar_r)},
           "desired": {"t": a(des_t), "v": a(des_v), "a": a(des_a), "gap": a(des_g)},
           "truth": {"t": a(truth_t), "v": np.array(truth_v) if truth_v else np.zeros((0, 0)), "gap": a(truth_gap)},
           "bsm": {k: {q: a(x) for q, x in d.items()} for k, d in sorted(bsm.items())},
           "links": {k: {q: a(x) for q, x in d.items()} for k, d in sorted(links.items())}}
    # along-road gap of each sender from its road_position and the latest ego position
    ego = out["ego"]
    for d in out["bsm"].values():
        gap = np.full(d["t"].shape, np.nan)
        if ego["t"].size and d["t"].size:
            j = np.searchsorted(ego["t"], d["t"], side="right") - 1
            ok = j >= 0
            gap[ok] = d["rp"][ok] - ego["p"][j[ok]]
        d["gap"] = gap
    return out


def plot_bag(bag: str | Path, png: str | Path, truck: int | None = None) -> dict:
    """Write the figure of one truck (default the bag's first); returns what was drawn (series per panel).
    Raises BagError for unreadable bags and a truck the bag does not hold."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = collect(bag, truck)
    drawn: dict[str, list[str]] = {"speed": [], "gap": [], "acceleration": [], "perception": []}
    fig, axes = plt.subplots(4, 1, figsize=(10, 11), sharex=True)
    ax_v, ax_g, ax_a, ax_p = axes
    ego, des, truth, radar = data["ego"], data["desired"], data["truth"], data["radar"]

    def line(ax, panel, t, y, label, **kw):
        if len(t) and np.isfinite(y).any():
            ax.plot(t, y, label=label, **kw)
            drawn[panel].append(label)

    if truth["v"].size:
        for k in range(truth["v"].shape[1]):
            line(ax_v, "speed", truth["t"], truth["v"][:, k], f"sim vehicle {k}", lw=0.6, alpha=0.5, color="grey")
    for sid, d in data["bsm"].items():
        line(ax_v, "speed", d["t"], d["v"], f"BSM {sid}", lw=0.8, marker=".", ms=1.5)
    line(ax_v, "speed", ego["t"], ego["v"], "ego (/vehicle/state)", lw=1.6, color="k")
    line(ax_v, "speed", des["t"], des["v"], "desired", lw=1.0, ls="--", color="C3")
    ax_v.set_ylabel("speed [m/s]")

    line(ax_g, "gap", radar["t"], radar["r"], "radar range", lw=1.4, color="k")
    for sid, d in data["bsm"].items():
        line(ax_g, "gap", d["t"], d["gap"], f"BSM {sid}: road_position - ego", lw=0.8)
    line(ax_g, "gap", des["t"], des["gap"], "desired gap", lw=1.0, ls="--", color="C3")
    line(ax_g, "gap", truth["t"], truth["gap"], "sim gap ahead of the truck", lw=0.8, color="grey")
    ax_g.set_ylabel("gap [m]")

    line(ax_a, "acceleration", ego["t"], ego["a"], "ego", lw=1.4, color="k")
    for sid, d in data["bsm"].items():
        line(ax_a, "acceleration", d["t"], d["a"], f"BSM {sid}", lw=0.8)
    line(ax_a, "acceleration", des["t"], des["a"], "desired", lw=1.0, ls="--", color="C3")
    ax_a.set_ylabel("acceleration [m/s²]")

    ax_c = None
    for sid, d in data["links"].items():
        if not d["t"].size:
            continue
        (ln,) = ax_p.step(d["t"], d["n"], where="post", label=f"sender {sid}: link length")
        c = d["causal"]
        ax_p.plot(d["t"][c], d["n"][c], "o", ms=2.5, color=ln.get_color())
        cv = d["converged"]
        ax_p.plot(d["t"][cv], d["n"][cv], "s", ms=3.5, mfc="none", color=ln.get_color())
        if ax_c is None:
            ax_c = ax_p.twinx()
            ax_c.set_ylim(0, 1.05)
            ax_c.set_ylabel("concentration C_k (dashed)")
        ax_c.plot(d["t"], d["conc"], ls="--", lw=0.8, color=ln.get_color())
        drawn["perception"].append(f"sender {sid}")
    if drawn["perception"]:
        top = max(int(d["n"].max()) for d in data["links"].values() if d["n"].size)
        ax_p.set_ylim(-0.5, max(5, top) + 0.5)
    else:
        ax_p.text(0.5, 0.5, "no perception output (/perception/links) in this bag", ha="center", va="center",
                  transform=ax_p.transAxes, color="grey")
    ax_p.set_ylabel("link length n\n(dot = causal, square = converged)")
    ax_p.set_xlabel(f"time since the bag start [s] (start {data['t0_ns'] / 1e9:.3f} s UNIX)")
    for ax in axes:
        ax.grid(alpha=0.3)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, ncol=3, loc="best")
    if not any(drawn.values()):
        plt.close(fig)
        raise BagError(f"{bag}: none of {', '.join(TOPICS)} in the bag: nothing to plot")
    fig.suptitle(str(Path(bag).name), fontsize=10)
    fig.tight_layout()
    png = Path(png)
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)
    plt.close(fig)
    return {"png": str(png), "series": drawn}
