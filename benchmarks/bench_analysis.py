"""Benchmarks of the planning-level analysis toolkit (issue 5). Prints numbers; run from the repo root:

    PYTHONPATH=ccc_ros python benchmarks/bench_analysis.py
"""
from __future__ import annotations

import time

import numpy as np

from ccc_ros.analysis.diagram import _axis_values, compute_diagram
from ccc_ros.analysis.roots import _phase_steps_count, axis_grid, rhp_root_count
from ccc_ros.analysis.linear_network import LinearNetwork, motif_network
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


def main() -> None:
    s = 1j * np.geomspace(1e-3, 10, 1000)
    lin = chain(10_000)
    t, G = best_of(lambda: httf_tail(lin, s))
    print(f"HTTF, 10,000 identical vehicles x 3 links, 1000 frequencies: {t:.3f} s (target < 1 s); "
          f"max|G| = {np.abs(G).max():.3g}")
    het = chain(10_000, np.random.default_rng(0))
    t, _ = best_of(lambda: httf_tail(het, s), repeat=1)
    print(f"HTTF, 10,000 vehicles with random gains (no two alike), 1000 frequencies: {t:.3f} s")
    small = chain(7, np.random.default_rng(1))  # 8 vehicles
    t_rec, g1 = best_of(lambda: httf_tail(small, s))
    t_perm, g2 = best_of(lambda: httf_permanent(small, s))
    print(f"n = 8 vehicles, 1000 frequencies: recursion {t_rec * 1e3:.2f} ms, permanent (Ryser) "
          f"{t_perm * 1e3:.2f} ms, max rel. difference {np.max(np.abs(g1[0] - g2) / np.abs(g2)):.1e}")
    m1 = motif_network(1, 0.6, 0.7, 0.2)
    t, d = best_of(lambda: compute_diagram(m1, [0], (-1, 4), (-0.5, 6), (200, 200)), repeat=2)
    print(f"M1 diagram 200 x 200 with boundaries: {t:.3f} s (target < 0.5 s); {len(d.curves)} curves, "
          f"{d.fallback_points} spectral fall-backs, string-stable fraction {d.string_stable.mean():.3f}")
    # same-run baseline of the plant test: the root count summing every sample's phase step
    base = m1.take([0])
    B, A = np.meshgrid(np.linspace(-1, 4, 200), np.linspace(-0.5, 6, 200))
    lg = base.with_gains(np.array([0]), A.ravel(), B.ravel())
    d_axis = _axis_values(lg, int(base.follower[0]), axis_grid(base.with_gains(np.array([0]), 6.0, 4.0), 300))
    t_fast, _ = best_of(lambda: rhp_root_count(d_axis))
    t_steps, _ = best_of(lambda: _phase_steps_count(d_axis, np.pi / 3))
    print(f"M1 plant root count, 40,000 points x 300 axis samples: {t_fast:.3f} s; per-sample phase steps "
          f"(baseline) {t_steps:.3f} s; ratio {t_fast / t_steps:.2f}")
    m2 = motif_network(2, 0.6, 0.7, 0.5, 0.0, 0.0, 0.2)
    t, _ = best_of(lambda: compute_diagram(m2, [2], (-1, 3), (-1.5, 4.5), (200, 200)), repeat=1)
    print(f"M2 diagram 200 x 200 with boundaries: {t:.3f} s")


if __name__ == "__main__":
    main()
