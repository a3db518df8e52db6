"""``ccc study virtual-truck CSV…``: a virtual CCC truck behind a real OpenACC platoon, closed-loop in the graph.

Every present vehicle of the recording becomes a ``replay`` vehicle (its motion and its BSMs from the file, see
:class:`sim_node.world.ReplayTraffic`); the truck is appended behind the last one at the uniform-flow gap for its
speed, radar to it. Three variants run through the node graph (sim, perception, planning, execution, recorder):

* ``predecessor_only``: the radar link only (an ACC-like baseline with the same execution level);
* ``ccc_configured``: the same radar link plus V2V links (β only, α = 0) to the chosen broadcasters;
* ``ccc_perceived``: the same link slots, filled by the senders perception finds causal with that link length;
* ``ccc_designed``: the perceived slots with gains the truck designs for the links it has
  (:mod:`ccc_ros.planning.design`), predecessor-only gains without V2V, the certificate once a second.

Metrics (:func:`metrics`) per variant and for the real last car against the head are written to
``OUT/<file>/report.json``, a speed plot to ``OUT/<file>/speeds.png`` and a table of every file to
``OUT/report.md``. ``--inprocess`` runs every variant with the in-process loop instead (the same planner,
perception pipeline and execution objects without DDS; for tuning — the graph is the product).
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import yaml

from .virtual_truck_cli import REPO, VARIANTS, add_parser  # noqa: F401 - the study's variants and its parser

DEFAULT_LAST_LENGTH_M = 4.8      # the last car has no follower in the file, hence no measured length
TRUCK_LENGTH_M = 12.0
# One set of settings for every file (tuned on the shared OpenACC files; see docs/virtual_truck.md).
RADAR_LINK = {"alpha": 0.4, "beta": 0.2, "delay": 0.3}
BASELINE_RADAR_LINK = {"alpha": 0.4, "beta": 0.5, "delay": 0.3}
V2V_BETA = 0.4
V2V_DELAY_S = 0.2
RANGE_POLICY = {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0}
TRANSIENT_S = 10.0
DECEL_LIMIT_MPS2 = 3.0           # "time at the limit": truck deceleration beyond the guard's comfort threshold


@dataclass
class Series:
    """What the metrics need, on one time base."""

    t: np.ndarray
    head: np.ndarray          # head speed
    ahead: np.ndarray         # speed of the vehicle the evaluated one follows
    own: np.ndarray           # evaluated vehicle's speed
    gap: np.ndarray           # its bumper-to-bumper gap
    accel: np.ndarray | None = None
    engine_power_w: np.ndarray | None = None
    v2v_active: np.ndarray | None = None
    collision: bool = False


def _ratios(x: np.ndarray, ref: np.ndarray) -> tuple[float, float]:
    sx, sr = float(np.std(x)), float(np.std(ref))
    lx, lr = float(np.abs(x - x.mean()).max()), float(np.abs(ref - ref.mean()).max())
    return (sx / sr if sr > 1e-9 else math.nan), (lx / lr if lr > 1e-9 else math.nan)


def metrics(s: Series, transient_s: float = TRANSIENT_S) -> dict:
    """Speed-perturbation ratios (std and L-inf of v - mean v) against the head and the vehicle ahead, gap,
    deceleration, jerk, energy and link use, after ``transient_s``."""
    late = s.t >= min(transient_s, s.t[-1] / 2)
    t, own = s.t[late], s.own[late]
    dt = float(np.median(np.diff(t)))
    std_h, linf_h = _ratios(own, s.head[late])
    std_p, linf_p = _ratios(own, s.ahead[late])
    acc = s.accel[late] if s.accel is not None else np.gradient(own, t)
    # jerk on 10 Hz means of the acceleration (the 50 Hz samples carry integration-step noise)
    m = max(1, int(round(0.1 / dt)))
    a10 = acc[: len(acc) // m * m].reshape(-1, m).mean(axis=1)
    jerk = np.diff(a10) / (m * dt)
    dist_km = float(np.sum(0.5 * (own[1:] + own[:-1]) * np.diff(t))) / 1000.0
    pos_work = float(np.sum(np.maximum(acc * own, 0.0)) * dt)   # J/kg
    out = {"std_ratio_vs_head": std_h, "linf_ratio_vs_head": linf_h,
           "std_ratio_vs_predecessor": std_p, "linf_ratio_vs_predecessor": linf_p,
           "min_gap_m": float(s.gap[late].min()), "gap_swing_m": float(s.gap[late].max() - s.gap[late].min()),
           "collision": bool(s.collision or s.gap.min() < 0.0),
           "max_decel_mps2": float(max(0.0, -acc.min())),
           "time_decel_over_3_s": float(np.count_nonzero(acc < -DECEL_LIMIT_MPS2) * dt),
           "speed_std_mps": float(np.std(own)), "rms_jerk_mps3": float(np.sqrt(np.mean(jerk ** 2))) if len(jerk)
           else math.nan,
           "positive_accel_work_j_per_kg_km": pos_work / dist_km if dist_km > 0 else math.nan,
           "distance_km": dist_km}
    if s.engine_power_w is not None:
        e = float(np.sum(np.maximum(s.engine_power_w[late], 0.0)) * dt) / 3.6e6
        out["positive_traction_energy_kwh_per_km"] = e / dist_km if dist_km > 0 else math.nan
    if s.v2v_active is not None:
        out["time_v2v_links_active_s"] = float(np.count_nonzero(s.v2v_active[late]) * dt)
        out["time_evaluated_s"] = float(t[-1] - t[0])
    return out


def measured_amplification(t: np.ndarray, source: np.ndarray, own: np.ndarray, transient_s: float = TRANSIENT_S,
                           energy_share: float = 0.1) -> dict:
    """Amplification |V_own(w)| / |V_source(w)| where the source has energy: Welch spectra (64 s segments) of the
    speed perturbations after ``transient_s``, the largest ratio of the square roots over the frequencies where
    the source's spectrum is above ``energy_share`` of its peak (elsewhere the ratio is noise over noise)."""
    from scipy.signal import welch
    late = t >= min(transient_s, t[-1] / 2)
    dt = float(np.median(np.diff(t)))
    x, y = source[late] - source[late].mean(), own[late] - own[late].mean()
    nper = min(len(x), int(round(64.0 / dt)))
    f, px = welch(x, fs=1 / dt, nperseg=nper)
    _, py = welch(y, fs=1 / dt, nperseg=nper)
    band = (px > energy_share * px[1:].max()) & (f > 0)
    ratio = np.sqrt(py[band] / px[band])
    k = int(np.argmax(ratio))
    return {"amplification": float(ratio[k]), "omega": float(2 * np.pi * f[band][k]),
            "band_omega": [float(2 * np.pi * f[band].min()), float(2 * np.pi * f[band].max())]}


def certificate_check(series: Series, certificates: list[dict], tolerance: float = 0.1, speeds=None,
                      truck: int | None = None) -> dict:
    """The certified peak of the run against the measured amplification from the truck's predecessor and from
    the farthest car it linked to (the link length held longest while designed; needs the run's ``speeds``
    and ``truck`` index), and from the head.

    Verdict: a run ``certified`` (model validated) for most of its time that measures more than 1 +
    ``tolerance`` from its predecessor or its farthest linked car is a failure of the certificate (``fail``,
    else ``pass``); a run designed for most of its time but mostly ``unverified`` made the claim for the prior
    only (``unverified, exceeded`` / ``unverified, within``); otherwise ``no claim``."""
    held = [c for c in certificates if c["state"] != "uncertified"]
    share = len(held) / max(1, len(certificates))
    states = {k: sum(c["state"] == k for c in certificates) for k in ("certified", "unverified", "uncertified")}
    peak = max((c["peak_gain"] for c in held), default=float("nan"))
    pred = measured_amplification(series.t, series.ahead, series.own)
    head = measured_amplification(series.t, series.head, series.own)
    far = None
    lengths = [max(lk[0] for lk in c["links"]) for c in held if c.get("links")]
    if speeds is not None and truck is not None and lengths:
        n = max(set(lengths), key=lengths.count)
        if 0 <= truck - n < truck:
            far = {**measured_amplification(series.t, speeds[:, truck - n], series.own), "link_length": int(n)}
    worst = max(pred["amplification"], far["amplification"] if far else -math.inf)
    exceeded = worst > 1 + tolerance
    if states["certified"] >= 0.5 * max(1, len(certificates)):
        verdict = "fail" if exceeded else "pass"
    elif share >= 0.5:
        verdict = "unverified, exceeded" if exceeded else "unverified, within"
    else:
        verdict = "no claim"
    return {"time_share_designed": share, "states_s": states, "certified_peak": peak, "from_predecessor": pred,
            "from_farthest_linked": far, "from_head": head, "tolerance": tolerance, "verdict": verdict}


def certificate_table(reports: list[dict]) -> str:
    """Markdown: per file, the designed run's certified peak against the measured amplification, verdict."""
    lines = ["| file | time certified / unverified / uncertified [s] | certified peak |G| | measured pred → truck "
             "(at ω rad/s) | measured farthest linked → truck (n) | verdict |", "|---|---|---|---|---|---|"]
    for rep in reports:
        c = rep.get("runs", {}).get("ccc_designed", {}).get("certificate_check")
        if not c:
            continue
        st = c.get("states_s", {})
        far = c.get("from_farthest_linked")
        lines.append(f"| {rep['file']} | {st.get('certified', 0)} / {st.get('unverified', 0)} / "
                     f"{st.get('uncertified', 0)} | {c['certified_peak']:.3f} | "
                     f"{c['from_predecessor']['amplification']:.3f} ({c['from_predecessor']['omega']:.3f}) | "
                     + (f"{far['amplification']:.3f} (n = {far['link_length']})" if far else "—")
                     + f" | {c['verdict']} |")
    return "\n".join(lines) + "\n" if len(lines) > 2 else ""


# ---- scenario ----------------------------------------------------------------------------------------------
def pair_lengths(f) -> dict[int, float]:
    """Effective length of each recorded vehicle that has a recorded follower: median of the GNSS
    antenna-to-antenna distance minus IVS (a constant per pair, docs/road_coordinate.md)."""
    out = {}
    for k, v in f.vehicles.items():
        nxt = f.vehicles.get(k + 1)
        if v.ivs is None or nxt is None:
            continue
        d = np.hypot(v.E - nxt.E, v.N - nxt.N) - v.ivs
        d = d[np.isfinite(d)]
        if d.size:
            out[k] = float(np.median(d))
    return out


def default_broadcasters(present: list[int]) -> list[int]:
    """The 2nd and 3rd present vehicle ahead of the truck (the reference study's choice)."""
    return present[-3:-1][::-1] if len(present) >= 3 else present[:-1]


def variant_links(variant: str) -> str:
    """How a variant's truck gets its V2V links: chosen and sized by perception (``ccc_perceived``) or as
    configured (``ccc run --links``, ``run_in_process(links=)``)."""
    return "perception" if variant in ("ccc_perceived", "ccc_designed") else "configured"


def build_scenario(csv: Path, variant: str, broadcasters: list[int] | None = None, duration: float | None = None,
                   start: float = 0.0, channel: dict | None = None) -> dict:
    """The scenario mapping of one variant (kind replay vehicles + the truck)."""
    from ccc_ros.io.openacc import read_openacc
    f = read_openacc(csv)
    present = f.present
    lengths = pair_lengths(f)
    bc = default_broadcasters(present) if broadcasters is None else list(broadcasters)
    bad = [b for b in bc if b not in present[:-1]]
    if bad:
        raise ValueError(f"--broadcasters: {bad} are not recorded vehicles ahead of the last one "
                         f"({present[-1]}); present: {present}")
    vehicles = [{"kind": "replay", "broadcasts": True, "name": f"{k}:{f.vehicles[k].name}",
                 "length": round(lengths.get(k, DEFAULT_LAST_LENGTH_M), 3),
                 "source": {"path": str(Path(csv).resolve()), "vehicle": k, "start": start}} for k in present]
    m = len(present)
    radar = {"from": m - 1, **(BASELINE_RADAR_LINK if variant == "predecessor_only" else RADAR_LINK)}
    links = [radar]
    if variant != "predecessor_only":
        links += [{"from": present.index(b), "alpha": 0.0, "beta": V2V_BETA, "delay": V2V_DELAY_S} for b in bc]
    vehicles.append({"kind": "truck", "length": TRUCK_LENGTH_M, "links": links})
    avail = float(f.time[-1] - f.time[0]) - start
    return {"name": f"virtual-truck-{Path(csv).stem}-{variant}",
            "description": f"virtual CCC truck behind the OpenACC recording {Path(csv).name} ({variant})",
            "range_policy": RANGE_POLICY, "vehicles": vehicles,
            "channel": channel or {"latency": 0.0, "jitter": 0.0, "loss": 0.0, "range": 1000.0},
            "disturbances": False, "duration": round(min(duration or avail, avail), 1), "seed": 1,
            "planning": {"mode": variant_links(variant),
                         **({"gains": "designed", "predecessor_only": {k: BASELINE_RADAR_LINK[k]
                                                                      for k in ("alpha", "beta")}}
                            if variant == "ccc_designed" else {})}}


# ---- running -----------------------------------------------------------------------------------------------
def run_graph(scenario: Path, run_dir: Path, links: str, domain_id: int | None = None) -> dict:
    """One graph run (lockstep), the gains the scenario's planning.gains (as in process); returns its summary
    (as ``ccc run`` writes it)."""
    from ccc_ros.bag.summary import merge_topic_stats, summarize_bag
    from ccc_ros.launch.graph import Graph, RunOptions
    from ccc_ros.network import load_network
    network = load_network(scenario)
    run_dir.mkdir(parents=True, exist_ok=True)
    graph = Graph(network, RunOptions(scenario=scenario, run_dir=run_dir, links=links,
                                                domain_id=domain_id))
    graph.start()
    result = graph.run()
    summary = {"completed": result.completed, "failed_nodes": result.failed, "messages": result.messages}
    if result.completed:
        summary |= summarize_bag(run_dir)
    _, sim = merge_topic_stats(run_dir / "stats")
    summary["wall_time_s"] = sim.get("wall_time_s")
    summary["realtime_factor"] = sim.get("realtime_factor")
    (run_dir / "summary.json").write_text(json.dumps(summary, indent=2, default=str) + "\n")
    if not result.completed:
        raise RuntimeError(f"graph run {run_dir} did not complete: {result.messages}")
    return summary


def series_from_bag(bag: Path) -> tuple[Series, dict]:
    """The truck's series from a run's bag, and the raw speed arrays for plotting."""
    from ccc_ros.bag.reader import read_messages, stamp_s
    truth, state, v2v = {}, {}, {}
    coll, truck, lengths = False, -1, None
    for topic, _, msg in read_messages(bag, ["/sim/truth", "/vehicle/state", "/planning/desired"]):
        t = round(stamp_s(msg.header.stamp), 4)
        if topic == "/sim/truth":
            truth[t] = (np.asarray(msg.position), np.asarray(msg.speed), np.asarray(msg.acceleration))
            coll |= bool(msg.collision)
            truck, lengths = int(msg.truck_index), np.asarray(msg.length)
        elif topic == "/vehicle/state":
            state[t] = msg.engine_torque * msg.engine_speed
        else:
            v2v[t] = any(lk.active and not lk.radar for lk in msg.links)
    ts = np.array(sorted(truth))
    pos = np.array([truth[t][0] for t in ts])
    spd = np.array([truth[t][1] for t in ts])
    acc = np.array([truth[t][2][truck] for t in ts])
    gap = pos[:, truck - 1] - lengths[truck - 1] - pos[:, truck]
    s = Series(ts, spd[:, 0], spd[:, truck - 1], spd[:, truck], gap, acc,
               np.array([state.get(t, 0.0) for t in ts]), np.array([v2v.get(t, False) for t in ts]), coll)
    return s, {"t": ts, "speeds": spd, "positions": pos, "lengths": lengths, "truck": truck}


def series_from_loop(res) -> tuple[Series, dict]:
    """The truck's series from an in-process run (tuning)."""
    i = res.truck
    gap = res.positions[:, i - 1] - res.lengths[i - 1] - res.positions[:, i]
    s = Series(res.t, res.speeds[:, 0], res.speeds[:, i - 1], res.speeds[:, i], gap, None, None,
               None, res.collision)
    return s, {"t": res.t, "speeds": res.speeds, "positions": res.positions, "lengths": res.lengths, "truck": i}


def real_last_car(raw: dict) -> Series:
    """The last replayed car against the head and its own predecessor (the recording, on the run's time base)."""
    i = raw["truck"] - 1
    pos, spd, L = raw["positions"], raw["speeds"], raw["lengths"]
    gap = pos[:, i - 1] - L[i - 1] - pos[:, i]
    return Series(raw["t"], spd[:, 0], spd[:, i - 1], spd[:, i], gap)


def plot(path: Path, title: str, raws: dict[str, dict]) -> None:
    """Speeds of head, last real car and truck, one panel per variant."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(len(raws), 1, figsize=(11, 2.6 * len(raws)), sharex=True, squeeze=False)
    for ax, (name, raw) in zip(axes[:, 0], raws.items()):
        i = raw["truck"]
        ax.plot(raw["t"], raw["speeds"][:, 0], lw=0.8, color="0.5", label="head (real)")
        ax.plot(raw["t"], raw["speeds"][:, i - 1], lw=0.9, color="tab:red", label="last real car")
        ax.plot(raw["t"], raw["speeds"][:, i], lw=1.2, color="tab:blue", label="virtual truck")
        ax.set_ylabel("speed [m/s]")
        ax.set_title(name, fontsize=9, loc="left")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="lower left", fontsize=8, ncol=3)
    axes[-1, 0].set_xlabel("time [s]")
    fig.suptitle(title, fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def inprocess_variant(scenario: dict, base_dir: str, variant: str) -> tuple[Series, dict, dict]:
    """One variant in the in-process loop (a sweep point: it needs only the scenario mapping and the recording
    it names); returns (series, raw arrays, run info)."""
    from ccc_ros.network import parse_network

    from .inprocess import run_in_process
    t0 = time.monotonic()
    network = parse_network(scenario, base_dir=Path(base_dir), source=scenario.get("name", variant))
    loop = run_in_process(network, links=variant_links(variant))
    series, raw = series_from_loop(loop)
    info = {"mode": "inprocess"}
    if "perception_assignments" in loop.extra:
        info["planning"] = {"perception_assignments": loop.extra["perception_assignments"][:40]}
    if "certificate" in loop.extra:
        info["certificate"] = loop.extra["certificate"]
        info["certificate_check"] = certificate_check(series, loop.extra["certificates"], speeds=raw["speeds"],
                                                      truck=raw["truck"])
        info["certificates"] = loop.extra["certificates"]
        info["gain_schedule"] = loop.extra["gain_schedule"]
    info["wall_time_s"] = time.monotonic() - t0
    return series, raw, info


def graph_variant(scenario_path: Path, run_dir: Path, variant: str, domain_id: int | None) -> tuple[Series, dict, dict]:
    """One variant through the node graph (its bag under ``run_dir``); returns (series, raw arrays, run info)."""
    t0 = time.monotonic()
    summary = run_graph(scenario_path, run_dir, variant_links(variant), domain_id)
    series, raw = series_from_bag(run_dir)
    info = {"mode": "graph", "realtime_factor": summary.get("realtime_factor"),
            "guard_or_fallback_steps": summary.get("fallback_steps"), "planning": _planning_stats(run_dir)}
    if "certificate" in summary:
        # designed gains: the certificates the planning node published, checked as in process
        from ccc_ros.bag.summary import bag_certificates
        certs = [c.as_dict() for c in bag_certificates(run_dir)]
        info["certificate"] = summary["certificate"]
        info["certificate_check"] = certificate_check(series, certs, speeds=raw["speeds"], truck=raw["truck"])
        info["certificates"] = certs
        if "gain_schedule" in info["planning"]:
            # where the in-process run's report has it
            info["gain_schedule"] = info["planning"].pop("gain_schedule")
    info["wall_time_s"] = time.monotonic() - t0
    return series, raw, info


def write_scenarios(csv: Path, out: Path, variants: tuple[str, ...], broadcasters: list[int] | None,
                    duration: float | None, start: float) -> dict[str, tuple[dict, Path]]:
    """Each variant's scenario mapping, also written to OUT/<stem>/scenario_<variant>.yaml."""
    fdir = out / Path(csv).stem
    fdir.mkdir(parents=True, exist_ok=True)
    scenarios = {}
    for variant in variants:
        scen = build_scenario(csv, variant, broadcasters, duration, start)
        sp = fdir / f"scenario_{variant}.yaml"
        sp.write_text(yaml.safe_dump(scen, sort_keys=False, width=120))
        scenarios[variant] = (scen, sp)
    return scenarios


def study_file(csv: Path, out: Path, broadcasters: list[int] | None = None, duration: float | None = None,
               inprocess: bool = False, variants: tuple[str, ...] = VARIANTS, keep_bags: Path | None = None,
               log=print, domain_id: int | None = None, start: float = 0.0) -> dict:
    """All variants on one file, one after the other; writes OUT/<stem>/{report.json, speeds.png,
    scenario_*.yaml}."""
    stem = Path(csv).stem
    scenarios = write_scenarios(csv, out, variants, broadcasters, duration, start)
    bag_root = keep_bags or Path(tempfile.mkdtemp(prefix=f"vt_{stem}_"))
    runs = {}
    try:
        for variant, (scen, sp) in scenarios.items():
            if inprocess:
                runs[variant] = inprocess_variant(scen, str(sp.parent), variant)
            else:
                runs[variant] = graph_variant(sp, bag_root / variant, variant, domain_id)
            log(variant_line(stem, variant, runs[variant]))
    finally:
        if keep_bags is None:
            shutil.rmtree(bag_root, ignore_errors=True)
    return file_report(csv, out, runs, broadcasters, duration, start)


def variant_line(stem: str, variant: str, run: tuple[Series, dict, dict]) -> str:
    """One log line: a variant's float metrics and its wall time."""
    series, _, info = run
    return (f"  {stem} {variant}: " + ", ".join(f"{k}={v:.3g}" for k, v in metrics(series).items()
                                               if isinstance(v, float)) + f" ({info['wall_time_s']:.0f} s)")


def file_report(csv: Path, out: Path, runs: dict[str, tuple[Series, dict, dict]], broadcasters: list[int] | None,
                duration: float | None, start: float, failed: list[dict] = ()) -> dict:
    """The report of one file from its variants' runs (at least one); writes OUT/<stem>/{report.json,
    speeds.png}. ``failed``: the file's variants that could not be run (named in report.json)."""
    fdir = out / Path(csv).stem
    report: dict = {"file": Path(csv).name, "variants": {}, "runs": {}}
    raws = {}
    for variant, (series, raw, info) in runs.items():
        info = {**info, "sim_time_s": float(raw["t"][-1] - raw["t"][0])}
        report["variants"][variant] = metrics(series)
        report["runs"][variant] = info
        raws[variant] = raw
    first = next(iter(raws.values()))
    report["real_last_car"] = metrics(real_last_car(first))
    scen = build_scenario(csv, "ccc_configured", broadcasters, duration, start)
    report["setup"] = {"replayed": [v["name"] for v in scen["vehicles"][:-1]],
                       "broadcasters_linked": [scen["vehicles"][lk["from"]]["name"]
                                               for lk in scen["vehicles"][-1]["links"][1:]],
                       "radar_link": RADAR_LINK, "baseline_radar_link": BASELINE_RADAR_LINK,
                       "v2v_beta": V2V_BETA, "v2v_delay_s": V2V_DELAY_S, "range_policy": RANGE_POLICY,
                       "transient_s": TRANSIENT_S, "start_s": start, "duration_s": scen["duration"], "code": _revision()}
    if failed:
        report["failed_points"] = list(failed)
    plot(fdir / "speeds.png", f"{Path(csv).name}: head, last real car and the virtual truck", raws)
    (fdir / "report.json").write_text(json.dumps(report, indent=2, allow_nan=True) + "\n")
    return report


def _revision() -> str:
    """git commit of the code that ran (+ 'dirty' when the working tree had changes)."""
    import subprocess
    try:
        rev = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return rev + (" (dirty)" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _planning_stats(run_dir: Path) -> dict:
    """Link events and perception assignments the planning node logged (stats/planning_node.json)."""
    p = run_dir / "stats" / "planning_node.json"
    if not p.is_file():
        return {}
    data = json.loads(p.read_text())
    extra = data.get("extra", data)
    return {"link_events": extra.get("link_events", [])[:40], "n_link_events": len(extra.get("link_events", [])),
            "rejected": extra.get("rejected", {}),
            "perception_assignments": extra.get("perception_assignments", [])[:40],
            **{k: extra[k] for k in ("certificate_transitions", "gain_schedule") if k in extra}}


COLUMNS = (("std_ratio_vs_predecessor", "std/last car"), ("linf_ratio_vs_predecessor", "L∞/last car"),
           ("std_ratio_vs_head", "std/head"), ("linf_ratio_vs_head", "L∞/head"), ("min_gap_m", "min gap [m]"),
           ("gap_swing_m", "gap swing [m]"), ("collision", "collision"), ("max_decel_mps2", "max decel [m/s²]"),
           ("time_decel_over_3_s", "t(decel>3) [s]"), ("rms_jerk_mps3", "RMS jerk [m/s³]"),
           ("speed_std_mps", "speed std [m/s]"), ("positive_traction_energy_kwh_per_km", "E+ [kWh/km]"),
           ("positive_accel_work_j_per_kg_km", "a·v+ [J/kg/km]"), ("time_v2v_links_active_s", "V2V active [s]"))


def markdown(reports: list[dict]) -> str:
    """One table row per file and variant (and the real last car)."""
    head = "| file | vehicle | " + " | ".join(c for _, c in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
    for rep in reports:
        rows = [*rep["variants"].items(), ("real last car", rep["real_last_car"])]
        for name, m in rows:
            cells = []
            for key, _ in COLUMNS:
                v = m.get(key)
                cells.append("—" if v is None else ("**yes**" if v is True else "no" if v is False
                                                    else f"{v:.3g}"))
            lines.append(f"| {rep['file']} | {name} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def virtual_truck(args: argparse.Namespace) -> int:
    """Run the study on every CSV; write the per-file reports and OUT/report.md."""
    from ccc_ros.io.records import DataError
    args.out.mkdir(parents=True, exist_ok=True)
    if args.inprocess:
        return _virtual_truck_sweep(args)
    reports, failed = [], []
    for csv in args.csv:
        print(f"virtual-truck: {csv}", file=sys.stderr)
        try:
            keep = args.keep_bags / Path(csv).stem if args.keep_bags else None
            reports.append(study_file(csv, args.out, args.broadcasters, args.duration, False,
                                      tuple(args.variants), keep, log=lambda m: print(m, file=sys.stderr),
                                      domain_id=args.domain_id, start=args.start))
        except (DataError, ValueError) as exc:
            print(f"ccc study virtual-truck: {exc}", file=sys.stderr)
            return 2
        except RuntimeError as exc:      # a graph run failed: report it, go on with the other files
            print(f"ccc study virtual-truck: {csv}: {exc}", file=sys.stderr)
            failed.append(str(csv))
    _write_reports(args, reports)
    return 1 if failed else 0


def _virtual_truck_sweep(args: argparse.Namespace) -> int:
    """``--inprocess``: every (file, variant) is a point of one sweep (:mod:`ccc_studies.sweep`, local or on
    ``--scheduler``); a point that failed is named in its file's report.json and under the table."""
    from ccc_ros.io.records import DataError

    from .sweep import Point, check_sweep_arguments, failed_points_markdown, run_study_sweep
    points = []
    try:
        check_sweep_arguments(args)
        for csv in args.csv:
            scenarios = write_scenarios(csv, args.out, tuple(args.variants), args.broadcasters, args.duration,
                                        args.start)
            points += [Point(inprocess_variant, (scen, str(sp.parent), variant),
                             {"file": Path(csv).name, "variant": variant})
                       for variant, (scen, sp) in scenarios.items()]
    except (DataError, ValueError) as exc:
        print(f"ccc study virtual-truck: {exc}", file=sys.stderr)
        return 2
    outcome = run_study_sweep(points, args, "virtual-truck")
    if outcome is None:
        return 2
    reports = []
    for csv in args.csv:
        mine = [i for i, p in enumerate(points) if p.params["file"] == Path(csv).name]
        failed = [f for f in outcome.failed if f["index"] in mine]
        runs = {points[i].params["variant"]: outcome.results[i] for i in mine
                if all(f["index"] != i for f in failed)}
        for variant, run in runs.items():
            print(variant_line(Path(csv).stem, variant, run), file=sys.stderr)
        if runs:
            reports.append(file_report(csv, args.out, runs, args.broadcasters, args.duration, args.start, failed))
    _write_reports(args, reports, failed_points_markdown(outcome.failed))
    return 1 if outcome.failed else 0


def _write_reports(args: argparse.Namespace, reports: list[dict], failed_md: str = "") -> None:
    """OUT/report.json (one file studied) or OUT/report.md (several), and the table on stdout."""
    if len(args.csv) == 1 and reports:    # the contract: DIR/report.json for the file studied (not for a failed run)
        (args.out / "report.json").write_text(json.dumps(reports[0], indent=2) + "\n")
    table = markdown(reports) + (f"\n{failed_md}" if failed_md else "")
    cert = certificate_table(reports)
    if cert:
        table += "\nCertificate check (ccc_designed):\n\n" + cert
    if args.csv and len(args.csv) > 1:
        (args.out / "report.md").write_text(table)
    print(table)
