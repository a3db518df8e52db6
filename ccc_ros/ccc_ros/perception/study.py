"""Offline reproduction of dissertation §5.4 (Figs. 5.4-5.6) and the OpenACC runs of issue 9 (ROS-free).

    python -m ccc_ros.perception.study [--out docs/figures/perception] [--quick]

writes the figures, ``report.json`` (the issue's output contract per case) and ``report.md`` (tables) into
the output folder. Everything is deterministic (fixed seeds, fixed data files).

The §5.4 chain: vehicle 0 (l = 4.8 m) on a recorded leader profile (no UMTRI Safety Pilot trace is in the
repository: the leader of the OpenACC handling file, which starts from rest, stands in for it); vehicles 1-3
the optimal velocity model (5.36) with the listed α, β, h_st, h_go, v_max, σ, l; the observer (CCC truck,
vehicle 4) follows vehicle 3 with the same model (its own motion matters only through the radar gap).
Initial gaps 1200, 26, 35, 30 m, all at rest. (5.36) as printed lets vehicle 1 react to the speed of
vehicle 0 1200 m ahead; here the relative-speed term acts only within ``sensing_range`` (default 150 m).
"""
from __future__ import annotations

import argparse
import csv
import json
import math
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ..models.chain import ChainSimulator
from ..models.profiles import make_profile
from ..network import parse_network
from .causality import CausalityConfig, CausalityDetector
from .link_length import EmpiricalRangePolicy, LinkLengthConfig, LinkLengthEstimator
from .pipeline import PerceptionPipeline, PipelineConfig

DATA = Path(__file__).resolve().parents[3].parent / "shared" / "data" / "openacc"
LEADER_FILE = "no_ACC_handling_part22.csv"
LEADER_COLUMN = "Speed2"

# §5.4 vehicles 1-3 (α [1/s], β [1/s], h_st [m], h_go [m], v_max [m/s], σ [s], l [m])
SECTION54 = [
    dict(alpha=0.4, beta=0.6, h_st=5.0, h_go=43.0, v_max=30.0, sigma=0.1, length=5.5),
    dict(alpha=0.4, beta=0.5, h_st=3.0, h_go=45.0, v_max=32.0, sigma=0.2, length=3.6),
    dict(alpha=0.5, beta=0.6, h_st=4.0, h_go=35.0, v_max=31.0, sigma=0.1, length=4.6),
]
OBSERVER = dict(alpha=0.5, beta=0.6, h_st=5.0, h_go=40.0, v_max=30.0, sigma=0.1, length=4.5)
PAPER_T1_S, PAPER_T2_S = 96.4, 100.9


def section54_config(**causality) -> PipelineConfig:
    """§5.4 settings: Δ = 400, C̄ = 0.5, μ = 0.99, η = 0.5, l_av = 4.5, N = 60 (Fig. 5.5(d)), γ = 0.1."""
    cc = replace(CausalityConfig(window=400, n_lags=60, gamma=0.1, threshold=0.5), **causality)
    return PipelineConfig(causality=cc, link=LinkLengthConfig(mu=0.99, eta=0.5, l_av_m=4.5))


def _human(p: dict, source: int, gap: float, speed: float, sensing: float) -> dict:
    return {"kind": "human", "length": p["length"], "initial_gap": gap, "initial_speed": speed,
            "sensing_range": sensing,
            "range_policy": {"v_max": p["v_max"], "h_st": p["h_st"], "h_go": p["h_go"]},
            "links": [{"from": source, "alpha": p["alpha"], "beta": p["beta"], "delay": p["sigma"]}]}


def leader_profile(start_s: float = 0.0) -> dict:
    """The recorded leader profile (OpenACC handling file, vehicle 2 = its leader), from rest."""
    return {"kind": "csv", "path": str(DATA / LEADER_FILE), "column": LEADER_COLUMN, "dt": 0.1,
            "start": start_s}


def section54_network(params: list[dict], gaps: list[float], speeds: list[float], sensing_m: float,
                      lead: dict | None = None, dt: float = 0.01) -> dict:
    """Scenario mapping (for :func:`parse_network`): head + the given followers, each following its predecessor."""
    vehicles = [{"kind": "head", "length": 4.8, "profile": lead or leader_profile()}]
    for k, (p, g, v) in enumerate(zip(params, gaps, speeds)):
        vehicles.append(_human(p, k, g, v, sensing_m))
    return {"vehicles": vehicles, "dt": dt, "duration": 250.0}


def simulate_section54(duration_s: float = 250.0, sensing_m: float = 150.0, dt: float = 0.01) -> dict:
    """Fig. 5.5's run: vehicles 0-3 + observer 4; returns t, s, v (rows at 0.1 s) and the lengths."""
    params = SECTION54 + [OBSERVER]
    net = parse_network(section54_network(params, [1200.0, 26.0, 35.0, 30.0], [0.0] * 4, sensing_m, dt=dt))
    sim = ChainSimulator(net, make_profile(net.vehicles[0].profile), dt=dt)
    out = sim.run(duration_s, record_every=int(round(0.1 / dt)))
    out["lengths"] = sim.lengths
    out["collision"] = sim.collision
    return out


def simulate_cut_in(duration_s: float = 250.0, cut_in_s: float = 70.0, cut_speed: float = 15.0,
                    brake_from_s: float = 64.0, brake_mps2: float = -0.4, sensing_m: float = 150.0,
                    dt: float = 0.01) -> dict:
    """Fig. 5.6's run: 0, 2, 3, 4 in lane (gaps 26, 35, 30 m behind 0, from rest); vehicle 2 brakes at
    −0.4 m/s² in [64, 70) s; at 70 s vehicle 1 appears at 15 m/s in the middle of the gap 0→2 and follows 0
    by (5.36). Each phase is a new :class:`ChainSimulator` started from the last state (its constant-speed
    history covers the ≤ 0.2 s delays) on the time-shifted leader profile.

    Returned arrays always have 5 columns (0..4; vehicle 1 is NaN before the cut-in).
    """
    rec = int(round(0.1 / dt))
    p2, p3 = SECTION54[1], SECTION54[2]
    net1 = parse_network(section54_network([p2, p3, OBSERVER], [26.0, 35.0, 30.0], [0.0] * 3, sensing_m, dt=dt))
    lead = make_profile(net1.vehicles[0].profile)

    def shifted(t0):
        return lambda tt: lead(np.asarray(tt) + t0)

    sim = ChainSimulator(net1, lead, dt=dt)
    out1 = sim.run(brake_from_s, record_every=rec)
    simb = ChainSimulator(net1, shifted(brake_from_s), dt=dt, s0=sim.s, v0=sim.v,
                          external={1: lambda t, s, v: brake_mps2})
    outb = simb.run(cut_in_s - brake_from_s, record_every=rec)
    s, v = simb.s, simb.v
    l0, l1 = 4.8, SECTION54[0]["length"]
    gap02 = s[0] - l0 - s[1]
    s1 = s[0] - l0 - 0.5 * (gap02 - l1)
    net2 = parse_network(section54_network(SECTION54 + [OBSERVER], [1.0] * 4, [0.0] * 4, sensing_m, dt=dt))
    sim2 = ChainSimulator(net2, shifted(cut_in_s), dt=dt, s0=np.array([s[0], s1, s[1], s[2], s[3]]),
                          v0=np.array([v[0], cut_speed, v[1], v[2], v[3]]))
    out2 = sim2.run(duration_s - cut_in_s, record_every=rec)

    def widen(o):
        s5 = np.full((len(o["t"]), 5), np.nan)
        v5 = np.full_like(s5, np.nan)
        s5[:, [0, 2, 3, 4]], v5[:, [0, 2, 3, 4]] = o["s"], o["v"]
        return s5, v5

    sa, va = widen(out1)
    sb, vb = widen(outb)
    t = np.concatenate([out1["t"], brake_from_s + outb["t"][1:], cut_in_s + out2["t"][1:]])
    return {"t": t, "s": np.concatenate([sa, sb[1:], out2["s"][1:]]),
            "v": np.concatenate([va, vb[1:], out2["v"][1:]]), "lengths": sim2.lengths,
            "collision": sim.collision or simb.collision or sim2.collision, "gap02_at_cut_in": float(gap02)}


def run_pipeline(t: np.ndarray, s: np.ndarray, v: np.ndarray, observer: int, sender: int,
                 ahead_length: float, observer_length: float | None = None,
                 config: PipelineConfig | None = None, ahead_cols: np.ndarray | None = None) -> dict:
    """Feed a recorded chain to :class:`PerceptionPipeline` as the observer would see it at 10 Hz.

    The radar gap is s_{k−1} − l_{k−1} − s_k (``ahead_length`` = l_{k−1}); the sender tuple carries s_j − s_k
    (distance reference "observer"). ``ahead_cols`` optionally gives the index of the vehicle ahead per row
    (a cut-in changes nothing here: the vehicle ahead of the observer stays the same).
    Returns per-tick arrays (causal, lag, C, S, n̂, converged, prediction) and the last report.
    """
    pipe = PerceptionPipeline(config or section54_config())
    rows = {k: [] for k in ("causal", "lag", "conc", "disc", "n", "conv", "pred", "kappa")}
    rep = None
    cost = []
    for k in range(len(t)):
        a = observer - 1
        gap = s[k, a] - ahead_length - s[k, observer]
        senders = {}
        if np.isfinite(s[k, sender]):
            senders[sender] = (s[k, sender] - s[k, observer], v[k, sender])
        t0 = time.perf_counter()
        reps = pipe.update(float(t[k]), v[k, observer], v[k, a], gap, senders)
        cost.append(time.perf_counter() - t0)
        rep = reps.get(sender)
        if rep is None:
            for key in rows:
                rows[key].append(np.nan)
            continue
        rows["causal"].append(float(rep.causal))
        rows["lag"].append(rep.lag_phase)
        rows["conc"].append(rep.concentration)
        rows["disc"].append(rep.discrepancy)
        rows["n"].append(rep.link_length if rep.link_length else np.nan)
        rows["conv"].append(float(rep.converged))
        rows["pred"].append(rep.prediction_mps)
        rows["kappa"].append(rep.kappa)
    out = {k: np.asarray(x, float) for k, x in rows.items()}
    out["report"] = rep
    out["pipeline"] = pipe
    out["cost_s"] = np.asarray(cost)
    return out


# ---------------------------------------------------------------------------------------------- OpenACC
OPENACC_FILES = ["short_setting_dynamic_part4.csv", "long_setting_dynamic_part18.csv",
                 "medium_setting_dynamic_part8.csv", "short_setting_dynamic_part10.csv",
                 "no_ACC_handling_part22.csv"]
VEHICLE_LENGTH_M = 4.5     # stated length of every OpenACC car (the files carry none); l_av of §5.4


def read_openacc(path: Path) -> dict:
    """One OpenACC CSV → {'t': (T,), 'speed': {i: (T,)}, 'ivs': {i: (T,)}} (vehicle i, 1 = leader; NaN kept)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = [c.strip() for c in rows[5]]
    keep = [k for k, h in enumerate(header) if h and not h.startswith("Unnamed")]
    data = np.array([[float(r[k]) if k < len(r) and r[k].strip() else np.nan for k in keep]
                     for r in rows[6:] if r and any(c.strip() for c in r)])
    cols = {header[k]: data[:, m] for m, k in enumerate(keep)}
    speed = {int(h[5:]): cols[h] for h in cols if h.startswith("Speed")}
    ivs = {int(h[3:]): cols[h] for h in cols if h.startswith("IVS")}
    return {"t": cols["Time"] - cols["Time"][0], "speed": speed, "ivs": ivs, "name": path.name}


def openacc_cases(rec: dict, n_range=range(2, 6)) -> list[tuple[int, int, int]]:
    """(observer k, broadcaster j, n = (k−1) − j) with speeds of k, k−1, j and every IVS from j to k−1."""
    out = []
    for k in sorted(rec["speed"]):
        for n in n_range:
            j = k - 1 - n
            if j < 1 or any(m not in rec["speed"] for m in (k, k - 1, j)):
                continue
            if all(m in rec["ivs"] for m in range(j, k)):
                out.append((k, j, n))
    return out


def openacc_series(rec: dict, k: int, j: int, length: float = VEHICLE_LENGTH_M) -> dict:
    """The observer's view: own speed, radar (gap, speed of k−1), sender distance s_j − s_k, v_j."""
    d = sum(rec["ivs"][m] + length for m in range(j, k))
    return {"t": rec["t"], "own": rec["speed"][k], "ahead": rec["speed"][k - 1], "gap": rec["ivs"][k - 1],
            "dist": d, "vj": rec["speed"][j]}


def run_series(series: dict, config: PipelineConfig, sender_id=1) -> dict:
    """Run the pipeline over an observer series; returns the contract fields and per-tick arrays."""
    pipe = PerceptionPipeline(config)
    t = series["t"]
    causal, nhat = np.zeros(len(t)), np.zeros(len(t))
    rep = None
    cost = np.zeros(len(t))
    for m in range(len(t)):
        senders = {}
        if np.isfinite(series["vj"][m]) and np.isfinite(series["dist"][m]):
            senders[sender_id] = (series["dist"][m], series["vj"][m])
        c0 = time.perf_counter()
        reps = pipe.update(float(t[m]), series["own"][m], series["ahead"][m], series["gap"][m], senders)
        cost[m] = time.perf_counter() - c0
        rep = reps.get(sender_id)
        if rep is not None:
            causal[m] = rep.causal
            nhat[m] = rep.link_length
    tr = pipe.tracks.get(sender_id)
    first_conv = tr.first_converged if tr is not None else None
    known = nhat[nhat > 0]
    return {"causal_first_s": rep.first_causal_s if rep else None,
            "link_length": int(known[-1]) if len(known) else None,
            "link_length_final_tick": int(rep.link_length) if rep and rep.link_length else None,
            "link_converged_s": first_conv,
            "prediction_rms_mps": (None if not np.isfinite(tr.last_rms if tr else np.nan)
                                   else float(tr.last_rms)),
            "causal_fraction": float(causal.mean()), "final_causal": bool(rep.causal) if rep else False,
            "kappa": rep.kappa if rep else 1.0, "cost_us": float(np.median(cost) * 1e6),
            "n_series": nhat}


def openacc_config(calibrate: bool) -> PipelineConfig:
    """The §5.4 settings with N = 150 lags (15 s: n = 5 ACC cars at 1.5-2 s time gap lag ≈ 7-10 s)."""
    cfg = section54_config(n_lags=150)
    return replace(cfg, calibrate_h_av=calibrate, ahead_length_m=VEHICLE_LENGTH_M)


def _openacc_job(args):
    fname, k, j, n, kind, calibrate, shift_s, other = args
    rec = read_openacc(DATA / fname)
    ser = openacc_series(rec, k, j)
    if kind == "shifted":
        steps = int(round(shift_s / 0.1))
        ser["vj"] = np.roll(ser["vj"], steps)
    elif kind == "other_file":
        orec = read_openacc(DATA / other)
        src = orec["speed"][j] if j in orec["speed"] else orec["speed"][min(orec["speed"])]
        reps = int(np.ceil(len(ser["t"]) / len(src)))
        ser["vj"] = np.tile(src, reps)[:len(ser["t"])]
    res = run_series(ser, openacc_config(calibrate))
    res.pop("n_series")
    return {"file": fname, "observer": k, "sender": j, "n": n, "kind": kind, "calibrated": calibrate,
            "other": other if kind == "other_file" else None, **res}


def openacc_study(processes: int = 2, shift_s: float = 120.0, limit: int | None = None) -> list[dict]:
    """Every OpenACC case: true links (fixed and calibrated H_av) and the two negative controls."""
    jobs = []
    for f_idx, fname in enumerate(OPENACC_FILES):
        rec = read_openacc(DATA / fname)
        other = OPENACC_FILES[(f_idx + 1) % len(OPENACC_FILES)]
        for (k, j, n) in openacc_cases(rec)[:limit]:
            jobs.append((fname, k, j, n, "true", False, shift_s, other))
            jobs.append((fname, k, j, n, "true", True, shift_s, other))
            jobs.append((fname, k, j, n, "shifted", False, shift_s, other))
            jobs.append((fname, k, j, n, "other_file", False, shift_s, other))
    if processes > 1:
        from multiprocessing import Pool
        with Pool(processes) as pool:
            return pool.map(_openacc_job, jobs, chunksize=4)
    return [_openacc_job(jb) for jb in jobs]
