"""Perception on real traffic: both methods over every OpenACC file and every road-experiment platoon file (issue 8).

    python -m ccc_studies.real_traffic [--out docs/figures/real_traffic] [--processes 2]
                                       [--excerpt SECONDS] [--limit N]

For every observer k and broadcaster j of a file with true link length n = (k − 1) − j in 2..5 (the cars in
between are silent), the observer's view at 10 Hz — own speed, radar gap and speed of k − 1, the BSM
distance s_j − s_k and v_j, with the recorded packet losses — runs through :class:`PerceptionPipeline` with
``method="paper"`` ((5.1)-(5.26)) and with ``method="posterior"`` (significance test + integer posterior),
and once more with v_j taken from another file of the same dataset (the negative control: a plausible
distance, an unrelated vehicle). The posterior runs a third time with the broadcaster j + 1 heard too
(fusion: its segment to j is one spacing of the cars in between), and two hindsight rules per case bound what
one broadcaster can tell (:func:`hindsight_link_lengths`). Writes report.json (every case), report.md (tables per
dataset, method and n) and PNGs. The identifier (5.27)-(5.35) is off here: the report measures relevance and
link length.

Metrics per case: detected (causal at any time), detection delay from the first informative speed change
of v_j (a 1 m/s change within 10 s), final link length, the fraction of time after detection with the
right n̂, settling time (from detection to the start of the last stretch with the right n̂), cost per update.
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ccc_ros.perception import METHODS as _METHODS
from ccc_ros.perception.link_length import population_spacing
from ccc_ros.perception.link_posterior import LinkPosteriorConfig
from ccc_ros.perception.pipeline import PipelineConfig
from .perception_study import (OPENACC_FILES, VEHICLE_LENGTH_M, openacc_cases, openacc_heard, openacc_series,
                               read_openacc, run_series, tiled)

SHARED = Path(__file__).resolve().parents[2].parent / "shared" / "data"
OPENACC = Path(os.environ.get("CCC_OPENACC_DIR", SHARED / "openacc"))
ROAD = Path(os.environ.get("CCC_ROAD_DIR", SHARED / "ccc-road-experiments"))
ROAD_FILES = ["8vehicles_1.mat", "8vehicles_2.mat", "8vehicles_4.mat", "4vehicles_1.mat", "4vehicles_3.mat"]
ROAD_LENGTH_M = 5.0          # the road experiments' own vehicle length (hdwy = distance − 5 m)
ROAD_CAV = {"8vehicles_2.mat": 7, "8vehicles_4.mat": 7, "4vehicles_3.mat": 4}   # the CAV of each run (README)
METHODS = tuple(sorted(_METHODS))          # report order: paper, posterior
HELPER_ID = 2                              # the second broadcaster of the "fused" runs (the sender is 1)
INFORMATIVE_CHANGE_MPS, INFORMATIVE_WINDOW_S = 1.0, 10.0


def method_config(method: str, ahead_length: float) -> PipelineConfig:
    """The pipeline settings of the report: §5.4's for the paper (N = 150 lags, 15 s), defaults otherwise."""
    from .perception_study import section54_config
    if method == "paper":
        return replace(section54_config(n_lags=150), ahead_length_m=ahead_length, identify=False)
    return PipelineConfig(method="posterior", ahead_length_m=ahead_length, identify=False)


# ------------------------------------------------------------------------------------------------ cases
def road_series(veh: dict, k: int, j: int, helper: int | None = None) -> dict:
    """The observer k's view of broadcaster j in a road-experiment file, on a 0.1 s grid (lost samples NaN).

    With ``helper`` the view of that second broadcaster on the same grid is added as ``series["helper"]``.
    """
    from ccc_ros.io.road_experiment import match_times
    keys = range(j, k + 1)
    t0 = max(veh[m].time[0] for m in keys)
    t1 = min(veh[m].time[-1] for m in keys)
    grid = np.round(np.arange(t0, t1 + 1e-9, 0.1), 1)

    def on_grid(times, values):
        idx = match_times(np.asarray(times, float), grid, tol=0.02)
        return np.where(idx >= 0, np.asarray(values, float)[np.maximum(idx, 0)], np.nan)
    arc_k = on_grid(veh[k].time, veh[k].arc)

    def heard(m):
        return {"dist": on_grid(veh[m].time, veh[m].arc) - arc_k, "vj": on_grid(veh[m].time, veh[m].vel)}
    out = {"t": grid - t0, "own": on_grid(veh[k].time, veh[k].vel), "ahead": on_grid(veh[k - 1].time, veh[k - 1].vel),
           "gap": on_grid(veh[k].tcom, veh[k].hdwy), **heard(j)}
    if helper is not None:
        out["helper"] = heard(helper)
    return out


def traffic_log_kappa(views: list[dict], ahead_length: float, config: LinkPosteriorConfig | None = None) -> float:
    """The traffic's spacing scale in hindsight: median log((gap + length)/(l_av + H_av(v))) over every radar
    pair of a file (``views``: series with "gap", "ahead", "own"), quasi-steady samples only."""
    c = config or LinkPosteriorConfig()
    logs = []
    for ser in views:
        gap = np.asarray(ser["gap"], float)
        with np.errstate(invalid="ignore"):
            ok = c.quasi_steady(ser["ahead"], ser["own"]) & (gap > 0)
        v = np.asarray(ser["ahead"], float)[ok]
        logs.append(np.log((gap[ok] + ahead_length) / population_spacing(v, c.l_av_m)))
    logs = np.concatenate(logs) if logs else np.array([])
    return float(np.median(logs)) if len(logs) else math.nan


def hindsight_link_lengths(case: dict, config: LinkPosteriorConfig | None = None) -> dict:
    """Two rules that see the whole recording, bounds for any estimator of n from one broadcaster:

    * ``copy_own``: D / (the observer's own radar spacing at the same instants), median, rounded — what the
      observer's gap alone can tell;
    * ``traffic_known``: D / (κ_traffic (l_av + H_av(v))), median, rounded, with κ_traffic the file's median
      spacing scale over every vehicle (:func:`traffic_log_kappa`) — a perfect learner of the traffic's
      spacing; what remains wrong is the spread of the cars in between around their traffic.

    D = s_j − s_i (i = the vehicle right ahead); samples as the posterior uses them (quasi-steady).
    """
    c = config or LinkPosteriorConfig()
    ser, length = case["series"], case["ahead_length"]
    gap = np.asarray(ser["gap"], float)
    d = np.asarray(ser["dist"], float) - gap - length
    with np.errstate(invalid="ignore"):
        ok = c.quasi_steady(ser["vj"], ser["ahead"]) & np.isfinite(d) & (d > 0)
        own_ok = ok & c.quasi_steady(ser["ahead"], ser["own"]) & (gap > 0)
    out = {"copy_own": None, "traffic_known": None}
    if own_ok.sum():
        out["copy_own"] = int(max(1, round(float(np.median(d[own_ok] / (gap[own_ok] + length))))))
    if ok.sum() and math.isfinite(case.get("traffic_log_kappa", math.nan)):
        v = 0.5 * (np.asarray(ser["vj"], float)[ok] + np.asarray(ser["ahead"], float)[ok])
        spacing = math.exp(case["traffic_log_kappa"]) * population_spacing(v, c.l_av_m)
        out["traffic_known"] = int(max(1, round(float(np.median(d[ok] / spacing)))))
    return out


def all_cases(excerpt_s: float | None = None, limit: int | None = None) -> list[dict]:
    """Every (dataset, file, k, j, n) with n = 2..5, with its series and a control file.

    ``observer_automated`` marks the road runs' CAV as observer (``ROAD_CAV``): its gap follows its own
    connected-cruise-control range policy, so the report runs its posterior as the graph runs our CCC vehicle,
    without its radar spacing as a traffic sample (``own_gap_is_traffic`` False; the CAV keeps 1.6-1.75 × the
    traffic's spacing in 8vehicles_2/4). Every OpenACC observer is an ACC car of the platoon it measures.
    """
    cases = []
    if OPENACC.is_dir():
        recs = {f: read_openacc(OPENACC / f) for f in OPENACC_FILES if (OPENACC / f).exists()}
        names = list(recs)
        for i, f in enumerate(names):
            other = names[(i + 1) % len(names)]
            lk = traffic_log_kappa([openacc_series(recs[f], k, k - 1) for k in sorted(recs[f]["speed"])
                                    if k - 1 in recs[f]["speed"] and k - 1 in recs[f]["ivs"]], VEHICLE_LENGTH_M)
            for k, j, n in openacc_cases(recs[f])[:limit]:
                ser = {**openacc_series(recs[f], k, j), "helper": openacc_heard(recs[f], k, j + 1)}
                ctrl = recs[other]["speed"].get(j, recs[other]["speed"][min(recs[other]["speed"])])
                cases.append({"dataset": "openacc", "file": f, "observer": k, "sender": j, "n": n, "series": ser,
                              "control_file": other, "control_vj": ctrl, "ahead_length": VEHICLE_LENGTH_M,
                              "traffic_log_kappa": lk, "observer_automated": False})
    if ROAD.is_dir():
        from ccc_ros.io.road_experiment import read_road_experiment
        files = {f: read_road_experiment(ROAD / f).vehicles for f in ROAD_FILES if (ROAD / f).exists()}
        names = list(files)
        for i, f in enumerate(names):
            veh = files[f]
            other = names[(i + 1) % len(names)]
            lk = traffic_log_kappa([road_series(veh, k, k - 1) for k in sorted(veh) if k - 1 in veh], ROAD_LENGTH_M)
            found = []
            for k in sorted(veh):
                for n in range(2, 6):
                    j = k - 1 - n
                    if j >= 1 and all(m in veh for m in range(j, k + 1)):
                        found.append((k, j, n))
            for k, j, n in found[:limit]:
                ser = road_series(veh, k, j, helper=j + 1)
                ov = files[other]
                src = ov[j] if j in ov else ov[min(ov)]
                cases.append({"dataset": "road", "file": f, "observer": k, "sender": j, "n": n, "series": ser,
                              "control_file": other, "control_vj": np.asarray(src.vel, float),
                              "ahead_length": ROAD_LENGTH_M, "traffic_log_kappa": lk,
                              "observer_automated": ROAD_CAV.get(f) == k})
    if excerpt_s is not None:
        m = int(round(excerpt_s / 0.1))
        for c in cases:
            c["series"] = _cut(c["series"], m)
    return cases


def _cut(series: dict, m: int) -> dict:
    """The first ``m`` samples of a series (and of its helper broadcaster)."""
    return {key: _cut(v, m) if isinstance(v, dict) else np.asarray(v)[:m] for key, v in series.items()}


def control_series(case: dict) -> dict:
    """The case's series with v_j replaced by the control file's speed (tiled to length)."""
    ser = dict(case["series"])
    src = np.asarray(case["control_vj"], float)
    ser["vj"] = tiled(src[np.isfinite(src)], len(ser["t"]))
    return ser


# ---------------------------------------------------------------------------------------------- metrics
def first_informative_s(t: np.ndarray, vj: np.ndarray) -> float | None:
    """First time v_j changed by ≥ 1 m/s within the preceding 10 s (before: nothing to learn)."""
    w = int(round(INFORMATIVE_WINDOW_S / 0.1))
    v = np.where(np.isfinite(vj), vj, np.nan)
    for m in range(w, len(v)):
        seg = v[m - w:m + 1]
        seg = seg[np.isfinite(seg)]
        if len(seg) and np.ptp(seg) >= INFORMATIVE_CHANGE_MPS:
            return float(t[m])
    return None


def evaluate(series: dict, config: PipelineConfig, n_true: int | None, others: dict | None = None) -> dict:
    """Run one observer series through the pipeline (:func:`run_series`, with more broadcasters
    ``others`` heard at the same time); the case's metrics, for the series' own broadcaster."""
    run = run_series(series, config, others=others)
    t = series["t"]
    causal = run["causal_series"] > 0
    nhat = run["n_series"].astype(int)
    cost = run["cost_series"]
    on = np.flatnonzero(causal)
    inf = first_informative_s(t, series["vj"])
    out = {"detected": bool(len(on)), "first_causal_s": float(t[on[0]]) if len(on) else None,
           "first_informative_s": inf, "causal_fraction": float(causal.mean()),
           "cost_us": float(np.median(cost) * 1e6), "cost_p99_us": float(np.percentile(cost, 99) * 1e6)}
    out["delay_s"] = (out["first_causal_s"] - inf) if (len(on) and inf is not None) else None
    if n_true is not None:
        out |= link_metrics(t, causal, nhat, n_true)
    return out


def link_metrics(t: np.ndarray, causal: np.ndarray, nhat: np.ndarray, n_true: int) -> dict:
    """One broadcaster's link-length metrics: final n̂ (the last one reported) and whether it is right, the
    fraction of time after the first detection with the right n̂ (0 if never detected; a dropped link counts
    as wrong), the fraction of the causal ticks with the right n̂ (None if never detected: the link length
    alone, without the detector's drops) and the settling time (from detection to the start of the last
    stretch with the right n̂; None if it ends wrong), once counting a dropped link as wrong (``settle_s``)
    and once over the causal ticks alone (``settle_causal_s``: from detection to the first causal tick after
    which every causal tick has the right n̂ — the link length's settling, whatever the detector drops)."""
    on = np.flatnonzero(causal)
    known = nhat[nhat > 0]
    out = {"link_length": int(known[-1]) if len(known) else None}
    out["link_correct"] = out["link_length"] == n_true
    out["correct_while_causal"] = float((nhat[on] == n_true).mean()) if len(on) else None
    if len(on):
        after = np.arange(on[0], len(t))
        out["correct_fraction"] = float((nhat[after] == n_true).mean())
        out["settle_s"] = settling_s(t, after, nhat[after] == n_true)
        out["settle_causal_s"] = settling_s(t, on, nhat[on] == n_true)
    else:
        out["correct_fraction"], out["settle_s"], out["settle_causal_s"] = 0.0, None, None
    return out


def settling_s(t: np.ndarray, ticks: np.ndarray, right: np.ndarray) -> float | None:
    """From the first of ``ticks`` (indices into ``t``, from detection on) to the first tick after which every
    one of them is ``right``: 0 if all are, None if the last one is wrong."""
    wrong = np.flatnonzero(~right)
    if not len(wrong):
        return 0.0
    if wrong[-1] + 1 >= len(ticks):
        return None
    return float(t[ticks[wrong[-1] + 1]] - t[ticks[0]])


@dataclass(frozen=True)
class RunKind:
    """One way the report runs a case: v_j from another file (the negative control), the broadcaster j + 1
    heard too, and settings of the link posterior that differ from the method's."""
    control: bool = False
    helper: bool = False
    posterior: tuple = ()          # (LinkPosteriorConfig field, value) pairs


KINDS = {"true": RunKind(), "control": RunKind(control=True), "fused": RunKind(helper=True),
         "fused_control": RunKind(control=True, helper=True),
         "truck": RunKind(posterior=(("own_gap_is_traffic", False),)),
         "truck_uniform": RunKind(posterior=(("own_gap_is_traffic", False), ("penetration_prior_mean", 0.0)))}


def _job(args):
    case, method, kind = args
    how = KINDS[kind]
    cfg = method_config(method, case["ahead_length"])
    automated = {"own_gap_is_traffic": False} if method == "posterior" and case["observer_automated"] else {}
    if automated or how.posterior:
        cfg = replace(cfg, posterior=replace(cfg.posterior, **(automated | dict(how.posterior))))
    ser = control_series(case) if how.control else case["series"]
    others = {HELPER_ID: ser["helper"]} if how.helper else None
    res = evaluate(ser, cfg, None if how.control else case["n"], others)
    return {k: case[k] for k in ("dataset", "file", "observer", "sender", "n", "control_file")} | {
        "method": method, "kind": kind, **res}


def run_report(cases: list[dict], processes: int = 2) -> list[dict]:
    """Every case × method × (true link, control); the posterior with the helper broadcaster j + 1
    ("fused"; the paper's (5.26) estimates every broadcaster alone, so a second one changes nothing there),
    and its control (v_j from another file, j + 1 still the real one: a relayed false positive, j through
    j + 1, shows there);
    and the posterior that does not take the observer's radar spacing as a traffic sample ("truck": the view
    of a CCC truck, whose gap follows its own range policy), once more with the uniform segment prior
    ("truck_uniform") — a progress bar on stderr. An automated observer (the road runs' CAV,
    ``observer_automated``) never takes its own spacing as a traffic sample, in every kind."""
    jobs = [(c, m, kind) for c in cases for m in METHODS for kind in ("true", "control")]
    jobs += [(c, "posterior", kind) for c in cases if "helper" in c["series"] for kind in ("fused", "fused_control")]
    jobs += [(c, "posterior", kind) for c in cases for kind in ("truck", "truck_uniform")]
    rows = _run_jobs(_job, jobs, processes, "cases", chunksize=2)
    keys = ("dataset", "file", "observer", "sender", "n")
    return rows + [{k: c[k] for k in keys} | {"method": "hindsight", "kind": "hindsight", **hindsight_link_lengths(c)}
                   for c in cases]


# ------------------------------------------------------------------------------------ every car broadcasting
CHAIN_VARIANTS = (("uniform", True), ("uniform", False), ("learnt", True), ("learnt", False))
CHAIN_PRIOR_MEAN = {"uniform": 0.0, "learnt": LinkPosteriorConfig.DEFAULT_PENETRATION_PRIOR_MEAN}


def chain_cases(n_max: int = 8, excerpt_s: float | None = None) -> list[dict]:
    """Per file: the last car K observes, every car ahead of its radar target broadcasts (n = K − 1 − j = 1..n_max)
    — the regime of a CCC truck in a fully connected platoon, where the link lengths must fuse right. In the
    road runs with a CAV the CAV observes too (the product's own view; a human behind it sees the CAV's long
    gap in its first segment)."""
    out = []
    if OPENACC.is_dir():
        for f in OPENACC_FILES:
            if not (OPENACC / f).exists():
                continue
            rec = read_openacc(OPENACC / f)
            k = max(rec["speed"])
            js = [j for j in range(max(1, k - 1 - n_max), k - 1)
                  if j in rec["speed"] and all(m in rec["ivs"] for m in range(j, k))]
            if k - 1 not in rec["speed"] or not js:
                continue
            ser = openacc_series(rec, k, js[0])
            out.append({"dataset": "openacc", "file": f, "observer": k, "ahead_length": VEHICLE_LENGTH_M,
                        "series": ser, "senders": {j: openacc_heard(rec, k, j) for j in js[1:]},
                        "n": {j: k - 1 - j for j in js}, "first": js[0]})
    if ROAD.is_dir():
        from ccc_ros.io.road_experiment import read_road_experiment
        for f in ROAD_FILES:
            if not (ROAD / f).exists():
                continue
            veh = read_road_experiment(ROAD / f).vehicles
            for k in sorted({max(veh), ROAD_CAV.get(f, max(veh))}):
                js = [j for j in range(max(1, k - 1 - n_max), k - 1) if all(m in veh for m in range(j, k + 1))]
                if not js:
                    continue
                out.append({"dataset": "road", "file": f, "observer": k, "ahead_length": ROAD_LENGTH_M,
                            "series": road_series(veh, k, js[0]),
                            "senders": {j: road_series(veh, k, js[0], helper=j)["helper"] for j in js[1:]},
                            "n": {j: k - 1 - j for j in js}, "first": js[0]})
    if excerpt_s is not None:
        m = int(round(excerpt_s / 0.1))
        for c in out:
            c["series"] = _cut(c["series"], m)
            c["senders"] = {j: _cut(s, m) for j, s in c["senders"].items()}
    return out


def _chain_job(args):
    case, prior, own_gap = args
    cfg = method_config("posterior", case["ahead_length"])
    cfg = replace(cfg, posterior=replace(cfg.posterior, own_gap_is_traffic=own_gap,
                                         penetration_prior_mean=CHAIN_PRIOR_MEAN[prior]))
    run = run_series(case["series"], cfg, sender_id=case["first"], others=case["senders"])
    t = case["series"]["t"]
    series = {case["first"]: {"causal_series": run["causal_series"], "n_series": run["n_series"]}, **run["others"]}
    per = {sid: {"n": case["n"][sid], "detected": bool((s["causal_series"] > 0).any()),
                 **link_metrics(t, s["causal_series"] > 0, s["n_series"].astype(int), case["n"][sid])}
           for sid, s in sorted(series.items())}
    return {k: case[k] for k in ("dataset", "file", "observer")} | {
        "prior": prior, "own_gap_is_traffic": own_gap, "broadcasters": len(per),
        "detected": sum(p["detected"] for p in per.values()),
        "final_right": sum(bool(p["link_correct"]) for p in per.values()),
        "time_right": float(np.mean([p["correct_fraction"] for p in per.values()])),
        "right_while_causal": _mean([p["correct_while_causal"] for p in per.values()]),
        "penetration": run["penetration"], "cost_us": run["cost_us"], "per_sender": per}


def _mean(xs: list) -> float | None:
    """Mean of the values that exist (None for none)."""
    xs = [x for x in xs if x is not None]
    return float(np.mean(xs)) if xs else None


def run_chains(cases: list[dict], processes: int = 2, variants=CHAIN_VARIANTS) -> list[dict]:
    """Every chain case × ``variants`` (segment prior uniform or learnt; the observer's radar spacing a traffic
    sample or not), a progress bar on stderr."""
    jobs = [(c, prior, own) for c in cases for prior, own in variants]
    return _run_jobs(_chain_job, jobs, processes, "chains")


def _run_jobs(fn, jobs: list, processes: int, desc: str, chunksize: int = 1) -> list:
    """``fn`` over ``jobs`` in order, on ``processes`` worker processes (1: in this one), a progress bar on
    stderr."""
    from tqdm import tqdm
    if processes > 1:
        from multiprocessing import Pool
        with Pool(processes) as pool:
            return list(tqdm(pool.imap(fn, jobs, chunksize=chunksize), total=len(jobs), desc=desc, mininterval=2))
    return [fn(j) for j in tqdm(jobs, desc=desc, mininterval=2)]


def _pct(x: float | None) -> str:
    return "–" if x is None else f"{100 * x:.0f} %"


def chain_markdown(rows: list[dict]) -> list[str]:
    """The every-car-broadcasting table: final n̂ right and time with the right n̂ after detection."""
    lines = ["", "## Every car ahead broadcasting", "",
             "The last car of each file observes and every car ahead of its radar target broadcasts (n = 1 … 8):",
             "the link lengths of a fully connected platoon must fuse right. Segment prior on the cars between",
             "two broadcasters uniform (`penetration_prior_mean` 0) or learnt (the default: Beta prior of mean",
             f"{CHAIN_PRIOR_MEAN['learnt']} on the share p of broadcasting cars), the observer's radar spacing a",
             "traffic sample or not (a CCC truck).",
             "Cells: final n̂ right / broadcasters, mean fraction of the time after detection with the right n̂",
             "(a dropped link counts as wrong), and in brackets the mean fraction of the causal ticks with the",
             "right n̂ (the link length alone);",
             "p̂ = the learnt penetration at the end (own gap not a sample).", "",
             "| dataset | file | observer | broadcasters | detected | " + " | ".join(
                 f"{prior}, own gap {'a sample' if own else 'not a sample'}" for prior, own in CHAIN_VARIANTS)
             + " | p̂ |", "|---|---|---|---|---|" + "---|" * len(CHAIN_VARIANTS) + "---|"]
    cell = {(r["dataset"], r["file"], r["observer"], r["prior"], r["own_gap_is_traffic"]): r for r in rows}
    for ds, f, k in sorted({(r["dataset"], r["file"], r["observer"]) for r in rows}):
        cells = [cell.get((ds, f, k, prior, own)) for prior, own in CHAIN_VARIANTS]
        first = next(c for c in cells if c is not None)
        learnt = cell.get((ds, f, k, "learnt", False))
        cav = " (CAV)" if ROAD_CAV.get(f) == k and ds == "road" else ""
        lines.append(f"| {ds} | {f} | {k}{cav} | {first['broadcasters']} | {first['detected']} | " + " | ".join(
            "–" if c is None else f"{c['final_right']}/{c['broadcasters']}, {100 * c['time_right']:.0f} % "
            f"({_pct(c.get('right_while_causal'))})" for c in cells) + " | " + ("–" if learnt is None else f"{learnt['penetration']:.2f}") + " |")
    for ds in sorted({r["dataset"] for r in rows}):
        tot = []
        for prior, own in CHAIN_VARIANTS:
            rs = [r for r in rows if r["dataset"] == ds and r["prior"] == prior and r["own_gap_is_traffic"] == own]
            b = sum(r["broadcasters"] for r in rs)
            causal = [(r["right_while_causal"], r["detected"]) for r in rs if r.get("right_while_causal") is not None]
            wc = (sum(x * d for x, d in causal) / max(sum(d for _, d in causal), 1)) if causal else None
            tot.append(f"{sum(r['final_right'] for r in rs)}/{b}, "
                       f"{100 * sum(r['time_right'] * r['broadcasters'] for r in rs) / max(b, 1):.0f} % ({_pct(wc)})")
        lines.append(f"| {ds} | all | | | | " + " | ".join(tot) + " | |")
    return lines


# the report's summary rows: (method, run kind, its control kind, label)
SUMMARY_ROWS = tuple((m, "true", "control", m) for m in METHODS) + (
    ("posterior", "fused", "fused_control", "posterior, j + 1 heard too"),)


def summarise(rows: list[dict]) -> dict:
    """Per dataset and method: detection rate and delay per n, false positives, link accuracy, settling, cost."""
    out: dict = {}
    for ds in sorted({r["dataset"] for r in rows}):
        for method, kind, control, label in SUMMARY_ROWS:
            true = [r for r in rows if r["dataset"] == ds and r["method"] == method and r["kind"] == kind]
            ctrl = [r for r in rows if r["dataset"] == ds and r["method"] == method and r["kind"] == control]
            if not true:
                continue
            per_n = {}
            for n in range(2, 6):
                rs = [r for r in true if r["n"] == n]
                if not rs:
                    continue
                delays = [r["delay_s"] for r in rs if r["delay_s"] is not None]
                settle = [r["settle_s"] for r in rs if r.get("settle_s") is not None]
                settle_c = [r["settle_causal_s"] for r in rs if r.get("settle_causal_s") is not None]
                while_c = [r["correct_while_causal"] for r in rs if r.get("correct_while_causal") is not None]
                per_n[n] = {"cases": len(rs), "detected": sum(r["detected"] for r in rs),
                            "delay_median_s": float(np.median(delays)) if delays else None,
                            "link_correct": sum(bool(r["link_correct"]) for r in rs),
                            "correct_fraction_mean": float(np.mean([r["correct_fraction"] for r in rs])),
                            "settle_median_s": float(np.median(settle)) if settle else None,
                            "correct_while_causal_mean": float(np.mean(while_c)) if while_c else None,
                            "settled_causal": len(settle_c),
                            "settled_causal_within_30s": sum(1 for x in settle_c if x <= 30.0),
                            "settle_causal_median_s": float(np.median(settle_c)) if settle_c else None}
            delays = [r["delay_s"] for r in true if r["delay_s"] is not None]
            out[f"{ds}/{label}"] = {
                "cases": len(true), "detected": sum(r["detected"] for r in true),
                "detected_within_20s": sum(1 for d in delays if d <= 20.0),
                "false_positive_pairs": sum(r["detected"] for r in ctrl), "controls": len(ctrl),
                "false_positive_time_fraction": float(np.mean([r["causal_fraction"] for r in ctrl])) if ctrl else None,
                "link_correct": sum(bool(r["link_correct"]) for r in true),
                "cost_median_us": float(np.median([r["cost_us"] for r in true])) if true else None,
                "per_n": per_n}
    return out


LINK_COLUMNS = (("paper", "true"), ("posterior", "true"), ("posterior", "fused"), ("posterior", "truck"),
                ("posterior", "truck_uniform"),
                ("hindsight", "copy_own"), ("hindsight", "traffic_known"))


def link_table(rows: list[dict]) -> dict:
    """{dataset: {n or "all": {"cases": …, column: final n right}}} for the link-length comparison."""
    out: dict = {}
    for ds in sorted({r["dataset"] for r in rows}):
        per: dict = {}
        for n in list(range(2, 6)) + ["all"]:
            sel = [r for r in rows if r["dataset"] == ds and (n == "all" or r["n"] == n)]
            base = [r for r in sel if r["method"] == "posterior" and r["kind"] == "true"]
            if not base:
                continue
            per[n] = {"cases": len(base)}
            for method, kind in LINK_COLUMNS:
                if method == "hindsight":
                    hs = [r for r in sel if r["kind"] == "hindsight"]
                    per[n][kind] = sum(r[kind] == r["n"] for r in hs) if hs else None
                else:
                    rs = [r for r in sel if r["method"] == method and r["kind"] == kind]
                    per[n][f"{method}/{kind}"] = sum(bool(r["link_correct"]) for r in rs) if rs else None
        out[ds] = per
    return out


def markdown(summary: dict, rows: list[dict]) -> str:
    """The report's tables."""
    lines = ["# Perception on real traffic: paper vs posterior method", "",
             "Generated by `python -m ccc_studies.real_traffic`. Goal (issue 8): ≥ 95 % of true links",
             "found within 20 s of the first informative speed change, ≤ 1 % false positives on pairs with v_j",
             "from another file, link length ≥ 95 % right for n = 2-5, settled within 30 s of detection.", "",
             "| dataset / method | true links found | within 20 s | false-positive pairs | FP time fraction "
             "| final n right | median cost per update |", "|---|---|---|---|---|---|---|"]
    for key, s in summary.items():
        c = s["cases"] or 1
        lines.append(f"| {key} | {s['detected']}/{s['cases']} ({100 * s['detected'] / c:.0f} %) "
                     f"| {s['detected_within_20s']}/{s['cases']} | {s['false_positive_pairs']}/{s['controls']} "
                     f"({100 * s['false_positive_pairs'] / max(s['controls'], 1):.1f} %) "
                     f"| {100 * (s['false_positive_time_fraction'] or 0):.2f} % "
                     f"| {s['link_correct']}/{s['cases']} ({100 * s['link_correct'] / c:.0f} %) "
                     f"| {s['cost_median_us']:.0f} µs |")
    lines += ["", "Per link length n:", "",
              "| dataset / method | n | cases | found | median delay [s] | final n right | time right after detection "
              "| median settling [s] | time right while causal | settled while causal (within 30 s) "
              "| median settling while causal [s] |", "|---|---|---|---|---|---|---|---|---|---|---|"]
    for key, s in summary.items():
        for n, p in s["per_n"].items():
            d = "–" if p["delay_median_s"] is None else f"{p['delay_median_s']:.1f}"
            st = "–" if p["settle_median_s"] is None else f"{p['settle_median_s']:.1f}"
            stc = "–" if p["settle_causal_median_s"] is None else f"{p['settle_causal_median_s']:.1f}"
            wc = "–" if p["correct_while_causal_mean"] is None else f"{100 * p['correct_while_causal_mean']:.0f} %"
            lines.append(f"| {key} | {n} | {p['cases']} | {p['detected']} | {d} | {p['link_correct']} "
                         f"| {100 * p['correct_fraction_mean']:.0f} % | {st} | {wc} "
                         f"| {p['settled_causal']} ({p['settled_causal_within_30s']}) | {stc} |")
    lines += ["", "Link length, final n̂ right, per n — the two methods alone; the posterior with the broadcaster",
              "j + 1 right behind j heard too (its segment to j is one spacing of the traffic in between); the",
              "posterior without the observer's radar spacing as a traffic sample (a CCC truck's view: its gap",
              "follows its own policy), once more with the uniform segment prior instead of the learnt",
              "penetration; and two hindsight rules that see the whole recording: the observer's own",
              "radar spacing copied (median D / own spacing), and the file's traffic spacing scale known exactly",
              "(median over every radar pair of the file) — the ceiling of any estimator that learns the",
              "traffic's scale but not the spacing of the very cars in between. The road runs' CAV observes",
              "as our CCC vehicle does, its own spacing never a traffic sample (its gap follows its own range",
              "policy), in every posterior column:", "",
              "| dataset | n | cases | paper | posterior | posterior, j + 1 heard too | posterior, own gap not a sample "
              "| the same, uniform prior | hindsight: own gap copied | hindsight: traffic scale known |",
              "|---|---|---|---|---|---|---|---|---|---|"]
    for ds, per in link_table(rows).items():
        for n, p in per.items():
            cells = [p.get(f"{m}/{k}") if m != "hindsight" else p.get(k) for m, k in LINK_COLUMNS]
            lines.append(f"| {ds} | {n} | {p['cases']} | " + " | ".join(
                "–" if c is None else f"{c} ({100 * c / p['cases']:.0f} %)" for c in cells) + " |")
    lines += ["", "![detection and link length per n](real_traffic.png)", ""]
    return "\n".join(lines)


def plot(summary: dict, path: Path) -> None:
    """Bars per n: detection rate and final link-length accuracy, both methods, both datasets."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    keys = list(summary)
    width = 0.8 / max(len(keys), 1)
    for ax, field, title in ((axes[0], "detected", "true links found"), (axes[1], "link_correct", "final n̂ = n")):
        for q, key in enumerate(keys):
            per = {int(n): v for n, v in summary[key]["per_n"].items()}   # int keys, also read back from JSON
            ns = sorted(per)
            ax.bar(np.array(ns) + (q - len(keys) / 2 + 0.5) * width,
                   [100 * per[n][field] / per[n]["cases"] for n in ns], width, label=key)
        ax.axhline(95, color="k", lw=0.8, ls="--")
        ax.set_xlabel("true link length n")
        ax.set_ylabel("%")
        ax.set_title(title)
        ax.set_xticks(range(2, 6))
        ax.set_ylim(0, 105)
    axes[0].legend(fontsize=7, loc="lower left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, default=Path("docs/figures/real_traffic"))
    ap.add_argument("--processes", type=int, default=2)
    ap.add_argument("--excerpt", type=float, default=None, help="use only the first SECONDS of every case")
    ap.add_argument("--limit", type=int, default=None, help="at most N cases per file")
    args = ap.parse_args(argv)
    cases = all_cases(args.excerpt, args.limit)
    if not cases:
        raise SystemExit(f"no data: neither {OPENACC} nor {ROAD} holds the recordings")
    t0 = time.monotonic()
    rows = run_report(cases, args.processes)
    chains = run_chains(chain_cases(excerpt_s=args.excerpt), args.processes)
    summary = summarise(rows)
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "report.json").write_text(json.dumps({"summary": summary, "link_length": link_table(rows), "cases": rows,
                                                      "chains": chains}, indent=1, default=str) + "\n")
    plot(summary, args.out / "real_traffic.png")
    text = markdown(summary, rows) + "\n".join(chain_markdown(chains)) + "\n"
    (args.out / "report.md").write_text(text)
    print(text)
    print(f"{len(cases)} cases, {len(rows)} runs, {len(chains)} chain runs in {time.monotonic() - t0:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
