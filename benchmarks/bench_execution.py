#!/usr/bin/env python3
"""Execution level offline (no ROS): benchmark (4.6) vs ASMC (4.15)-(4.19) on the Fig. 4.1 network.

Prints, per leader profile, the RMS gap-tracking error (truck gap minus desired gap) of both controllers
and their ratio, plus the cost of one execution-level step (ASMC, shift map, torque split) in microseconds. Usage:

    python benchmarks/bench_execution.py                 # default scenario, paper + tuned
    python benchmarks/bench_execution.py --profile stopgo --profile csv:FILE:COLUMN
    python benchmarks/bench_execution.py --ablation       # what each change buys
    python benchmarks/bench_execution.py --benchmark-mass 30000,40000,50000   # Fig. 4.3?
    python benchmarks/bench_execution.py --plot /tmp/exec_figs   # PNG panels

Profiles: ``scenario`` (the leader of scenarios/default.yaml), ``stopgo`` (synthetic 0-20 m/s ramps with
stops), ``csv:PATH:COLUMN[:TIME_COLUMN]``, ``mat:PATH:VAR`` (a plain vector at 0.1 s, e.g. truck_1.mat:v1).
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT / "ccc_ros"), str(ROOT / "ccc_studies")]

from ccc_ros.execution.asmc import TUNED_GAINS, AsmcGains  # noqa: E402
from ccc_studies.offline_execution import fig41_network, load_head_speed, run_closed_loop  # noqa: E402
from ccc_ros.models.profiles import SpeedProfile, read_csv_speed  # noqa: E402
from ccc_ros.models.truck import ShiftMap, TruckParams  # noqa: E402


def stopgo_profile() -> SpeedProfile:
    """Synthetic stop-and-go leader: 0 -> 20 -> 0 -> 12 -> 0 -> 20 -> 8 -> 20 m/s ramps with stops."""
    times = [0, 5, 25, 45, 60, 75, 90, 105, 115, 140, 160, 175, 200, 220, 240, 300]
    speeds = [0, 0, 20, 20, 0, 0, 12, 12, 0, 20, 20, 8, 8, 20, 20, 20]
    return SpeedProfile(lambda t: np.interp(t, times, speeds), "synthetic stop-and-go 0-20 m/s")


def get_profile(spec: str):
    """(speed function, network, description, duration) for a --profile value."""
    if spec == "scenario":
        prof, net, desc = load_head_speed()
        return prof, net, desc, min(net.duration, 300.0)
    if spec == "stopgo":
        return stopgo_profile(), fig41_network(), "synthetic stop-and-go 0-20 m/s", 300.0
    kind, _, rest = spec.partition(":")
    if kind == "csv":
        parts = rest.split(":")
        t, v = read_csv_speed(parts[0], parts[1], parts[2] if len(parts) > 2 else None)
    elif kind == "mat":
        import scipy.io as sio
        path, var = rest.rsplit(":", 1)
        v = np.asarray(sio.loadmat(path, squeeze_me=True)[var], dtype=float)
        t = np.arange(len(v)) * 0.1
    else:
        raise SystemExit(f"--profile {spec!r}: unknown kind (scenario, stopgo, csv:..., mat:...)")
    return (SpeedProfile(lambda tt: np.interp(tt, t, v), spec), fig41_network(),
            f"{spec} ({v.min():.1f}-{v.max():.1f} m/s)", min(float(t[-1]), 300.0))


def compare(prof, net, duration, label, seed=1, **kw):
    """Run both controllers; returns (benchmark summary, asmc summary)."""
    bkw = {k: v for k, v in kw.items() if k not in ("gains", "anti_windup")}
    wall = time.perf_counter()
    b = run_closed_loop(prof, duration, "benchmark", network=net, seed=seed, **bkw).summary()
    a = run_closed_loop(prof, duration, "asmc", network=net, seed=seed, **kw).summary()
    wall = time.perf_counter() - wall
    ratio = a["tracking_rms_gap_m"] / b["tracking_rms_gap_m"]
    print(f"  {label:44s} bench {b['tracking_rms_gap_m']:7.3f} m  asmc {a['tracking_rms_gap_m']:7.4f} m  "
          f"ratio {ratio:6.3f}  asmc max|e| {a['tracking_max_gap_m']:5.2f} m  speed rms {a['tracking_rms_speed_mps']:.3f}"
          f"  torque [{a['torque_min_nm']:.0f}, {a['torque_max_nm']:.0f}]  brake max {a['brake_max_n'] / 1e3:.0f} kN"
          f"  shifts {b['gear_shifts']}/{a['gear_shifts']} reversals<2s {b['shift_reversals_within_2s']}/"
          f"{a['shift_reversals_within_2s']}  collision {b['collision']}/{a['collision']}  "
          f"exec step {a['update_us']:.1f} us  ({wall:.1f} s wall)", flush=True)
    return b, a


def plot_panels(r, path: Path, title: str) -> None:
    """Fig. 4.3 / 4.4 style panels of one offline run: gap, speed, torque, gear, brake, theta_hat vs truth."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(5, 2, figsize=(11, 13), sharex=True)
    ax = ax.ravel()
    ax[0].plot(r.t, r.gap, label="h3,2"); ax[0].plot(r.t, r.gap_d, "k-.", label="h3d,2"); ax[0].set_ylabel("gap [m]")
    ax[1].plot(r.t, r.v, label="v3"); ax[1].plot(r.t, r.v_d, "k-.", label="v3d")
    ax[1].plot(r.t, r.v_head, ":", color="grey", label="v0"); ax[1].set_ylabel("speed [m/s]")
    ax[2].plot(r.t, r.engine_torque); ax[2].set_ylabel("engine torque [N m]")
    ax[3].plot(r.t, r.gear, drawstyle="steps-post"); ax[3].set_ylabel("gear")
    ax[4].plot(r.t, r.brake / 1e3); ax[4].set_ylabel("service brake [kN]")
    ax[5].plot(r.t, r.gap - r.gap_d); ax[5].set_ylabel("gap error [m]")
    names = ["theta1 = m_eff R", "theta2 = m g R", "theta3 = r m g R", "theta4 = k R"]
    for j in range(4):
        ax[6 + j].plot(r.t, r.theta_hat[:, j], label="estimate")
        ax[6 + j].axhline(r.theta_true[j], color="k", ls="--", label="true")
        ax[6 + j].set_ylabel(names[j])
    for a in ax:
        a.grid(alpha=0.3)
    ax[0].legend(); ax[1].legend(); ax[6].legend()
    ax[-1].set_xlabel("t [s]"); ax[-2].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)


def sweep_benchmark_mass(masses, args) -> int:
    """Benchmark (4.6) with growing mass estimates: torque rate and shifts show when it starts to oscillate."""
    from ccc_ros.execution.benchmark import ParameterEstimate
    theta1 = TruckParams().theta()[0]
    for spec in args.profile or ["scenario"]:
        prof, net, desc, duration = get_profile(spec)
        duration = args.duration or duration
        print(f"profile {desc}, {duration:.0f} s, benchmark (4.6), k/r/R estimates of section 4.2")
        for m in masses:
            est = ParameterEstimate(mass=m)
            r = run_closed_loop(prof, duration, "benchmark", network=net, seed=args.seed, estimate=est)
            s = r.summary()
            rate = float(np.mean(np.abs(np.diff(r.engine_torque))) / (r.t[1] - r.t[0]))
            print(f"  m_hat {m:8.0f} kg  theta1_hat/theta1 {est.theta()[0] / theta1:5.2f}  rms gap err "
                  f"{s['tracking_rms_gap_m']:6.2f} m  max {s['tracking_max_gap_m']:6.2f} m  mean |dT_e/dt| "
                  f"{rate:7.0f} N m/s  shifts {s['gear_shifts']:3d}  collision {s['collision']}", flush=True)
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--profile", action="append", help="leader profile (repeatable); default: scenario")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--duration", type=float, default=None)
    ap.add_argument("--ablation", action="store_true", help="also show what each change contributes")
    ap.add_argument("--plot", metavar="DIR", help="write Fig. 4.3/4.4-style PNG panels of both controllers")
    ap.add_argument("--benchmark-mass", type=str, default=None, metavar="M1,M2,...",
                    help="benchmark only, with these mass estimates [kg]: when does (4.6) oscillate (Fig. 4.3)?")
    args = ap.parse_args(argv)
    if args.plot:
        prof, net, desc, duration = get_profile((args.profile or ["scenario"])[0])
        duration = args.duration or duration
        out = Path(args.plot)
        for ctrl, name in (("benchmark", "fig43_benchmark"), ("asmc", "fig44_asmc")):
            r = run_closed_loop(prof, duration, ctrl, network=net, seed=args.seed, gains=TUNED_GAINS)
            s = r.summary()
            plot_panels(r, out / f"{name}.png", f"offline {ctrl}: {desc}, rms gap error "
                        f"{s['tracking_rms_gap_m']:.3f} m")
            print(f"wrote {out / (name + '.png')}  ({ctrl}: rms gap error {s['tracking_rms_gap_m']:.4f} m)")
        return 0
    if args.benchmark_mass:
        return sweep_benchmark_mass([float(x) for x in args.benchmark_mass.split(",")], args)
    old_shift = ShiftMap(up_hi_rpm=1900.0, down_hi_rpm=1150.0)
    no_brakes = TruckParams(min_engine_torque=0.0, max_brake_force=0.0)
    for spec in args.profile or ["scenario"]:
        prof, net, desc, duration = get_profile(spec)
        duration = args.duration or duration
        print(f"profile {desc}, {duration:.0f} s, seed {args.seed}, control period 0.02 s, sim dt 0.01 s")
        compare(prof, net, duration, "paper gains (l1=1, l2=3e4)", args.seed)
        compare(prof, net, duration, "tuned gains (l1=2, l2=1e5)", args.seed, gains=TUNED_GAINS)
        if args.ablation:
            compare(prof, net, duration, "tuned, no anti-windup", args.seed, gains=TUNED_GAINS, anti_windup=False)
            compare(prof, net, duration, "tuned, old shift map (1900/1150 rpm)", args.seed, gains=TUNED_GAINS,
                    shift_map=old_shift)
            compare(prof, net, duration, "paper gains, lambda2=1e5 only", args.seed,
                    gains=AsmcGains(lambda2=1.0e5))
            compare(prof, net, duration, "tuned, torque in [0, max], no brakes", args.seed, gains=TUNED_GAINS,
                    params=no_brakes)
            compare(prof, net, duration, "tuned, no anti-windup, [0, max], no brakes", args.seed,
                    gains=TUNED_GAINS, params=no_brakes, anti_windup=False)
            compare(prof, net, duration, "tuned, 0.5 s shift time", args.seed, gains=TUNED_GAINS,
                    params=TruckParams(shift_time=0.5))
            compare(prof, net, duration, "tuned, no disturbances", args.seed, gains=TUNED_GAINS,
                    with_disturbances=False)
            for lag in (0.05, 0.1):
                compare(prof, net, duration, f"tuned, {lag} s actuation delay", args.seed, gains=TUNED_GAINS,
                        actuation_delay=lag)
            compare(prof, net, duration, "l1=2, l2=5e4, 0.1 s actuation delay", args.seed,
                    gains=AsmcGains(lambda1=2.0, lambda2=5.0e4), actuation_delay=0.1)
    # cost of one update, isolated from the loop
    from ccc_ros.execution.asmc import AdaptiveSlidingModeController
    c = AdaptiveSlidingModeController(TUNED_GAINS)
    n = 20000
    rng = np.random.default_rng(0)
    x = rng.normal(size=(n, 3)).tolist()
    t0 = time.perf_counter()
    for k in range(n):
        c.update(x[k][0], 20.0 + x[k][1], 0.0, 20.0, 0.1 * x[k][2], 0.01, 0.02, axle_torque_limits=(-4e4, 6e3))
    us = (time.perf_counter() - t0) / n * 1e6
    print(f"ASMC update cost: {us:.1f} us per call (mean of {n}, incl. limits / anti-windup)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
