"""Benchmarks of the planning-level analysis toolkit against same-run baselines. Prints numbers; run from the
repo root:

    PYTHONPATH=ccc_ros python benchmarks/bench_analysis.py

Baselines (kept here only, as references):
- HTTF: a plain per-vehicle loop of (2.21) that computes each vehicle's link transfer functions (2.23) itself;
- diagrams: the plant test (2.31) and the string field (2.33) at every node, the plant test refined on 8x and
  64x finer uniform axes with the spectral method as the last resort.
Times are the best of a few wall-clock runs; the load average is printed because the machine is shared.
"""
from __future__ import annotations

import os
import time

import numpy as np

from ccc_ros.analysis.diagram import _axis_values, compute_diagram
from ccc_ros.analysis.linear_network import LinearNetwork, motif_network
from ccc_ros.analysis.roots import STABILITY_TOL, axis_grid, plant_stability, rhp_root_count, spectral_roots
from ccc_ros.analysis.string_stability import W_MIN, gain_bound_frequency, string_field
from ccc_ros.analysis.transfer import httf_permanent, httf_tail


def best_of(fn, repeat=3):
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return min(times), out


def chain(n, rng=None):
    links = []
    for i in range(1, n + 1):
        for k, j in enumerate(range(i - 1, max(-1, i - 4), -1)):
            a, b = (0.4, 0.5) if rng is None else rng.uniform(0.2, 0.6, 2)
            links.append((i, j, a / (k + 1), b / (k + 1), 0.3 + 0.1 * k))
    return LinearNetwork.from_links(links, np.pi / 2, n + 1)


def plain_loop_httf(lin: LinearNetwork, s: np.ndarray) -> np.ndarray:
    """Baseline: G_i,0 = sum_j T_i,j G_j,0 (2.21) vehicle by vehicle, T_i,j (2.23) computed per vehicle."""
    G = {0: np.ones_like(s)}
    starts = np.searchsorted(lin.follower, np.arange(lin.n_vehicles + 1))
    for v in range(1, lin.n_vehicles):
        r = np.arange(starts[v], starts[v + 1])
        E = np.exp(-lin.delay[r, None] * s)
        d = s ** 2 + ((lin.kappa[r, 0, None] * s + lin.phi[r, 0, None]) * E).sum(axis=0)
        num = (lin.beta[r, 0, None] * s + lin.phi[r, 0, None]) * E
        G[v] = sum(num[k] * G[j] for k, j in enumerate(lin.source[r].tolist())) / d
    return G[lin.tail]


def _uniform_refined_stable(lg, i, w_axis):
    count, reliable = rhp_root_count(_axis_values(lg, i, w_axis))
    stable = (count == 0) & reliable
    bad = np.flatnonzero(~reliable)
    for factor in (8, 64):
        if bad.size:
            c, r = rhp_root_count(_axis_values(lg, i, np.linspace(w_axis[0], w_axis[-1], factor * len(w_axis)), bad))
            stable[bad] = (c == 0) & r
            bad = bad[~r]
    lr = lg.links_of(i)
    for p in bad:
        stable[p] = spectral_roots(lg.kappa[lr, p], lg.phi[lr, p], lg.delay[lr], N=24, count=2)[0].real < -STABILITY_TOL
    return stable


def every_node_masks(lin, rows, beta_lim, alpha_lim, n=200, chunk=500):
    """Baseline: plant and string masks with every node tested (no regions)."""
    base = lin.take([0])
    B, A = np.meshgrid(np.linspace(*beta_lim, n), np.linspace(*alpha_lim, n))
    Af, Bf = A.ravel(), B.ravel()
    bound = base.with_gains(rows, max(map(abs, alpha_lim)), max(map(abs, beta_lim)))
    w_axis = axis_grid(bound, 300)
    omega = np.geomspace(W_MIN * 10, gain_bound_frequency(bound), 300)
    varied = sorted(set(base.follower[rows].tolist()))
    fixed = all(rs[0].real < -STABILITY_TOL for i, rs in plant_stability(base).roots.items() if i not in varied)
    plant = np.full(Af.size, fixed)
    field = np.zeros(Af.size)
    for a in range(0, Af.size, chunk):
        lg = base.with_gains(rows, Af[a:a + chunk], Bf[a:a + chunk])
        for i in varied:
            plant[a:a + chunk] &= _uniform_refined_stable(lg, i, w_axis)
        field[a:a + chunk] = string_field(lg, omega)[0]
    return plant.reshape(n, n), (plant & (field < 0)).reshape(n, n)


def main() -> None:
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    s = 1j * np.geomspace(1e-3, 10, 1000)
    for name, lin, goal in (("identical", chain(10_000), 0.2),
                            ("all-different", chain(10_000, np.random.default_rng(0)), 1.0)):
        t, G = best_of(lambda: httf_tail(lin, s)[0])
        t_ref, G_ref = best_of(lambda: plain_loop_httf(lin, s), repeat=2)
        ok = np.abs(G_ref) > 1e-250
        rel = np.max(np.abs(G - G_ref)[ok] / np.abs(G_ref)[ok])
        print(f"HTTF, 10,000 {name} vehicles x 3 links, 1000 frequencies: {t:.3f} s (goal < {goal:g} s); "
              f"plain per-vehicle loop {t_ref:.3f} s; ratio {t / t_ref:.2f}; max rel. difference {rel:.1e}")
    small = chain(7, np.random.default_rng(1))  # 8 vehicles
    t_rec, g1 = best_of(lambda: httf_tail(small, s))
    t_perm, g2 = best_of(lambda: httf_permanent(small, s))
    print(f"n = 8 vehicles, 1000 frequencies: recursion {t_rec * 1e3:.2f} ms, permanent (Ryser) "
          f"{t_perm * 1e3:.2f} ms, max rel. difference {np.max(np.abs(g1[0] - g2) / np.abs(g2)):.1e}")
    cases = (("M1", motif_network(1, 0.6, 0.7, 0.2), [0], (-1, 4), (-0.5, 6)),
             ("M2", motif_network(2, 0.6, 0.7, 0.5, 0.0, 0.0, 0.2), [2], (-1, 3), (-1.5, 4.5)))
    for name, lin, rows, bl, al in cases:
        t, d = best_of(lambda: compute_diagram(lin, rows, bl, al, (200, 200)))
        t_ref, (plant, string) = best_of(lambda: every_node_masks(lin, rows, bl, al), repeat=1)
        print(f"{name} diagram 200 x 200 with boundaries: {t:.3f} s (goal < 0.5 s); every node tested (masks "
              f"only) {t_ref:.3f} s; ratio {t / t_ref:.2f}; {d.plant_stable.sum()} plant-stable, "
              f"{d.string_stable.sum()} string-stable points, {(d.plant_stable != plant).sum()} / "
              f"{(d.string_stable != string).sum()} differ from every node tested; "
              f"{d.fallback_points} spectral fall-backs; {len(d.curves)} curves")


if __name__ == "__main__":
    main()
