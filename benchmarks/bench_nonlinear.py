"""Benchmarks of the chapter-3 tools (prints numbers).

    PYTHONPATH=ccc_ros python benchmarks/bench_nonlinear.py [--repeat 3]

1. Theorem 8 LMI (3.13)-(3.14) solve time for the §3.4 network (one solve per distinct follower; D_h = [15, 25]
   on a 5 x 5 grid of V' values per nonlinear link), CLARABEL and SCS.
2. The Taylor amplification (A.4) of the 41-vehicle chain at 240 frequencies.
3. The 41-vehicle x 200 s simulation of (2.17) with ``ChainSimulator`` (vectorised ring-buffer history, Heun,
   dt = 0.01 s), head v* + 6 cos(0.18 t), gains B = (0.25, 0.25).
4. The same run with ``jitcdde`` (adaptive Bogacki-Shampine with Hermite-interpolated history, compiled C), if
   it imports: the model is the same law without the range-policy clipping and the v >= 0 clamp (not reached
   in this run); the compile time is printed separately and the tail speeds of both runs are compared.
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from ccc_ros.network import parse_network
from ccc_ros.analysis.nonlinear_diagram import section34_network_dict

V_STAR, V_AMP, OMEGA = 22.5, 6.0, 0.18


def best(fn, repeat):
    times, out = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def bench_lmi(net, repeat):
    try:
        import cvxpy  # noqa: F401
        from ccc_ros.analysis.nonlinear_lmi import network_lmi
    except ImportError as exc:  # cvxpy missing (e.g. the scratch venv that has jitcdde)
        print(f"LMI: skipped ({exc})")
        return
    for solver in ("CLARABEL", "SCS"):
        t, res = best(lambda: network_lmi(net, (15.0, 25.0), solver=solver), repeat)
        solves = {id(r): r for r in res["vehicles"].values()}
        per = ", ".join(f"vehicle {r.vehicle} (m={len(r.sigma) - 1}): {r.solve_time * 1e3:.0f} ms"
                        for r in solves.values())
        print(f"LMI Theorem 8, {solver}: whole 41-vehicle network {t:.3f} s "
              f"({len(solves)} distinct solves: {per}); plant_stable={res['plant_stable']}")


def bench_taylor(net, repeat):
    from ccc_ros.analysis.amplification import default_omegas, taylor_amplification
    w = default_omegas(0.01, 3.0, 240)
    t, _ = best(lambda: taylor_amplification(net, w, V_AMP), repeat)
    print(f"Taylor A.4 amplification, 41 vehicles x {len(w)} frequencies: {t * 1e3:.1f} ms")


def bench_chain(net, repeat, dt=0.01):
    from ccc_ros.models.chain import ChainSimulator

    def run():
        head = lambda t: V_STAR + V_AMP * np.cos(OMEGA * t)  # noqa: E731
        s0, v0 = ChainSimulator.initial_state(net, head(0.0))
        sim = ChainSimulator(net, head, dt=dt, s0=s0, v0=v0)
        return sim.run(200.0, record_every=int(round(0.1 / dt)))

    t, r = best(run, repeat)
    steps = int(round(200.0 / dt))
    print(f"ChainSimulator 41 vehicles x 200 s, dt={dt}: {t:.2f} s wall ({t / steps * 1e6:.0f} us/step, "
          f"{200.0 / t:.0f}x real time)")
    return r


def bench_jitcdde(net, reference):
    try:
        import symengine
        from jitcdde import jitcdde, t as T, y
    except ImportError as exc:
        print(f"jitcdde: not importable here ({exc}); `pip download jitcdde` succeeds and it pip-installs "
              "(with symengine, jitcxde_common) into a scratch venv -- run this script with that venv's python")
        return
    rp = net.range_policy
    c = np.pi / (rp.h_go - rp.h_st)
    n = len(net.vehicles)
    lengths = [v.length for v in net.vehicles]

    def s(i, d=0.0):
        return T * V_STAR + V_AMP / OMEGA * symengine.sin(OMEGA * (T - d)) - V_STAR * d if i == 0 \
            else (y(2 * (i - 1)) if d == 0 else y(2 * (i - 1), T - d))

    def v(i, d=0.0):
        return V_STAR + V_AMP * symengine.cos(OMEGA * (T - d)) if i == 0 \
            else (y(2 * (i - 1) + 1) if d == 0 else y(2 * (i - 1) + 1, T - d))

    f = []
    for veh in net.vehicles[1:]:
        i = veh.index
        acc = 0
        for lk in veh.links:
            j, d = lk.source, lk.delay
            h = (s(j, d) - s(i, d) - sum(lengths[j:i])) / (i - j)
            V = rp.v_max / 2 * (1 - symengine.cos(c * (h - rp.h_st)))
            acc += lk.alpha * (V - v(i, d)) + lk.beta * (v(j, d) - v(i, d))
        f += [v(i), acc]
    from ccc_ros.models.chain import ChainSimulator
    s0, v0 = ChainSimulator.initial_state(net, V_STAR + V_AMP)
    t0 = time.perf_counter()
    dde = jitcdde(f, max_delay=0.5, verbose=False)
    # constant-speed history through the initial state, as ChainSimulator uses
    dde.past_from_function(lambda tt: np.ravel([[s0[i] + v0[i] * tt, v0[i]] for i in range(1, n)]),
                           times_of_interest=np.linspace(-0.5, 0.0, 6))
    dde.compile_C(simplify=False, do_cse=False, verbose=False)
    dde.set_integration_parameters(rtol=1e-6, atol=1e-6)
    t1 = time.perf_counter()
    dde.adjust_diff()
    ts = np.arange(0.1, 200.0 + 1e-9, 0.1)
    out = np.array([dde.integrate(tt) for tt in ts])
    t2 = time.perf_counter()
    k = np.searchsorted(reference["t"], ts[-1] - 1e-9)
    dv = abs(out[-1, -1] - reference["v"][k, -1])
    print(f"jitcdde 41 vehicles x 200 s: setup+compile {t1 - t0:.1f} s, integration {t2 - t1:.2f} s wall "
          f"(rtol=atol=1e-6); |v_40(200) jitcdde - ChainSimulator| = {dv:.2e} m/s")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-jitcdde", action="store_true")
    a = ap.parse_args()
    net = parse_network(section34_network_dict(0.25, 0.25, n_vehicles=41))
    bench_lmi(net, a.repeat)
    bench_taylor(net, a.repeat)
    ref = bench_chain(net, a.repeat)
    if not a.skip_jitcdde:
        bench_jitcdde(net, ref)


if __name__ == "__main__":
    main()
