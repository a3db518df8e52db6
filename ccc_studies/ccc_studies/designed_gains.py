"""What a run with designed gains did, from its bag and the planning node's stats (or an in-process run): how soon
the truck redesigned after its V2V link set changed, the steps in its desired acceleration u_d, and the
certificate's transitions as /diagnostics carried them.

The step in u_d is measured as the change of u_d between two consecutive planner outputs (one control step,
0.02 s) minus the change the truck's own plan gives without a gain change: the planner's u_d moves with the traffic
(range and speeds change smoothly, at most a few m/s^3 of jerk: < 0.1 m/s^2 a step), and a change of the gains
(α, β) between two steps adds Δα (V(h) - v) + Δβ (v_j - v) at once. The reported ``max_step_mps2`` is the largest
|Δu_d| of any two consecutive outputs after the first second (the start from rest is excluded: u_d jumps from 0
to the law's first value there, with or without designed gains), so it bounds the gain-change part from above;
``max_step_near_switch_mps2`` is the same within ``blend`` + one second of every adopted link set (where a gain
change happens).

``python -m ccc_studies.designed_gains BAG [--namespace truck_4]`` prints the report as JSON.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

START_EXCLUDED_S = 1.0     # the first step's jump from rest to the law's value is not a gain change
NEAR_SWITCH_S = 2.0        # blend (1 s) plus one second after an adopted link set


def v2v_link_sets(t: np.ndarray, sets: list[frozenset]) -> list[tuple[float, frozenset]]:
    """The changes of the V2V link set (link lengths in use) over time: [(time, new set), ...], the first included."""
    out = []
    for ti, s in zip(t, sets):
        if not out or s != out[-1][1]:
            out.append((float(ti), s))
    return out


def redesign_latencies(changes: list[tuple[float, frozenset]], events: list[dict],
                       settle_s: float = 1.0) -> list[dict]:
    """For each change of the link set that held for at least ``settle_s`` (shorter ones are the hysteresis'
    business: no switch), the first gain-schedule adoption (``events``: time, links (index, n, delay, sender),
    designed) of exactly that set, and the time it took."""
    out = []
    for k, (tc, s) in enumerate(changes):
        until = changes[k + 1][0] if k + 1 < len(changes) else math.inf
        if until - tc < settle_s - 1e-9:
            continue
        match = [e for e in events if e["time"] >= tc - 1e-9 and
                 frozenset(int(r[1]) for r in e["links"] if int(r[1]) > 1) == s]
        first = min(match, key=lambda e: e["time"]) if match else None
        out.append({"time": tc, "link_lengths": sorted(s),
                    "adopted": first["time"] if first else None,
                    "latency_s": first["time"] - tc if first else None,
                    "designed": first["designed"] if first else None})
    return out


def u_d_steps(t: np.ndarray, u_d: np.ndarray, switch_times: list[float]) -> dict:
    """The largest |Δu_d| between consecutive planner outputs after START_EXCLUDED_S, overall and within
    NEAR_SWITCH_S after each adopted link set (see the module docstring)."""
    order = np.argsort(t, kind="stable")
    t, u_d = np.asarray(t)[order], np.asarray(u_d)[order]
    du = np.abs(np.diff(u_d))
    tm = t[1:]
    late = tm >= t[0] + START_EXCLUDED_S
    near = np.zeros_like(late)
    for ts in switch_times:
        near |= (tm >= ts - 1e-9) & (tm <= ts + NEAR_SWITCH_S)
    near &= late
    k = int(np.argmax(np.where(late, du, -1.0))) if late.any() else None
    return {"max_step_mps2": float(du[late].max()) if late.any() else math.nan,
            "at_s": float(tm[k]) if k is not None else math.nan,
            "max_step_near_switch_mps2": float(du[near].max()) if near.any() else math.nan,
            "median_step_mps2": float(np.median(du[late])) if late.any() else math.nan}


def bag_report(bag: str | Path, namespace: str = "") -> dict:
    """The report of a graph run (``ccc run --gains designed``): its bag and stats/<ns.>planning_node.json."""
    from ccc_ros.bag.reader import read_messages, stamp_s
    from ccc_ros.bag.summary import bag_certificates
    bag = Path(bag)
    prefix = f"/{namespace}" if namespace else ""
    t, u, sets = [], [], []
    diag = []
    for topic, _, msg in read_messages(bag, [f"{prefix}/planning/desired", "/diagnostics"]):
        if topic == "/diagnostics":
            for st in msg.status:
                if st.name == f"{prefix}/planning_node/certificate":
                    diag.append({"time": stamp_s(msg.header.stamp), "level": int(st.level), "message": st.message,
                                 **{kv.key: kv.value for kv in st.values if kv.key in ("state", "peak")}})
            continue
        t.append(stamp_s(msg.header.stamp))
        u.append(msg.acceleration)
        sets.append(frozenset(int(lk.link_length) for lk in msg.links if lk.active and not lk.radar))
    stats = json.loads((bag / "stats" / f"{namespace + '.' if namespace else ''}planning_node.json").read_text())
    schedule = stats.get("extra", stats).get("gain_schedule", {})
    certs = bag_certificates(bag, namespace)
    transitions = [{"time": d["time"], **dict(zip(("from", "to"), d["message"].split(" -> ")))}
                   for d in diag if " -> " in d["message"]]
    out = report(np.asarray(t), np.asarray(u), sets, schedule.get("events", []), transitions, certs)
    periodic = [d for d in diag if " -> " not in d["message"]]
    out["diagnostics"] = {"periodic_statuses": len(periodic),
                          "levels": sorted({(d["state"], d["level"]) for d in diag})}
    return out


def loop_report(res) -> dict:
    """The report of an in-process run (``ccc_studies.inprocess.run_in_process(gains="designed")``)."""
    rows = res.trucks[res.truck]
    return report(res.t, rows.desired_acceleration, rows.v2v_links, res.extra["gain_schedule"]["events"],
                  res.extra["certificate_transitions"], res.extra["certificates"])


def report(t: np.ndarray, u_d: np.ndarray, sets: list[frozenset], events: list[dict], transitions: list[dict],
           certificates: list) -> dict:
    """The report from the series a run gives (graph or in process): ``transitions`` (time, from, to),
    ``certificates`` (Certificate or its as_dict)."""
    changes = v2v_link_sets(t, sets)
    return {"link_set_changes": [{"time": tc, "link_lengths": sorted(s)} for tc, s in changes],
            "redesigns": redesign_latencies(changes, events),
            "u_d": u_d_steps(t, u_d, [e["time"] for e in events]),
            "transitions": transitions,
            "certificate_states": [c["state"] if isinstance(c, dict) else c.state for c in certificates]}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m ccc_studies.designed_gains", description=__doc__.split("\n\n")[0])
    p.add_argument("bag", type=Path)
    p.add_argument("--namespace", default="", help="the truck's namespace in a many-truck bag (truck_<i>)")
    args = p.parse_args(argv)
    out = bag_report(args.bag, args.namespace)
    out["certificate_states"] = {s: out["certificate_states"].count(s) for s in sorted(set(out["certificate_states"]))}
    print(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
