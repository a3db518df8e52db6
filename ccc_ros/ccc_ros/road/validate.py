"""Validate the GNSS -> along-road gap (:class:`ccc_ros.road.AlongRoadTracker`) on OpenACC files.

For an observer K and a sender J = K-h ahead (h hops), the tracker is fed both vehicles' WGS84 latitude/longitude
row by row (plus the vehicles in between, for the chain method) and its gap ``s_J - s_K`` (GNSS antenna to antenna)
is compared with the recorded bumper-to-bumper gaps plus the vehicle lengths:

    truth_h = sum_{i=J}^{K-1} (IVS_i + L_i)

Two choices of L_i are reported:

* ``pair``: the effective antenna-to-antenna length of pair (i, i+1), ``median(|p_i - p_{i+1}| - IVS_i)`` over the
  file. The OpenACC IVS is itself computed from the same GNSS fixes: ``IVS_i = |p_i - p_{i+1}| - c_i`` with a
  per-pair constant c_i (3.3-5.4 m; its spread within a file is < 1 cm), so with this L the error isolates what the
  along-road method adds: the arc-vs-chord geometry (an arc of length s on radius R exceeds its chord by about
  s^3/(24 R^2): 0.12 m at 40 m, 0.9 m at 80 m on the ZalaZONE circle) and the projection error (the vehicles do not
  drive on exactly the same line).
* ``nominal``: one default car length for everyone (4.8 m, :data:`ccc_ros.io.records.DEFAULT_LENGTH_M`), which is
  what a receiver knows when the BSM carries no size - this adds the +-1 m length uncertainty.

Run ``python -m ccc_ros.road.validate [FILES...] [--hops 1 2 3] [--markdown]``; with no files, every CSV of
../shared/data/openacc.
"""
from __future__ import annotations

import argparse
import glob
import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np

from ..io.openacc import OpenAccFile, read_openacc
from ..io.records import DEFAULT_LENGTH_M
from .coordinate import AlongRoadTracker, LocalFrame

DEFAULT_DATA = os.path.normpath(os.path.join(os.path.dirname(__file__), "..", "..", "..", "..", "shared", "data",
                                             "openacc"))


@dataclass
class PairResult:
    file: str
    ego: int
    sender: int
    n: int                      # compared samples
    err_pair: dict              # stats of gap - truth (pair lengths)
    err_nominal: dict           # stats of gap - truth (nominal length)
    excess_over_chord: float    # mean(gap - straight-line distance)
    methods: dict = field(default_factory=dict)   # samples per method
    err_by_method: dict = field(default_factory=dict)  # method -> stats of gap - truth (pair lengths)
    err_lateral: dict = field(default_factory=dict)    # stats of sqrt(gap^2 + lateral^2) - truth (pair lengths)
    err_clean: dict = field(default_factory=dict)      # err_pair without the GNSS-fault windows (see gnss_faults)
    errors: np.ndarray = field(default=None, repr=False)        # gap - truth (pair L) per compared sample
    clean: np.ndarray = field(default=None, repr=False)         # bool per compared sample: outside fault windows
    errors_nominal: np.ndarray = field(default=None, repr=False)  # gap - truth (nominal L) per compared sample
    mean_gap: float = math.nan
    seconds: float = 0.0


def error_stats(err: np.ndarray) -> dict:
    err = np.asarray(err, float)
    err = err[np.isfinite(err)]
    if err.size == 0:
        return {"mean": math.nan, "std": math.nan, "p95": math.nan, "max": math.nan, "n": 0}
    a = np.abs(err)
    return {"mean": float(err.mean()), "std": float(err.std()), "p95": float(np.percentile(a, 95)),
            "max": float(a.max()), "n": int(err.size)}


def gnss_faults(f: OpenAccFile, k: int, tol: float = 0.3) -> np.ndarray:
    """Rows where vehicle k's fix moved inconsistently with its speed (|step - v dt| > tol): a GNSS jump.

    Such a jump corrupts both our trail and the recorded IVS (which is computed from the same fixes)."""
    v = f.vehicles[k]
    frame = LocalFrame(float(np.nanmedian(v.lat)), float(np.nanmedian(v.lon)))
    e, n, _ = frame.to_enu(v.lat, v.lon)
    step = np.hypot(np.diff(e), np.diff(n))
    by_v = 0.5 * (v.speed[1:] + v.speed[:-1]) * np.diff(f.time)
    bad = np.zeros(len(f.time), bool)
    bad[1:] = np.abs(step - by_v) > tol        # nan comparisons (missing samples) are not faults
    return bad


def pair_lengths(f: OpenAccFile) -> dict[int, float]:
    """Effective antenna-to-antenna length of every pair (i, i+1): median(chord - IVS_i)."""
    out = {}
    for i, v in f.vehicles.items():
        w = f.vehicles.get(i + 1)
        if v.ivs is None or w is None:
            continue
        frame = LocalFrame(float(np.nanmedian(v.lat)), float(np.nanmedian(v.lon)))
        e1, n1, _ = frame.to_enu(v.lat, v.lon)
        e2, n2, _ = frame.to_enu(w.lat, w.lon)
        c = np.hypot(e1 - e2, n1 - n2) - v.ivs
        if np.isfinite(c).any():
            out[i] = float(np.nanmedian(c))
    return out


def validate_pair(f: OpenAccFile, ego: int, sender: int, lengths: dict[int, float] | None = None,
                  nominal: float = DEFAULT_LENGTH_M, warmup: float = 0.0, **tracker_kw) -> PairResult | None:
    """Run the tracker for observer ``ego`` and sender ``sender`` < ego over the file; None if no truth exists."""
    chain = list(range(sender, ego))
    if any(i not in f.vehicles or f.vehicles[i].ivs is None for i in chain) or ego not in f.vehicles:
        return None
    lengths = pair_lengths(f) if lengths is None else lengths
    if any(i not in lengths for i in chain):
        return None
    t0 = time.perf_counter()
    ev = f.vehicles[ego]
    first = np.flatnonzero(ev.valid)
    if first.size == 0:
        return None
    frame = LocalFrame(float(ev.lat[first[0]]), float(ev.lon[first[0]]))
    tr = AlongRoadTracker(frame, **tracker_kw)
    vs = [f.vehicles[i] for i in range(sender, ego)]    # sender and the vehicles in between (all broadcast)
    enu = {v.index: frame.to_enu(v.lat, v.lon)[:2] for v in vs}
    ee, en, _ = frame.to_enu(ev.lat, ev.lon)
    T = f.time
    valid = {v.index: v.valid for v in vs}
    ego_valid = ev.valid
    gap = np.full(T.shape, math.nan)
    meth = np.full(T.shape, "", dtype=object)
    lat = np.full(T.shape, math.nan)
    for k in range(len(T)):
        if ego_valid[k]:
            tr.update_ego_enu(T[k], ee[k], en[k], ev.speed[k])
        for v in vs:
            if valid[v.index][k]:
                be, bn = enu[v.index]
                tr.update_sender_enu(v.index, T[k], be[k], bn[k], v.speed[k])
        if ego_valid[k] and valid[sender][k]:
            est = tr.estimate(sender, T[k])
            gap[k] = est.gap
            meth[k] = est.method
            lat[k] = est.lateral
    truth_pair = np.zeros(T.shape)
    truth_nom = np.zeros(T.shape)
    for i in chain:
        truth_pair = truth_pair + f.vehicles[i].ivs + lengths[i]
        truth_nom = truth_nom + f.vehicles[i].ivs + nominal
    sv = f.vehicles[sender]
    se, sn = enu[sender]
    chord = np.hypot(se - ee, sn - en)
    use = np.isfinite(gap) & np.isfinite(truth_pair) & (T - T[0] >= warmup)
    methods = {m: int(((meth == m) & use).sum()) for m in set(meth[use])}
    err = gap - truth_pair
    # exclude rows whose measured stretch (from the ego's spot to the sender, in time) contains a GNSS fault of any
    # vehicle involved: [t - gap / v_ego - 1 s, t + 0.5 s]
    faults = np.zeros(T.shape, bool)
    for i in chain + [ego]:
        faults |= gnss_faults(f, i)
    cum = np.r_[0, np.cumsum(faults)]
    back = np.where(np.isfinite(gap), np.abs(gap) / np.maximum(ev.speed, 1.0), 0.0) + 1.0
    a = np.searchsorted(T, T - np.nan_to_num(back, nan=1.0), side="left")
    b = np.searchsorted(T, T + 0.5, side="right")
    clean = use & ((cum[b] - cum[a]) == 0)
    by_m = {m: error_stats(err[(meth == m) & use]) for m in methods}
    lat0 = np.where(np.isfinite(lat), lat, 0.0)
    err_lat = np.sign(gap) * np.hypot(gap, lat0) - truth_pair
    del sv
    return PairResult(os.path.basename(f.path), ego, sender, int(use.sum()), error_stats(err[use]),
                      error_stats((gap - truth_nom)[use]), float(np.nanmean((gap - chord)[use])) if use.any()
                      else math.nan, methods, by_m, error_stats(err_lat[use]), error_stats(err[clean]),
                      errors=err[use], clean=clean[use], errors_nominal=(gap - truth_nom)[use],
                      mean_gap=float(np.nanmean(gap[use])) if use.any() else math.nan,
                      seconds=time.perf_counter() - t0)


def validate_file(path: str, hops=(1,), max_rows: int | None = None, **kw) -> list[PairResult]:
    f = read_openacc(path, max_rows=max_rows)
    lengths = pair_lengths(f)
    out = []
    for h in hops:
        for ego in f.present:
            r = validate_pair(f, ego, ego - h, lengths, **kw)
            if r is not None:
                out.append(r)
    return out


def _fmt(s: dict) -> str:
    return f"{s['mean']:+.3f} {s['std']:.3f} {s['p95']:.3f} {s['max']:.3f}"


def summarize(results: list[PairResult]) -> dict:
    """Pooled statistics over results (weighted by samples)."""
    if not results:
        return {}
    return {"pairs": len(results), "samples": sum(r.n for r in results),
            "mean_abs_mean_pair": float(np.mean([abs(r.err_pair["mean"]) for r in results])),
            "worst_p95_pair": max(r.err_pair["p95"] for r in results),
            "worst_max_pair": max(r.err_pair["max"] for r in results),
            "worst_p95_nominal": max(r.err_nominal["p95"] for r in results),
            "worst_p95_clean": max(r.err_clean["p95"] for r in results if r.err_clean["n"]),
            "worst_max_clean": max(r.err_clean["max"] for r in results if r.err_clean["n"])}


def pooled_by_hops(results: list[PairResult]) -> dict[int, dict]:
    """All compared samples of all pairs with the same number of hops pooled: stats of all and of fault-free ones."""
    out = {}
    for h in sorted({r.ego - r.sender for r in results}):
        rs = [r for r in results if r.ego - r.sender == h]
        e = np.concatenate([r.errors for r in rs])
        c = np.concatenate([r.clean for r in rs])
        en = np.concatenate([r.errors_nominal for r in rs])
        out[h] = {"pairs": len(rs), "all": error_stats(e), "clean": error_stats(e[c]), "nominal": error_stats(en),
                  "mean_gap": float(np.mean([r.mean_gap for r in rs]))}
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("files", nargs="*")
    ap.add_argument("--hops", type=int, nargs="+", default=[1], help="sender = ego - h for each h (default 1)")
    ap.add_argument("--max-rows", type=int, default=None)
    ap.add_argument("--markdown", action="store_true", help="print markdown tables")
    ap.add_argument("--param", choices=["hybrid", "speed", "geometry"], default="hybrid",
                    help="trail odometer (see ccc_ros.road.coordinate.Trail); default hybrid")
    a = ap.parse_args(argv)
    files = a.files or sorted(glob.glob(os.path.join(DEFAULT_DATA, "*.csv")))
    if not files:
        print(f"no OpenACC files (looked in {DEFAULT_DATA})", file=sys.stderr)
        return 2
    allres = []
    for path in files:
        t0 = time.perf_counter()
        res = validate_file(path, hops=a.hops, max_rows=a.max_rows, param=a.param)
        allres += res
        name = os.path.basename(path)
        if a.markdown:
            print(f"\n### {name}\n")
            print("| ego K | sender J | hops | samples | mean gap [m] | err (pair L) mean / std / p95 / max [m] "
                  "| err (nominal 4.8 m) mean / std / p95 / max [m] | lateral-corrected p95 / max [m] "
                  "| without GNSS faults: samples, p95 / max [m] | gap - chord [m] | samples (max err) per method |")
            print("|---|---|---|---|---|---|---|---|---|---|---|")
        else:
            print(f"== {name}  ({time.perf_counter() - t0:.1f} s)")
            print("  K  J  h     n  gap_mean | err(pair L): mean std p95 max | err(nominal): mean std p95 max "
                  "| lat-corr p95 max | no-fault n p95 max | gap-chord | samples (max err) per method")
        for r in res:
            m = ", ".join(f"{k}:{v} ({r.err_by_method[k]['max']:.2f})" for k, v in sorted(r.methods.items()))
            lc = f"{r.err_lateral['p95']:.3f} {r.err_lateral['max']:.3f}"
            cl = f"{r.err_clean['n']} {r.err_clean['p95']:.3f} {r.err_clean['max']:.3f}"
            if a.markdown:
                print(f"| {r.ego} | {r.sender} | {r.ego - r.sender} | {r.n} | {r.mean_gap:.1f} | "
                      f"{_fmt(r.err_pair).replace(' ', ' / ')} | {_fmt(r.err_nominal).replace(' ', ' / ')} | "
                      f"{lc.replace(' ', ' / ')} | {r.err_clean['n']}, {r.err_clean['p95']:.3f} / "
                      f"{r.err_clean['max']:.3f} | "
                      f"{r.excess_over_chord:+.3f} | {m} |")
            else:
                print(f" {r.ego:2d} {r.sender:2d} {r.ego - r.sender:2d} {r.n:5d} {r.mean_gap:8.2f} | "
                      f"{_fmt(r.err_pair)} | {_fmt(r.err_nominal)} | {lc} | {cl} | {r.excess_over_chord:+.3f} | {m}")
    pool = pooled_by_hops(allres)
    if a.markdown:
        print("\n### Pooled over all files (pair lengths)\n")
        print("| hops | pairs | mean gap [m] | all samples: n, mean / std / p95 / max [m] "
              "| without GNSS faults: n, mean / std / p95 / max [m] | nominal 4.8 m length, all samples [m] |")
        print("|---|---|---|---|---|---|")
    else:
        print("\n== pooled over all files (pair lengths): hops pairs gap_mean | all: n mean std p95 max "
              "| no-fault: n mean std p95 max | nominal length: mean std p95 max")
    for h, d in pool.items():
        A, C, N = d["all"], d["clean"], d["nominal"]
        if a.markdown:
            print(f"| {h} | {d['pairs']} | {d['mean_gap']:.1f} | {A['n']}, {_fmt(A).replace(' ', ' / ')} | "
                  f"{C['n']}, {_fmt(C).replace(' ', ' / ')} | {_fmt(N).replace(' ', ' / ')} |")
        else:
            print(f"  {h:2d} {d['pairs']:3d} {d['mean_gap']:7.1f} | {A['n']:6d} {_fmt(A)} | {C['n']:6d} {_fmt(C)} "
                  f"| {_fmt(N)}")
    s = summarize(allres)
    print(("\n" if a.markdown else "") + "summary: " + ", ".join(f"{k}={v:.3f}" if isinstance(v, float)
                                                                 else f"{k}={v}" for k, v in s.items()))
    return 0


if __name__ == "__main__":
    sys.exit(main())
