"""ccc's chain simulator against its peers on one delayed-OVM workload (prints a table, writes JSON).

    . tools/env.sh && python benchmarks/bench_peers.py [--sizes 41 401 4001] [--repeat 1] [--json FILE]

Workload: head + n-1 followers for 200 s; head v0(t) = 22.5 + 6 cos(0.18 t) m/s; followers the optimal velocity
model with reaction delay (2.8): a_i(t) = alpha (V(h_i(t - tau)) - v_i(t - tau)) + beta (v_(i-1)(t - tau) - v_i(t - tau)),
alpha 0.3, beta 0.5 1/s, tau 0.5 s, V(h) = 15 (1 - cos(pi (h - 5) / 30)) for h clipped to [5, 35] m (v_max 30),
length 5 m; start at gap 25 m (V(25) = 22.5), followers at 22.5 m/s, the head at v0(0) = 28.5, constant-speed
history before t = 0. Amplification: max over t in [100, 200] of |v_i - 22.5| / 6, for vehicle 40 and the last.

Solvers (every one in this run; an optional one that does not import is skipped and said so):
* ccc: ``ChainSimulator`` (the sim's integrator), Heun dt = 0.01 s.
* numpy: the baseline, the same Heun scheme written for this chain only (vectorised, a ring buffer of
  tau/dt + 2 steps); every ratio is to it, in the same run.
* fine: the numpy scheme at dt = 0.0025 s, the accuracy reference (Heun is second order: its own error is 1/16
  of dt = 0.01's).
* SUMO (libsumo, step 0.1 s): IDM, and EIDM with a 0.5 s reaction time; SUMO has no delayed OVM, so its
  speeds are a different model's (no accuracy figure; its amplification is its own model's).
* jitcdde: the same DDE compiled to C, adaptive Bogacki-Shampine with Hermite history (rtol = atol = 1e-6);
  compile time is printed apart; by default only for n <= 401 (the C source grows with n; see --jitcdde-max).

Optional dependencies: ``pip install -r requirements-bench.lock`` (docs/performance.md).
"""
from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np

V_STAR, V_AMP, OMEGA = 22.5, 6.0, 0.18
ALPHA, BETA, TAU = 0.3, 0.5, 0.5
LENGTH, GAP, DURATION = 5.0, 25.0, 200.0
DT, DT_FINE, RECORD = 0.01, 0.0025, 0.1
SUMO_STEP = 0.1


def head_speed(t):
    return V_STAR + V_AMP * np.cos(OMEGA * t)


def ovm_speed(h):
    """V(h) of the workload (the range policy (2.9)/(2.11) with h_st 5, h_go 35, v_max 30)."""
    return 15.0 * (1.0 - np.cos(np.pi * (np.clip(h, 5.0, 35.0) - 5.0) / 30.0))


def initial_state(n):
    s = -(LENGTH + GAP) * np.arange(n, dtype=float)
    v = np.full(n, V_STAR)
    v[0] = head_speed(0.0)
    return s, v


def amplification(t, v, i):
    late = t >= 100.0 - 1e-9
    return float(np.abs(v[late, i] - V_STAR).max() / V_AMP)


# --- solvers: each returns (t, v) sampled every RECORD s -------------------------------------------------------

def ccc_network(n):
    """The workload as a ccc scenario (built outside the timed run: parsing and imports are not the solver)."""
    from ccc_ros.analysis.nonlinear_diagram import section34_network_dict
    from ccc_ros.network import parse_network
    return parse_network(section34_network_dict(None, n_vehicles=n, length=LENGTH, initial_gap=GAP,
                                                initial_speed=V_STAR))


def run_ccc(n, dt=DT, net=None):
    from ccc_ros.models.chain import ChainSimulator
    net = ccc_network(n) if net is None else net
    s0, v0 = initial_state(n)
    sim = ChainSimulator(net, head_speed, dt=dt, s0=s0, v0=v0, stop_on_collision=False)
    r = sim.run(DURATION, record_every=int(round(RECORD / dt)))
    return r["t"], r["v"]


def run_numpy(n, dt=DT, frozen_history=False):
    """Heun with the delayed states read from stored steps (tau on the grid), constant-speed history; with
    ``frozen_history`` the history is instead the initial state held still (positions too)."""
    d = int(round(TAU / dt))
    size, every = d + 2, int(round(RECORD / dt))
    s, v = initial_state(n)
    back = np.arange(size)[:, None] * dt * (0.0 if frozen_history else 1.0)
    slots = (-np.arange(size)) % size
    S, Vb = np.empty((size, n)), np.empty((size, n))
    S[slots], Vb[slots] = s - back * v, v

    def accel(sd, vd):
        return ALPHA * (ovm_speed(sd[:-1] - LENGTH - sd[1:]) - vd[1:]) + BETA * (vd[:-1] - vd[1:])

    steps = int(round(DURATION / dt))
    ts, vs = [0.0], [v.copy()]
    for k in range(steps):
        t1 = (k + 1) * dt
        r0, r1 = (k - d) % size, (k + 1 - d) % size
        a0 = accel(S[r0], Vb[r0])
        a1 = accel(S[r1], Vb[r1])      # d >= 1: step k+1-d is stored, no predictor needed
        v_new = np.empty(n)
        v_new[0] = head_speed(t1)
        v_new[1:] = np.maximum(v[1:] + 0.5 * dt * (a0 + a1), 0.0)
        s = s + 0.5 * dt * (v + v_new)
        v = v_new
        k1 = (k + 1) % size
        S[k1], Vb[k1] = s, v
        if (k + 1) % every == 0:
            ts.append(t1)
            vs.append(v.copy())
    return np.array(ts), np.array(vs)


def _sumo_net(path, length):
    with open(path, "w") as f:
        f.write(f"""<net version="1.20" xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance">
  <location netOffset="0.00,0.00" convBoundary="0.00,0.00,{length:.2f},0.00" origBoundary="0,0,{length:.2f},0"
            projParameter="!"/>
  <edge id="e" from="A" to="B" priority="-1">
    <lane id="e_0" index="0" speed="40.00" length="{length:.2f}" shape="0.00,0.00 {length:.2f},0.00"/>
  </edge>
  <junction id="A" type="dead_end" x="0.00" y="0.00" incLanes="" intLanes="" shape="0.00,1.60 0.00,-1.60"/>
  <junction id="B" type="dead_end" x="{length:.2f}" y="0.00" incLanes="e_0" intLanes=""
            shape="{length:.2f},-1.60 {length:.2f},1.60"/>
</net>
""")


def run_sumo(n, model):
    """libsumo, one straight lane; the head's speed set every step (speed mode 0), followers ``model``."""
    import libsumo as ts
    chain = (n - 1) * (LENGTH + GAP)
    length = chain + DURATION * 40.0 + 500.0
    params = {"IDM": 'carFollowModel="IDM" tau="1.0"',
              "EIDM": 'carFollowModel="EIDM" tau="1.0" treaction="0.5"'}[model]
    with tempfile.TemporaryDirectory() as tmp:
        net, rou = os.path.join(tmp, "chain.net.xml"), os.path.join(tmp, "chain.rou.xml")
        _sumo_net(net, length)
        with open(rou, "w") as f:
            f.write(f"""<routes>
  <vType id="head" length="{LENGTH}" minGap="0" maxSpeed="40" accel="10" decel="10" sigma="0"/>
  <vType id="follower" length="{LENGTH}" minGap="2" maxSpeed="30" accel="2.6" decel="4.5" sigma="0" {params}/>
  <route id="r" edges="e"/>
</routes>
""")
        ts.start(["sumo", "-n", net, "-r", rou, "--step-length", str(SUMO_STEP), "--no-step-log", "true",
                  "--no-warnings", "true", "--collision.action", "none", "--default.speeddev", "0"])
        try:
            front = chain + 10.0
            ids = [f"v{i}" for i in range(n)]
            for i, vid in enumerate(ids):
                ts.vehicle.add(vid, "r", typeID="head" if i == 0 else "follower", depart="0",
                               departPos=f"{front - i * (LENGTH + GAP):.3f}",
                               departSpeed=f"{head_speed(0.0) if i == 0 else V_STAR:.3f}")
            ts.vehicle.setSpeedMode(ids[0], 0)
            ts.simulationStep()
            inserted = ts.vehicle.getIDCount()
            if inserted != n:
                raise RuntimeError(f"SUMO inserted {inserted} of {n} vehicles")
            steps = int(round(DURATION / SUMO_STEP))
            every = int(round(RECORD / SUMO_STEP))
            vs = [[ts.vehicle.getSpeed(vid) for vid in ids]]
            ts_ = [0.0]
            for k in range(steps):
                ts.vehicle.setSpeed(ids[0], float(head_speed((k + 1) * SUMO_STEP)))
                ts.simulationStep()
                if (k + 1) % every == 0:
                    ts_.append((k + 1) * SUMO_STEP)
                    vs.append([ts.vehicle.getSpeed(vid) for vid in ids])
        finally:
            ts.close()
    return np.array(ts_), np.array(vs)


def build_jitcdde(n):
    """The workload as a jitcdde system (head position and speed are states too, so that the head's history is
    the constant-speed one of the other solvers); returns (compiled DDE, compile seconds)."""
    import symengine
    from jitcdde import jitcdde, t as T, y
    s0, v0 = initial_state(n)

    def s(i, d=None):
        return y(2 * i) if d is None else y(2 * i, T - d)

    def v(i, d=None):
        return y(2 * i + 1) if d is None else y(2 * i + 1, T - d)

    f = [v(0), -V_AMP * OMEGA * symengine.sin(OMEGA * T)]
    for i in range(1, n):
        h = s(i - 1, TAU) - LENGTH - s(i, TAU)
        hc = symengine.Max(5, symengine.Min(35, h))
        V = 15 * (1 - symengine.cos(symengine.pi * (hc - 5) / 30))
        f += [v(i), ALPHA * (V - v(i, TAU)) + BETA * (v(i - 1, TAU) - v(i, TAU))]
    t0 = time.perf_counter()
    dde = jitcdde(f, max_delay=TAU, verbose=False)
    dde.past_from_function(lambda tt: np.ravel([[s0[i] + v0[i] * tt, v0[i]] for i in range(n)]),
                           times_of_interest=np.linspace(-TAU, 0.0, 6))
    dde.compile_C(simplify=False, do_cse=False, verbose=False)
    dde.set_integration_parameters(rtol=1e-6, atol=1e-6)
    return dde, time.perf_counter() - t0


def run_jitcdde(dde):
    dde.adjust_diff()
    ts = np.arange(1, int(round(DURATION / RECORD)) + 1) * RECORD
    out = np.array([dde.integrate(tt) for tt in ts])
    return np.r_[0.0, ts], np.vstack([initial_state(out.shape[1] // 2)[1], out[:, 1::2]])


# --- the table --------------------------------------------------------------------------------------------------

def timed(fn, repeat):
    """(best wall [s], output) of ``repeat`` runs; the CPU seconds of the run with the least CPU time are in
    ``timed.cpu`` (every solver runs in this process; on a loaded machine the CPU time is what it costs, the
    wall time includes waiting for a core)."""
    best, best_cpu, out = np.inf, np.inf, None
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        best = min(best, time.perf_counter() - t0)
        best_cpu = min(best_cpu, time.process_time() - c0)
    timed.cpu = best_cpu
    return best, out


def bench_size(n, repeat, jitcdde_max):
    rows = []
    t_np, (tt, v_np) = timed(lambda: run_numpy(n), repeat)
    c_np = timed.cpu
    _, (_, v_fine) = timed(lambda: run_numpy(n, DT_FINE), 1)
    watch = [i for i in sorted({min(40, n - 1), n - 1})]

    def row(name, dt, wall, t, v, accurate=True, note="", cpu=np.nan):
        err = float(np.abs(v - v_fine).max()) if accurate else None
        rows.append({"n": n, "solver": name, "dt": dt, "wall_s": wall, "ratio": wall / t_np,
                     "cpu_s": cpu, "cpu_ratio": cpu / c_np,
                     "step_us": wall / (DURATION / dt) * 1e6 if dt else None, "max_err_mps": err,
                     "amplification": {str(i): amplification(t, v, i) for i in watch}, "note": note})

    row("numpy Heun (baseline)", DT, t_np, tt, v_np, cpu=c_np)
    net = ccc_network(n)
    t_c, (tc, v_c) = timed(lambda: run_ccc(n, net=net), repeat)
    row("ccc ChainSimulator", DT, t_c, tc, v_c, cpu=timed.cpu, note=f"largest speed difference to numpy {np.abs(v_c - v_np).max():.1e} m/s")
    _, (tfz, v_fz) = timed(lambda: run_numpy(n, frozen_history=True), 1)
    row("numpy, frozen-state history", DT, np.nan, tfz, v_fz,
        note="history = the initial state held still (positions too); not timed")
    try:
        import libsumo  # noqa: F401
    except ImportError as exc:
        print(f"SUMO: skipped, libsumo does not import ({exc}); pip install -r requirements-bench.lock")
    else:
        for model in ("IDM", "EIDM"):
            t_s, (tsu, v_s) = timed(lambda: run_sumo(n, model), repeat)
            row(f"SUMO libsumo {model}" + (" (treaction 0.5 s)" if model == "EIDM" else ""), SUMO_STEP, t_s,
                tsu, v_s, accurate=False, note="another model: no accuracy figure", cpu=timed.cpu)
    try:
        import jitcdde  # noqa: F401
    except ImportError as exc:
        print(f"jitcdde: skipped, does not import ({exc}); pip install -r requirements-bench.lock")
    else:
        if n > jitcdde_max:
            print(f"jitcdde: skipped at n = {n} (> --jitcdde-max {jitcdde_max}: the generated C grows with n)")
        else:
            try:
                dde, compile_s = build_jitcdde(n)
            except Exception as exc:          # no working C compiler: say so and go on
                print(f"jitcdde: skipped at n = {n}, compile failed ({type(exc).__name__}: {exc})")
            else:
                t_j, (tj, v_j) = timed(lambda: run_jitcdde(dde), 1)
                row("jitcdde (rtol 1e-6)", None, t_j, tj, v_j, note=f"+ {compile_s:.1f} s compile, not counted",
                    cpu=timed.cpu)
    return rows


def print_table(rows):
    watch = sorted({k for r in rows for k in r["amplification"]}, key=int)
    head = ("| n | solver | step [s] | wall [s] | x numpy | CPU [s] | x numpy (CPU) | step [us] | "
            "max speed error vs fine [m/s] | "
            + " | ".join(f"amp. veh {k}" for k in watch) + " | note |")
    print(head)
    print("|" + "---|" * (head.count("|") - 1))
    for r in rows:
        amp = " | ".join(f"{r['amplification'][k]:.6f}" if k in r["amplification"] else "" for k in watch)
        err = f"{r['max_err_mps']:.1e}" if r["max_err_mps"] is not None else "n/a"
        wall = f"{r['wall_s']:.2f}" if np.isfinite(r["wall_s"]) else "-"
        ratio = f"{r['ratio']:.2f}" if np.isfinite(r["ratio"]) else "-"
        step = f"{r['step_us']:.0f}" if r["step_us"] and np.isfinite(r["step_us"]) else "-"
        cpu = f"{r['cpu_s']:.2f}" if np.isfinite(r["cpu_s"]) else "-"
        cpu_ratio = f"{r['cpu_ratio']:.2f}" if np.isfinite(r["cpu_ratio"]) else "-"
        print(f"| {r['n']} | {r['solver']} | {r['dt'] if r['dt'] else 'adaptive'} | {wall} | {ratio} | {cpu} | "
              f"{cpu_ratio} | {step} | "
              f"{err} | {amp} | {r['note']} |")


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", type=int, nargs="+", default=[41, 401, 4001])
    ap.add_argument("--repeat", type=int, default=1, help="timed runs per solver (best is kept)")
    ap.add_argument("--jitcdde-max", type=int, default=401)
    ap.add_argument("--json", help="also write the rows here")
    a = ap.parse_args()
    rows = []
    for n in a.sizes:
        rows += bench_size(n, a.repeat, a.jitcdde_max)
        print(f"n = {n} done", flush=True)
    print_table(rows)
    if a.json:
        with open(a.json, "w") as f:
            json.dump(rows, f, indent=1, default=float)


if __name__ == "__main__":
    main()
