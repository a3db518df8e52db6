"""Offline reproduction of dissertation §5.4 (Figs. 5.4-5.6) and the OpenACC runs of issue 9 (ROS-free).

    python -m ccc_studies.perception_study [--out docs/figures/perception] [--gamma 1] [--skip-openacc]
    python -m ccc_studies.perception_study --openacc-only --openacc-gamma 0.1
    python -m ccc_studies.perception_study --benchmark

writes the figures, ``report.json`` (the issue's output contract per OpenACC run under "runs", every §5.4
number) and ``report.md`` (tables) into the output folder. Everything is deterministic (fixed seeds, fixed
data files). The OpenACC folder is shared/data/openacc beside the checkout or one of its parent folders
(:func:`ccc_ros.paths.shared_data`), or $CCC_OPENACC_DIR when set.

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
import os
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from ccc_ros.bag.link_events import switches
from ccc_ros.models.chain import ChainSimulator
from ccc_ros.models.profiles import make_profile
from ccc_ros.network import parse_network
from ccc_ros.perception.causality import CausalityConfig, CausalityDetector
from ccc_ros.perception.link_length import EmpiricalRangePolicy, LinkLengthConfig, LinkLengthEstimator
from ccc_ros.perception.pipeline import PerceptionPipeline, PipelineConfig

LEADER_FILE = "no_ACC_handling_part22.csv"


def openacc_file(name: str) -> Path:
    """The OpenACC recording ``name``: in $CCC_OPENACC_DIR when set, else found by :func:`ccc_ros.paths.shared_data`
    (FileNotFoundError naming the file and where it was looked for)."""
    if os.environ.get("CCC_OPENACC_DIR"):
        path = Path(os.environ["CCC_OPENACC_DIR"]) / name
        if not path.is_file():
            raise FileNotFoundError(f"{path}: no such OpenACC file (CCC_OPENACC_DIR is set)")
        return path
    from ..paths import shared_data
    return shared_data("openacc", (name,)) / name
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
    """§5.4 settings: Δ = 400, C̄ = 0.5, μ = 0.99, η = 0.5, l_av = 4.5, N = 60 (Fig. 5.5(d)), γ = 1."""
    cc = replace(CausalityConfig(window=400, n_lags=60, gamma=1.0, threshold=0.5), **causality)
    return PipelineConfig(causality=cc, link=LinkLengthConfig(mu=0.99, eta=0.5, l_av_m=4.5), method="paper")


def _human(p: dict, source: int, gap: float, speed: float, sensing: float) -> dict:
    return {"kind": "human", "length": p["length"], "initial_gap": gap, "initial_speed": speed,
            "sensing_range": sensing,
            "range_policy": {"v_max": p["v_max"], "h_st": p["h_st"], "h_go": p["h_go"]},
            "links": [{"from": source, "alpha": p["alpha"], "beta": p["beta"], "delay": p["sigma"]}]}


def leader_profile(start_s: float = 0.0) -> dict:
    """The recorded leader profile (OpenACC handling file, vehicle 2 = its leader), from rest."""
    return {"kind": "csv", "path": str(openacc_file(LEADER_FILE)), "column": LEADER_COLUMN, "dt": 0.1,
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
    return _simulate(section54_network(params, [1200.0, 26.0, 35.0, 30.0], [0.0] * 4, sensing_m, dt=dt),
                     duration_s)


def _simulate(scenario: dict, duration_s: float) -> dict:
    """Run a scenario mapping's chain; t, s, v recorded at 0.1 s, with the lengths and the collision (or None)."""
    net = parse_network(scenario)
    sim = ChainSimulator(net, make_profile(net.vehicles[0].profile), dt=net.dt)
    out = sim.run(duration_s, record_every=int(round(0.1 / net.dt)))
    out["lengths"] = sim.lengths
    out["collision"] = sim.collision
    return out


def cut_in_network(cut_in_s: float = 70.0, cut_speed: float = 15.0, brake_from_s: float = 64.0,
                   brake_mps2: float = -0.4, sensing_m: float = 150.0, dt: float = 0.01,
                   lead: dict | None = None) -> dict:
    """Fig. 5.6's scenario mapping: 0, 2, 3, 4 in the lane (gaps 26, 35, 30 m behind 0, from rest); vehicle 2
    brakes at −0.4 m/s² in [64, 70) s (a ``maneuvers`` entry); vehicle 1 drives in the next lane and cuts in
    at 70 s at 15 m/s in the middle of the gap 0→2 (``cut_in``), then follows 0 by (5.36)."""
    d = section54_network(SECTION54 + [OBSERVER], [1.0, 26.0, 35.0, 30.0], [0.0] * 4, sensing_m, lead=lead, dt=dt)
    for key in ("initial_gap", "initial_speed"):
        del d["vehicles"][1][key]
    d["vehicles"][1]["cut_in"] = {"time": cut_in_s, "speed": cut_speed}
    d["vehicles"][2]["maneuvers"] = [{"start": brake_from_s, "end": cut_in_s, "accel": brake_mps2}]
    return d


def simulate_cut_in(duration_s: float = 250.0, cut_in_s: float = 70.0, sensing_m: float = 150.0,
                    dt: float = 0.01) -> dict:
    """Fig. 5.6's run (:func:`cut_in_network`) in one :class:`ChainSimulator` — the same lane change the graph's
    sim runs; returns t, s, v (rows at 0.1 s, vehicle 1 NaN before its cut-in) and the lengths."""
    out = _simulate(cut_in_network(cut_in_s=cut_in_s, sensing_m=sensing_m, dt=dt), duration_s)
    out["s"][out["t"] < cut_in_s, 1] = np.nan
    out["v"][out["t"] < cut_in_s, 1] = np.nan
    return out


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
    return {"t": np.round(cols["Time"] - cols["Time"][0], 3), "speed": speed, "ivs": ivs, "name": path.name}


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
    return {"t": rec["t"], "own": rec["speed"][k], "ahead": rec["speed"][k - 1], "gap": rec["ivs"][k - 1],
            **openacc_heard(rec, k, j, length)}


def openacc_heard(rec: dict, k: int, j: int, length: float = VEHICLE_LENGTH_M) -> dict:
    """What observer k hears of broadcaster j: its distance s_j − s_k (the IVS of j..k−1 plus their lengths)
    and v_j."""
    return {"dist": sum(rec["ivs"][m] + length for m in range(j, k)), "vj": rec["speed"][j]}


def tiled(x: np.ndarray, length: int) -> np.ndarray:
    """``x`` repeated end to end and cut to ``length`` (a control sender's speed over a longer run)."""
    return np.tile(x, int(np.ceil(length / len(x))))[:length]


def run_series(series: dict, config: PipelineConfig, sender_id=1, others: dict | None = None) -> dict:
    """Run the pipeline over an observer series; returns the contract fields and per-tick arrays.

    The sender is offered at every tick where its speed exists (a NaN distance — an IVS sample missing
    somewhere between j and k — only pauses the estimator). First-causal and convergence times are read
    from the per-tick reports, so they survive a track that was forgotten and re-created. ``others``
    ({id: {"dist": …, "vj": …}} on the same time grid) are more broadcasters heard at the same time (they
    take part in the link-length fusion once causal); the returned fields are the sender's, and
    ``others[id]`` holds their per-tick ``causal_series`` and ``n_series``.
    """
    pipe = PerceptionPipeline(config)
    t = series["t"]
    causal, nhat, conv = np.zeros(len(t)), np.zeros(len(t)), np.zeros(len(t))
    cost = np.zeros(len(t))
    last_rms = float("nan")
    heard = [(sender_id, series)] + [(sid, o) for sid, o in (others or {}).items()]
    if sender_id in (others or {}):
        raise ValueError(f"others: holds the sender's own id {sender_id!r}")
    per = {sid: {"causal_series": np.zeros(len(t)), "n_series": np.zeros(len(t))} for sid, _ in heard[1:]}
    for m in range(len(t)):
        senders = {sid: (o["dist"][m], o["vj"][m]) for sid, o in heard if np.isfinite(o["vj"][m])}
        c0 = time.perf_counter()
        reps = pipe.update(float(t[m]), series["own"][m], series["ahead"][m], series["gap"][m], senders)
        cost[m] = time.perf_counter() - c0
        rep = reps.get(sender_id)
        if rep is not None:
            causal[m], nhat[m], conv[m] = rep.causal, rep.link_length, rep.converged
            tr = pipe.tracks[sender_id]
            if np.isfinite(tr.last_rms):
                last_rms = tr.last_rms
        for sid, rec in per.items():
            if sid in reps:
                rec["causal_series"][m], rec["n_series"][m] = reps[sid].causal, reps[sid].link_length
    known = nhat[nhat > 0]
    on = np.flatnonzero(causal > 0)
    cv = np.flatnonzero(conv > 0)
    return {"causal_first_s": float(t[on[0]]) if len(on) else None,
            "link_length": int(known[-1]) if len(known) else None,
            "link_length_at_convergence": int(nhat[cv[0]]) if len(cv) else None,
            "link_converged_s": float(t[cv[0]]) if len(cv) else None,
            "prediction_rms_mps": float(last_rms) if np.isfinite(last_rms) else None,
            "causal_fraction": float(causal.mean()), "final_causal": bool(causal[-1]),
            "kappa": (pipe.calibrator.kappa if pipe.calibrator is not None
                      else pipe.spacing.kappa if pipe.spacing is not None else 1.0),
            "penetration": pipe.spacing.penetration if pipe.spacing is not None else None,
            "cost_us": float(np.median(cost) * 1e6), "n_series": nhat, "causal_series": causal, "cost_series": cost,
            "others": per}


def lap_period_s(path: Path, min_s: float = 30.0, radius_m: float = 15.0) -> float:
    """Time the leader needs to come back within ``radius_m`` of where it started (closed test tracks)."""
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    header = [c.strip() for c in rows[5]]
    lead = min(int(h[5:]) for h in header if h.startswith("Speed"))
    ie, iN = header.index(f"E{lead}"), header.index(f"N{lead}")
    e = np.array([float(r[ie]) if r[ie].strip() else np.nan for r in rows[6:] if r])
    n = np.array([float(r[iN]) if r[iN].strip() else np.nan for r in rows[6:] if r])
    d = np.hypot(e - e[0], n - n[0])
    idx = np.flatnonzero((d < radius_m) & (np.arange(len(d)) * 0.1 > min_s))
    return float(idx[0] * 0.1) if len(idx) else math.nan


OPENACC_GAMMA = [1.0]      # γ of the OpenACC runs (set by main's --openacc-gamma before the pool forks)


def openacc_config(calibrate: bool, gamma: float | None = None) -> PipelineConfig:
    """The §5.4 settings with N = 150 lags (15 s: n = 5 ACC cars at 1.5-2 s time gap lag ≈ 7-10 s)."""
    cfg = section54_config(n_lags=150, gamma=OPENACC_GAMMA[0] if gamma is None else gamma)
    return replace(cfg, calibrate_h_av=calibrate, ahead_length_m=VEHICLE_LENGTH_M)


def _openacc_job(args):
    fname, k, j, n, kind, calibrate, shift_s, other = args
    rec = read_openacc(openacc_file(fname))
    ser = openacc_series(rec, k, j)
    if kind in ("shifted", "shifted_lap"):
        steps = int(round(shift_s / 0.1))
        ser["vj"] = np.roll(ser["vj"], steps)
    elif kind == "other_file":
        orec = read_openacc(openacc_file(other))
        src = orec["speed"][j] if j in orec["speed"] else orec["speed"][min(orec["speed"])]
        ser["vj"] = tiled(src, len(ser["t"]))
    res = run_series(ser, openacc_config(calibrate))
    for key in ("n_series", "causal_series", "cost_series"):
        res.pop(key)
    return {"file": fname, "observer": k, "sender": j, "n": n, "kind": kind, "calibrated": calibrate,
            "other": other if kind == "other_file" else None,
            "shift_s": shift_s if kind.startswith("shifted") else None, **res}


def openacc_study(processes: int = 2, shift_s: float = 120.0, limit: int | None = None) -> list[dict]:
    """Every OpenACC case: true links (fixed and calibrated H_av) and three negative controls: the sender
    shifted (circularly) by ``shift_s``, shifted by 1.5 laps of the closed track (the tracks are loops of
    80-145 s per lap, so a shift near a whole lap leaves the lap-periodic speed pattern almost in phase),
    and the sender's speed taken from another file."""
    jobs = []
    for f_idx, fname in enumerate(OPENACC_FILES):
        rec = read_openacc(openacc_file(fname))
        other = OPENACC_FILES[(f_idx + 1) % len(OPENACC_FILES)]
        lap = lap_period_s(openacc_file(fname))
        for (k, j, n) in openacc_cases(rec)[:limit]:
            jobs.append((fname, k, j, n, "true", False, shift_s, other))
            jobs.append((fname, k, j, n, "true", True, shift_s, other))
            jobs.append((fname, k, j, n, "shifted", False, shift_s, other))
            jobs.append((fname, k, j, n, "shifted_lap", False, round(1.5 * lap, 1), other))
            jobs.append((fname, k, j, n, "other_file", False, shift_s, other))
    if processes > 1:
        from multiprocessing import Pool
        with Pool(processes) as pool:
            return pool.map(_openacc_job, jobs, chunksize=4)
    return [_openacc_job(jb) for jb in jobs]


# ---------------------------------------------------------------------------------------------- cost
def benchmark(repeats: int = 3000) -> dict:
    """Cost per 10 Hz update of the detector (N = 60 and 150, Δ = 400) and the estimator, the identifier's
    fit time for n̂ = 1..5 (first fit of an order includes building its candidate pool), and the pipeline's
    CPU share with 10 causal senders."""
    from ccc_ros.perception.identifier import IdentifierConfig, NetworkIdentifier
    t = np.arange(repeats + 600) * 0.1
    vj = 12 + 2 * np.sin(0.3 * t) + np.sin(0.8 * t)
    vi = np.r_[np.full(30, vj[0]), vj[:-30]]
    res = {}
    for n_lags in (60, 150):
        det = CausalityDetector(CausalityConfig(window=400, n_lags=n_lags))
        for k in range(600):
            det.update(vi[k], vj[k])
        c0 = time.perf_counter()
        for k in range(600, 600 + repeats):
            det.update(vi[k], vj[k])
        res[f"detector_us_N{n_lags}"] = (time.perf_counter() - c0) / repeats * 1e6
    est = LinkLengthEstimator(LinkLengthConfig(), EmpiricalRangePolicy())
    c0 = time.perf_counter()
    est.h_av(10.0)                                            # builds (and caches) the H_av table
    res["h_av_table_build_s"] = time.perf_counter() - c0
    c0 = time.perf_counter()
    for k in range(repeats):
        est.update(60.0 + vi[k], vj[k], vi[k])
    res["estimator_us"] = (time.perf_counter() - c0) / repeats * 1e6
    idf = NetworkIdentifier(IdentifierConfig())
    for n in range(1, 6):
        c0 = time.perf_counter()
        idf.fit(vj[:401], vi[:401], 2 * n)
        first = time.perf_counter() - c0
        c0 = time.perf_counter()
        idf.fit(vj[100:501], vi[100:501], 2 * n)
        res[f"identifier_fit_s_n{n}"] = {"first": first, "cached_pool": time.perf_counter() - c0}
    pipe = PerceptionPipeline(section54_config())
    ticks = 1200
    c0 = time.process_time()
    for k in range(ticks):
        pipe.update(k * 0.1, vi[k], vi[k], 20.0,
                    {sid: (100.0 + 25 * sid, vj[k]) for sid in range(10)})
    cpu = time.process_time() - c0
    res["pipeline_10_senders_cpu_s_per_tick"] = cpu / ticks
    res["pipeline_10_senders_cpu_share_at_10Hz"] = cpu / (ticks * 0.1)
    res["posterior_chain_us_per_tick"] = posterior_chain_cost()
    return res


def posterior_chain_cost(broadcasters: int = 9, ticks: int = 300) -> dict:
    """CPU per 10 Hz tick of the link posterior with every broadcaster causal (one car apart, spacings
    breathing ±10 %): the segment samples plus every broadcaster's n̂ — uniform segment prior, learnt
    penetration (10 values of p), both recomputed on every tick (``refresh_s`` 0), and the learnt one at
    the default refresh (once a second while the chain keeps its broadcasters); ratios measured in the same
    process."""
    from ccc_ros.perception.link_posterior import LinkPosteriorConfig, LinkPosteriorEstimator, PlatoonSpacing
    out = {}
    learnt = LinkPosteriorConfig.DEFAULT_PENETRATION_PRIOR_MEAN
    for name, pm, refresh in (("uniform", 0.0, 0.0), ("learnt", learnt, 0.0),
                              ("learnt_refresh_1s", learnt, LinkPosteriorConfig.refresh_s)):
        sp = PlatoonSpacing(LinkPosteriorConfig(own_gap_is_traffic=False, penetration_prior_mean=pm,
                                                refresh_s=refresh))
        base = sp.spacing(20.0)
        ests = [LinkPosteriorEstimator(sp, j, observe=False) for j in range(1, broadcasters + 1)]
        c0 = time.process_time()
        for k in range(ticks):
            scale = 1.2 * (1 + 0.1 * math.sin(0.05 * k))
            sp.observe_senders({j: (j * scale * base, 20.0) for j in range(1, broadcasters + 1)}, 20.0)
            for e in ests:
                e.estimate
        out[name] = (time.process_time() - c0) / ticks * 1e6
    out["ratio_learnt_uniform"] = out["learnt"] / out["uniform"]
    out["ratio_refresh_every_tick"] = out["learnt_refresh_1s"] / out["learnt"]
    return out


# ---------------------------------------------------------------------------------------------- §5.4
def influence_onset(run: dict, sensing_m: float, dt: float = 0.01, threshold_mps: float = 0.05) -> float:
    """First time vehicle 0 changes v3: v3 against a twin run where vehicle 0 starts 10⁶ m ahead."""
    params = SECTION54 + [OBSERVER]
    net = parse_network(section54_network(params, [1.0e6, 26.0, 35.0, 30.0], [0.0] * 4, sensing_m, dt=dt))
    twin = ChainSimulator(net, make_profile(net.vehicles[0].profile), dt=dt).run(
        float(run["t"][-1]), record_every=int(round(0.1 / dt)))
    diff = np.abs(run["v"][:, 3] - twin["v"][:, 3])
    idx = np.flatnonzero(diff > threshold_mps)
    return float(run["t"][idx[0]]) if len(idx) else math.nan


def catch_up_time(run: dict, gap_m: float = 50.0) -> float:
    """First time the gap 0→1 falls below ``gap_m``."""
    g = run["s"][:, 0] - 4.8 - run["s"][:, 1]
    idx = np.flatnonzero(g < gap_m)
    return float(run["t"][idx[0]]) if len(idx) else math.nan


def summarise(run: dict, out: dict, cut_in_s: float | None = None) -> dict:
    """Detection / convergence numbers of one §5.4 pipeline run."""
    t = run["t"]
    on, off = switches(t, out["causal"])
    conv_on, _ = switches(t, out["conv"])
    n = out["n"]
    res = {"t1_causal_s": on[0] if on else None, "t2_converged_s": conv_on[0] if conv_on else None,
           "indicator_on_s": on, "indicator_off_s": off, "n_final": None, "prediction_rms_mps": None}
    known = n[np.isfinite(n)]
    res["n_final"] = int(known[-1]) if len(known) else None
    tr = out["pipeline"].tracks.get(0)
    if tr is not None and np.isfinite(tr.last_rms):
        res["prediction_rms_mps"] = float(tr.last_rms)
    if cut_in_s is not None:
        before = n[(t < cut_in_s) & np.isfinite(n)]
        res["n_before_cut_in"] = int(before[-1]) if len(before) else None
        res["drop_after_cut_in_s"] = next((x for x in off if x >= cut_in_s), None)
        res["recover_after_cut_in_s"] = next((x for x in on if x > cut_in_s), None)
        res["converged_after_cut_in_s"] = next((x for x in conv_on if x > cut_in_s), None)
        after = np.flatnonzero((t > cut_in_s) & (n == 3))
        res["n_is_3_after_cut_in_s"] = float(t[after[0]]) if len(after) else None
    return res


def plot_fig55(path: Path, run: dict, out: dict, title: str) -> None:
    """The eight panels of Fig. 5.5 / 5.6 as one PNG."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    t, v = run["t"], run["v"]
    fig, ax = plt.subplots(4, 2, figsize=(11, 11))
    ax = ax.ravel()
    for i, c in zip(range(4), ("k", "tab:blue", "tab:green", "tab:red")):
        ax[0].plot(t, v[:, i], c, lw=1, label=f"v{i}")
    ax[0].set(ylabel="speed [m/s]", title="(a) velocities"); ax[0].legend(fontsize=7)
    ax[1].plot(t, out["causal"], "k"); ax[1].set(ylim=(-0.5, 1.5), ylabel="R_3,0", title="(b) indicator (5.12)")
    lag = np.where(out["causal"] > 0, out["lag"], np.nan)
    ax[2].plot(t, lag, "k."); ax[2].set(ylabel="lag [s]", title="(c) lag phase argmax P (while R = 1)")
    det = out["pipeline"].tracks[0].detector
    ax[3].barh(det.config.lags_s, det.P, height=det.config.dtau_s, color="k")
    ax[3].set(xlabel=f"P(τ) at t = {t[-1]:.0f} s", ylabel="τ [s]", title="(d) distribution (5.7)")
    ax[4].plot(t, out["disc"], "k", lw=0.8); ax[4].set(ylabel="S", title="(e) discrepancy (5.13)")
    ax[5].plot(t, out["conc"], "k"); ax[5].axhline(det.config.threshold, ls="-.", c="gray")
    ax[5].set(ylabel="C", title="(f) concentration (5.11)")
    ax[6].plot(t, out["n"], "k"); ax[6].set(ylim=(0, 5), ylabel="n̂", title="(g) link length (5.26)")
    ax[7].plot(t, v[:, 3], "tab:red", lw=1, label="v3")
    ax[7].plot(t, out["pred"], "k--", lw=1, label="v̂3 (5.27)")
    ax[7].set(ylabel="speed [m/s]", title="(h) identifier prediction"); ax[7].legend(fontsize=7)
    for a in ax:
        if a is not ax[3]:
            a.set_xlabel("t [s]")
        a.grid(alpha=0.3)
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def plot_fig54(path: Path) -> None:
    """Fig. 5.4: range policies of vehicles 1-3 and the empirical H_av."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from ccc_ros.perception.link_length import inverse_range_policy
    v = np.linspace(0, 30, 301)
    fig, ax = plt.subplots(figsize=(5, 3.5))
    for k, p in enumerate(SECTION54, 1):
        ax.plot(v, inverse_range_policy(v, p["v_max"], p["h_st"], p["h_go"]), label=f"H{k}")
    ax.plot(v, EmpiricalRangePolicy()(v), "k--", label="H_av (10,000 samples)")
    ax.set(xlabel="v [m/s]", ylabel="H(v) [m]"); ax.legend(); ax.grid(alpha=0.3)
    fig.tight_layout(); fig.savefig(path, dpi=90); plt.close(fig)


def identifier_ablation(run: dict, t_fit_s: float, order: int = 6) -> list[dict]:
    """Fit v0 → v3 on [t_fit − 40 s, t_fit] of a §5.4 run with variants of the open choices; report J, the
    in-window RMS, the free-run prediction RMS over the rest of the run, the DC gain and the fit time."""
    from ccc_ros.perception.identifier import IdentifierConfig, ModelPredictor, NetworkIdentifier
    t, v = run["t"], run["v"]
    k1 = int(np.searchsorted(t, t_fit_s)) + 1
    u, y = v[k1 - 401:k1, 0], v[k1 - 401:k1, 3]
    base = IdentifierConfig()
    variants = {"default": base,
                "paper roots: |z| in [0, 1), real part in (-1, 1)": replace(base, magnitude=(0.0, 0.999)),
                "random θ_b start (paper)": replace(base, init="random"),
                "random θ_b start, L = 600": replace(base, init="random", iterations=600),
                "no cluster refinement (paper)": replace(base, refine=False),
                "refinement over the best cluster only": replace(base, refine_clusters=1),
                "K = 10": replace(base, clusters=10),
                "M = 1000, K = 20": replace(base, pool=1000, clusters=20),
                "c1 = 0 (no peak term)": replace(base, c1=0.0),
                "c1 = 0.2": replace(base, c1=0.2),
                "c2 = 0.05": replace(base, c2=0.05)}
    rows = []
    for name, cfg in variants.items():
        idf = NetworkIdentifier(cfg)
        idf.representatives(order)
        c0 = time.perf_counter()
        m = idf.fit(u, y, order)
        fit_s = time.perf_counter() - c0
        pred = ModelPredictor(m, y, u)
        yp = np.array([pred.step(x) for x in v[k1:, 0]])
        rows.append({"variant": name, "J": m.cost, "rms_window_mps": m.rms_mps,
                     "rms_prediction_mps": float(np.sqrt(np.mean((yp - v[k1:, 3]) ** 2))),
                     "dc_gain": m.dc_gain, "fit_s": fit_s,
                     "max_root": float(np.max(np.abs(np.roots(np.r_[1.0, m.a]))))})
    return rows


def sensitivity(base: dict, cut: dict, grid: list[dict]) -> list[dict]:
    """§5.4 numbers for each causality setting in ``grid`` (base run and cut-in run)."""
    rows = []
    for kw in grid:
        cfg = section54_config(**kw)
        ob = run_pipeline(base["t"], base["s"], base["v"], 4, 0, SECTION54[2]["length"], config=cfg)
        oc = run_pipeline(cut["t"], cut["s"], cut["v"], 4, 0, SECTION54[2]["length"], config=cfg)
        rows.append({"settings": kw, "base": summarise(base, ob), "cut_in": summarise(cut, oc, 70.0)})
    return rows


def main(argv: list[str] | None = None) -> int:
    """Run the whole study and write figures + report.json + report.md."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="docs/figures/perception")
    ap.add_argument("--gamma", type=float, default=1.0, help="γ of (5.8) for the main §5.4 figures")
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--skip-openacc", action="store_true")
    ap.add_argument("--benchmark", action="store_true", help="only print the cost benchmark")
    ap.add_argument("--openacc-only", action="store_true", help="only the OpenACC runs (report_openacc.*)")
    ap.add_argument("--openacc-gamma", type=float, default=1.0, help="γ of (5.8) for the OpenACC runs")
    args = ap.parse_args(argv)
    if args.benchmark:
        print(json.dumps(benchmark(), indent=1))
        return 0
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    OPENACC_GAMMA[0] = args.openacc_gamma
    if args.openacc_only:
        rows = openacc_study(processes=args.processes)
        tag = f"report_openacc_gamma{args.openacc_gamma:g}"
        (out_dir / f"{tag}.json").write_text(json.dumps(_clean({"gamma": args.openacc_gamma, "openacc": rows,
                                                                "runs": contract_runs(rows)}),
                                                        indent=1, default=_json))
        text = "\n".join([f"# OpenACC runs with γ = {args.openacc_gamma:g} (generated by study.py --openacc-only)"]
                         + openacc_tables(rows)) + "\n"
        (out_dir / f"{tag}.md").write_text(text)
        print(text)
        return 0
    report: dict = {"paper": {"t1_s": PAPER_T1_S, "t2_s": PAPER_T2_S}}
    t0 = time.time()
    plot_fig54(out_dir / "fig5_4_h_av.png")
    # --- §5.4 main runs
    base = simulate_section54(sensing_m=150.0)
    cut = simulate_cut_in(sensing_m=150.0)
    cfg = section54_config(gamma=args.gamma)
    ob = run_pipeline(base["t"], base["s"], base["v"], 4, 0, SECTION54[2]["length"], config=cfg)
    oc = run_pipeline(cut["t"], cut["s"], cut["v"], 4, 0, SECTION54[2]["length"], config=cfg)
    plot_fig55(out_dir / "fig5_5.png", base, ob, f"§5.4 (Fig. 5.5): Δ = 400, N = 60, γ = {args.gamma}, C̄ = 0.5, "
               "μ = 0.99, η = 0.5, sensing range 150 m")
    plot_fig55(out_dir / "fig5_6_cut_in.png", cut, oc, f"§5.4 cut-in (Fig. 5.6): vehicle 1 cuts in at 70 s, "
               f"γ = {args.gamma}")
    main_base = summarise(base, ob)
    main_base["influence_onset_s"] = influence_onset(base, 150.0)
    main_base["catch_up_s"] = catch_up_time(base)
    main_base["cost_us_median"] = float(np.median(ob["cost_s"]) * 1e6)
    report["section54"] = {"gamma": args.gamma, "base": main_base, "cut_in": summarise(cut, oc, 70.0)}
    if main_base["t2_converged_s"] is not None:
        report["identifier_ablation"] = identifier_ablation(base, main_base["t2_converged_s"])
    # --- sensing range
    sens = []
    for rng_m in (100.0, 150.0, 200.0, math.inf):
        run = simulate_section54(sensing_m=rng_m)
        o = run_pipeline(run["t"], run["s"], run["v"], 4, 0, SECTION54[2]["length"], config=cfg)
        row = summarise(run, o)
        row.update(sensing_m=rng_m, catch_up_s=catch_up_time(run), influence_onset_s=influence_onset(run, rng_m),
                   v1_at_60s=float(run["v"][600, 1]))
        sens.append(row)
    report["sensing_range"] = sens
    # --- restart rule on the discrepancy (5.13)
    rows = []
    for thr, hold in ((0.5, 2.0), (0.3, 1.0), (1.0, 2.0), (math.inf, 2.0)):
        c2 = replace(cfg, discrepancy_threshold=thr, discrepancy_hold_s=hold)
        o = run_pipeline(cut["t"], cut["s"], cut["v"], 4, 0, SECTION54[2]["length"], config=c2)
        rows.append({"threshold": thr, "hold_s": hold, **summarise(cut, o, 70.0)})
    report["discrepancy_rule"] = rows
    # --- causality settings
    grid = [dict(gamma=g, n_lags=n, window=w) for w in (200, 400) for n in (60, 150) for g in (0.1, 1.0, 10.0)]
    report["sensitivity"] = sensitivity(base, cut, grid)
    print(f"§5.4 done in {time.time() - t0:.0f} s", flush=True)
    # --- OpenACC
    if not args.skip_openacc:
        rows = openacc_study(processes=args.processes)
        report["openacc"] = rows
        report["runs"] = contract_runs(rows)
        print(f"OpenACC done in {time.time() - t0:.0f} s", flush=True)
    (out_dir / "report.json").write_text(json.dumps(_clean(report), indent=1, default=_json))
    (out_dir / "report.md").write_text(markdown_report(report))
    print((out_dir / "report.md").read_text())
    return 0


def contract_runs(rows: list[dict]) -> dict:
    """Issue 9's output contract per OpenACC run: {"<file>|observer=<k>|<fixed|calibrated>|<kind>":
    {"senders": {"<j>": {causal_first_s, link_length, link_converged_s, prediction_rms_mps}}}} (times from
    the start of the file; j = the broadcaster's platoon position, 1 = leader)."""
    runs: dict = {}
    for r in rows:
        key = f"{r['file']}|observer={r['observer']}|{'calibrated' if r['calibrated'] else 'fixed'}|{r['kind']}"
        runs.setdefault(key, {"senders": {}})["senders"][str(r["sender"])] = {
            k: r[k] for k in ("causal_first_s", "link_length", "link_converged_s", "prediction_rms_mps")}
    return runs


def _clean(x):
    """Strict JSON: non-finite floats become "inf"/"-inf"/null."""
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else (None if math.isnan(x) else ("inf" if x > 0 else "-inf"))
    return x


def _json(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return str(x)


def _f(x, fmt="{:.1f}"):
    return "—" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt.format(x)


def markdown_report(rep: dict) -> str:
    """Tables of the study (generated; docs/perception.md discusses them)."""
    L = ["# Perception study — generated by `python -m ccc_studies.perception_study`", ""]
    s = rep["section54"]
    b, c = s["base"], s["cut_in"]
    L += [f"## §5.4 (γ = {s['gamma']}, Δ = 400, N = 60, C̄ = 0.5, μ = 0.99, η = 0.5, sensing range 150 m)", "",
          "| quantity | this run | paper |", "|---|---|---|",
          f"| vehicle 0 starts to change v3 (twin-run onset) | {_f(b['influence_onset_s'])} s | ≈ 56 s (t1 − 40 s) |",
          f"| gap 0→1 below 50 m | {_f(b['catch_up_s'])} s | ≈ 50–70 s (Fig. 5.5a zoom) |",
          f"| t1 first causal | {_f(b['t1_causal_s'])} s | 96.4 s |",
          f"| t2 link length converged | {_f(b['t2_converged_s'])} s | 100.9 s |",
          f"| t1 − onset | {_f(_sub(b['t1_causal_s'], b['influence_onset_s']))} s | ≈ 40 s |",
          f"| n̂ final | {b['n_final']} | 3 |",
          f"| identifier prediction RMS of v3 after t2 | {_f(b['prediction_rms_mps'], '{:.3f}')} m/s | small |",
          f"| indicator switches on / off | {b['indicator_on_s']} / {b['indicator_off_s']} | on once |",
          f"| pipeline cost per 10 Hz tick (median) | {_f(b['cost_us_median'], '{:.0f}')} µs | — |", "",
          "Cut-in (vehicle 1 cuts in at 70 s):", "",
          "| quantity | this run | paper |", "|---|---|---|",
          f"| first causal (platoon 0,2,3 from rest) | {_f(c['t1_causal_s'])} s | on at the beginning |",
          f"| n̂ before the cut-in | {c['n_before_cut_in']} | 2 |",
          f"| indicator drops after 70 s | {_f(c['drop_after_cut_in_s'])} s | shortly after 70 s |",
          f"| indicator back on | {_f(c['recover_after_cut_in_s'])} s | — |",
          f"| n̂ = 3 first after the cut-in | {_f(c['n_is_3_after_cut_in_s'])} s | — |",
          f"| converged after the cut-in | {_f(c['converged_after_cut_in_s'])} s | ≈ 10 s after re-detection |",
          f"| n̂ final | {c['n_final']} | 3 |",
          f"| prediction RMS | {_f(c['prediction_rms_mps'], '{:.3f}')} m/s | small |", ""]
    L += ["## Sensing range of the relative-speed term (γ as above)", "",
          "| range [m] | v1 at 60 s [m/s] | gap 0→1 < 50 m | onset on v3 | t1 | t2 | n̂ |", "|---|---|---|---|---|---|---|"]
    for r in rep["sensing_range"]:
        L.append(f"| {float(r['sensing_m']):g} | {r['v1_at_60s']:.1f} | {_f(r['catch_up_s'])} | {_f(r['influence_onset_s'])} "
                 f"| {_f(r['t1_causal_s'])} | {_f(r['t2_converged_s'])} | {r['n_final']} |")
    if "discrepancy_rule" in rep:
        L += ["", "## Restart on the discrepancy (cut-in run): S > threshold for hold seconds", "",
              "| threshold | hold [s] | drop after 70 s | back on | converged after cut-in |", "|---|---|---|---|---|"]
        for r in rep["discrepancy_rule"]:
            L.append(f"| {float(r['threshold']):g} | {r['hold_s']} | {_f(r['drop_after_cut_in_s'])} "
                     f"| {_f(r['recover_after_cut_in_s'])} | {_f(r['converged_after_cut_in_s'])} |")
    L += ["", "## Sensitivity to the causality settings (§5.4 base run and cut-in)", "",
          "| Δ | N | γ | t1 | t2 | n̂ | RMS | cut-in: first on | drop | back on | n̂ before → final | converged after |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rep["sensitivity"]:
        k, bb, cc = r["settings"], r["base"], r["cut_in"]
        L.append(f"| {k['window']} | {k['n_lags']} | {k['gamma']} | {_f(bb['t1_causal_s'])} | {_f(bb['t2_converged_s'])} "
                 f"| {bb['n_final']} | {_f(bb['prediction_rms_mps'], '{:.3f}')} | {_f(cc['t1_causal_s'])} "
                 f"| {_f(cc['drop_after_cut_in_s'])} | {_f(cc['recover_after_cut_in_s'])} "
                 f"| {cc['n_before_cut_in']} → {cc['n_final']} | {_f(cc['converged_after_cut_in_s'])} |")
    if "identifier_ablation" in rep:
        L += ["", "## Identifier choices (v0 → v3, N = 6, fitted on the 40 s before t2, predicted to 250 s)", "",
              "| variant | J (5.29) | RMS in window [m/s] | RMS free-run prediction [m/s] | DC gain | max root | fit [s] |",
              "|---|---|---|---|---|---|---|"]
        for r in rep["identifier_ablation"]:
            L.append(f"| {r['variant']} | {r['J']:.4f} | {r['rms_window_mps']:.3f} | {r['rms_prediction_mps']:.3f} "
                     f"| {r['dc_gain']:.3f} | {r['max_root']:.3f} | {r['fit_s']:.2f} |")
    if "openacc" in rep:
        L += openacc_tables(rep["openacc"])
    return "\n".join(L) + "\n"


def _sub(a, b):
    return None if a is None or b is None or not math.isfinite(b) else a - b


def openacc_tables(rows: list[dict]) -> list[str]:
    """Per-case table and summary per n, fixed vs calibrated H_av, and the negative controls."""
    L = ["", f"## OpenACC (observer k, radar to k−1, one broadcaster j, n = (k−1) − j; Δ = 400, N = 150, "
         f"γ = {OPENACC_GAMMA[0]:g})", ""]
    true = [r for r in rows if r["kind"] == "true"]
    L += ["| n | cases | detected | first causal (median) [s] | n̂ = n fixed H_av | n̂ = n calibrated | "
          "converged (median) fixed / cal [s] | RMS median [m/s] |", "|---|---|---|---|---|---|---|---|"]
    for n in range(2, 6):
        fx = [r for r in true if r["n"] == n and not r["calibrated"]]
        cl = [r for r in true if r["n"] == n and r["calibrated"]]
        if not fx:
            continue
        det = [r for r in fx if r["causal_first_s"] is not None]
        L.append(f"| {n} | {len(fx)} | {len(det)} | {_f(_med([r['causal_first_s'] for r in det]))} "
                 f"| {sum(r['link_length'] == n for r in fx)} | {sum(r['link_length'] == n for r in cl)} "
                 f"| {_f(_med([r['link_converged_s'] for r in fx]))} / {_f(_med([r['link_converged_s'] for r in cl]))} "
                 f"| {_f(_med([r['prediction_rms_mps'] for r in fx]), '{:.2f}')} |")
    fx = [r for r in true if not r["calibrated"]]
    cl = [r for r in true if r["calibrated"]]
    L.append(f"| all | {len(fx)} | {sum(r['causal_first_s'] is not None for r in fx)} | | "
             f"{sum(r['link_length'] == r['n'] for r in fx)} | {sum(r['link_length'] == r['n'] for r in cl)} | | |")
    L += ["", "Negative controls (must never be causal):", "", "| control | cases | ever marked causal |", "|---|---|---|"]
    for kind, label in (("shifted", "sender shifted by 120 s (≈ 1.1 laps on the 109 s loops)"),
                        ("shifted_lap", "sender shifted by 1.5 laps (120-216 s)"),
                        ("other_file", "sender from another file")):
        rs = [r for r in rows if r["kind"] == kind]
        L.append(f"| {label} | {len(rs)} | {sum(r['causal_first_s'] is not None for r in rs)} |")
    L += ["", "Per case (fixed H_av | calibrated H_av):", "",
          "| file | k | j | n | first causal [s] | n̂ fixed | n̂ cal | κ | converged fixed / cal [s] | RMS [m/s] "
          "| shifted 120 s: causal at | shifted 1.5 laps | other file |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    index = {(r["file"], r["observer"], r["sender"], r["kind"], r["calibrated"]): r for r in rows}
    for r in fx:
        key = (r["file"], r["observer"], r["sender"])
        c = index.get(key + ("true", True), {})
        sh = index.get(key + ("shifted", False), {})
        ot = index.get(key + ("other_file", False), {})
        sl = index.get(key + ("shifted_lap", False), {})
        L.append(f"| {r['file'].replace('.csv', '')} | {r['observer']} | {r['sender']} | {r['n']} "
                 f"| {_f(r['causal_first_s'])} | {r['link_length'] or '—'} | {c.get('link_length') or '—'} "
                 f"| {c.get('kappa', 1.0):.2f} | {_f(r['link_converged_s'])} / {_f(c.get('link_converged_s'))} "
                 f"| {_f(r['prediction_rms_mps'], '{:.2f}')} | {_f(sh.get('causal_first_s'))} "
                 f"| {_f(sl.get('causal_first_s'))} | {_f(ot.get('causal_first_s'))} |")
    return L


def _med(xs):
    xs = [x for x in xs if x is not None and math.isfinite(x)]
    return float(np.median(xs)) if xs else None


if __name__ == "__main__":
    raise SystemExit(main())
