"""The figures and numbers of docs/analysis.md (chapter-2 reproduction, Fig. 2.6-2.13 and the sigma_cr table),
written into a given folder: ``docs/figures/analysis/generate.py`` (into docs/) and ``ccc reproduce`` (into its
``--out``) both call :func:`generate`.
"""
from __future__ import annotations

import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ccc_ros.analysis.critical_delay import anchor_points, critical_delay  # noqa: E402
from ccc_ros.analysis.diagram import compute_diagram, draw_diagram  # noqa: E402
from ccc_ros.analysis.dsubdivision import m1_plant_boundary  # noqa: E402
from ccc_ros.analysis.linear_network import LinearNetwork, design_network, motif_network  # noqa: E402
from ccc_ros.analysis.repetitive import m2_intersection_network  # noqa: E402
from ccc_ros.analysis.robustness import best_gains, vanishing_delay  # noqa: E402
from ccc_ros.analysis.roots import spectral_roots  # noqa: E402
from ccc_ros.analysis.string_stability import gain, string_stability  # noqa: E402
from ccc_ros.models.chain import ChainSimulator  # noqa: E402


def log(msg: str) -> None:
    print(f"[{time.strftime('%H:%M:%S')}] {msg}", file=sys.stderr, flush=True)


VP = np.pi / 2
A1, B1, TAU = 0.6, 0.7, 0.5
H, I, J = (0.0, 0.0), (0.0, 0.8), (3.0, -0.85)  # (alpha2, beta2)


def union(sigma):
    links = [(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (3, 2, A1, B1, TAU), (3, 1, 0.0, 0.8, sigma), (3, 0, 0, 0, sigma)]
    lin = LinearNetwork.from_links(links, VP, 4, ("head", "human", "human", "ccc"))
    return lin, np.flatnonzero((lin.follower == 3) & (lin.source == 0))


def motif(n, sigma):
    lin = motif_network(n, A1, B1, TAU, 0.0, 0.0, sigma)
    return lin, lin.ccc_links(n)


def fig26(pts, numbers, folder: Path):
    xi = 0.2
    lin = motif_network(1, A1, B1, xi)
    d = compute_diagram(lin, [0], (-1, 4), (-0.5, 6), (pts, pts))
    (bm, am), (bp, ap) = anchor_points(VP, xi)
    Om = 7.0
    b0, a0 = m1_plant_boundary(Om, VP, xi)
    marks = {"A": (b0, a0 * 0.9), "B": (b0, a0), "C": (b0, a0 * 1.1), "x-": (bm, am), "x+": (bp, ap)}
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.8), gridspec_kw={"width_ratios": [1.4, 1, 1, 1]})
    draw_diagram(axes[0], d, "M1, xi = 0.2 s (Fig. 2.6a)", closed_form_only=True, marks=marks)
    rows = []
    for ax, key in zip(axes[1:], "ABC"):
        b, a = marks[key]
        r = spectral_roots([a + b], [a * VP], [xi], count=12)
        ax.plot(r.real, r.imag, "kx")
        ax.axvline(0, color="grey", lw=0.8)
        ax.set_xlim(-6, 2)
        ax.set_ylim(-40, 40)
        ax.set_title(f"{key}: (beta, alpha) = ({b:.2f}, {a:.2f}), Re max = {r[0].real:+.3f}", fontsize=8)
        ax.set_xlabel("Re lambda")
        rows.append({"point": key, "beta": b, "alpha": a, "rightmost": [r[0].real, r[0].imag]})
    axes[1].set_ylabel("Im lambda")
    fig.tight_layout()
    fig.savefig(folder / "fig26_m1_xi02.png", dpi=110)
    plt.close(fig)
    numbers["fig26_hopf"] = rows
    numbers["fig26_anchor_points"] = {"minus": [bm, am], "plus": [bp, ap]}
    numbers["fig26_string_stable_fraction"] = float(d.string_stable.mean())


def fig27(pts, numbers, folder: Path):
    fig, axes = plt.subplots(1, 4, figsize=(15, 3.6))
    xis = (0.1, 0.2, 0.3, 0.33)
    areas = {}
    for ax, xi in zip(axes, xis):
        d = compute_diagram(motif_network(1, A1, B1, xi), [0], (-1, 6), (-0.5, 10), (pts, pts))
        (bm, am), (bp, ap) = anchor_points(VP, xi)
        marks = {"": (bm, am), " ": (bp, ap)}
        draw_diagram(ax, d, f"M1, xi = {xi} s (xi_cr = {critical_delay(VP):.3f})", True, marks)
        areas[str(xi)] = float(d.string_stable.mean())
    fig.tight_layout()
    fig.savefig(folder / "fig27_m1_delays.png", dpi=110)
    plt.close(fig)
    numbers["fig27_string_stable_fraction"] = areas


def m2_scenario(alpha2, beta2):
    return design_network({"range_policy": {"v_max": 30, "h_st": 5, "h_go": 35}, "h_star": 20, "vehicles": [
        {"kind": "head"},
        {"kind": "human", "links": [{"from": 0, "alpha": A1, "beta": B1, "delay": TAU}]},
        {"kind": "ccc", "links": [{"from": 1, "alpha": A1, "beta": B1, "delay": TAU},
                                  {"from": 0, "alpha": alpha2, "beta": beta2, "delay": 0.2}]}]})


def fig28(pts, numbers, folder: Path):
    lin = motif_network(2, A1, B1, TAU, 0.0, 0.0, 0.2)
    d = compute_diagram(lin, [2], (-1, 2.5), (-1.5, 4), (pts, pts))
    fig = plt.figure(figsize=(15, 7.5))
    ax = fig.add_subplot(2, 4, 1)
    draw_diagram(ax, d, "M2, sigma = 0.2 s (Fig. 2.8a)", True,
                 {"H": (H[1], H[0]), "I": (I[1], I[0]), "J": (J[1], J[0])})
    w = np.geomspace(0.05, 10, 1500)
    res = {}
    for k, (name, (a2, b2)) in enumerate(zip("HIJ", (H, I, J))):
        lk = motif_network(2, A1, B1, TAU, a2, b2, 0.2)
        r = string_stability(lk)
        res[name] = {"alpha2": a2, "beta2": b2, **{kk: r.as_dict()[kk] for kk in
                     ("plant_stable", "string_stable", "sup_gain", "peak_omega", "amplifying_bands")}}
        ax = fig.add_subplot(2, 4, 2 + k)
        ax.plot(w, gain(lk, w, 1)[0], "g", lw=0.8, label="|G_1,0| (human)")
        ax.plot(w, gain(lk, w, 2)[0], "k", label="|G_2,0|")
        ax.axhline(1, color="grey", ls=":")
        ax.set_xscale("log")
        ax.set_title(f"{name}: (alpha2, beta2) = ({a2}, {b2}); sup = {r.sup_gain:.3f}", fontsize=9)
        ax.set_xlabel("omega [rad/s]")
        ax.legend(fontsize=7)
        # nonlinear simulation (2.43), head v* + sin(w t) (+ sin(w2 t) for J), section 2.3.2
        omegas = (1.45, 3.75) if name == "J" else (1.45,)
        net = m2_scenario(a2, b2)
        sim = ChainSimulator(net, lambda t, om=omegas: 15.0 + sum(np.sin(o * t) for o in om), dt=0.01)
        out = sim.run(60.0)
        ax = fig.add_subplot(2, 4, 6 + k)
        for i, c in zip(range(3), ("grey", "g", "k")):
            ax.plot(out["t"], out["v"][:, i], color=c, lw=0.8, label=f"v{i}")
        ax.set_xlim(30, 60)
        ax.set_title(f"{name}: nonlinear model (2.43)", fontsize=9)
        ax.set_xlabel("t [s]")
        ax.set_ylabel("v [m/s]")
        ax.legend(fontsize=7)
        keep = out["t"] > 30
        tt = out["t"][keep]
        X = np.column_stack([np.ones(keep.sum())] + [f(o * tt) for o in omegas for f in (np.sin, np.cos)])
        amps = {}
        for i in (1, 2):
            c, *_ = np.linalg.lstsq(X, out["v"][keep, i], rcond=None)
            amps[f"v{i}"] = {f"{o}": [float(np.hypot(c[1 + 2 * m], c[2 + 2 * m])), float(gain(lk, [o], i)[0, 0])]
                             for m, o in enumerate(omegas)}
        res[name]["simulated_vs_linear_amplitude"] = amps
    fig.tight_layout()
    fig.savefig(folder / "fig28_m2.png", dpi=110)
    plt.close(fig)
    numbers["fig28"] = res


def fig29(pts, numbers, folder: Path):
    sigmas = (0.1, 0.2, 0.3, 0.4)
    fig, axes = plt.subplots(2, 4, figsize=(15, 7))
    areas = {}
    for row, n in enumerate((2, 3)):
        for ax, sigma in zip(axes[row], sigmas):
            lin, rows = motif(n, sigma)
            d = compute_diagram(lin, rows, (-1, 3), (-1.5, 5), (pts, pts))
            draw_diagram(ax, d, f"M{n}, sigma = {sigma} s", True)
            areas[f"M{n} sigma={sigma}"] = float(d.string_stable.mean())
    fig.tight_layout()
    fig.savefig(folder / "fig29_m2_m3_sigma.png", dpi=110)
    plt.close(fig)
    numbers["fig29_string_stable_fraction"] = areas


def cascade(sigma):
    links = [(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (3, 2, A1, B1, TAU), (3, 1, 0, 0, sigma)]
    lin = LinearNetwork.from_links(links, VP, 4, ("head", "human", "human", "ccc"))
    return lin, np.flatnonzero((lin.follower == 3) & (lin.source == 1))


def embedment(sigma):
    links = [(1, 0, A1, B1, TAU), (2, 1, A1, B1, TAU), (2, 0, 0.0, 0.8, sigma), (3, 2, A1, B1, TAU), (3, 0, 0, 0, sigma)]
    lin = LinearNetwork.from_links(links, VP, 4, ("head", "human", "ccc", "ccc"))
    return lin, np.flatnonzero((lin.follower == 3) & (lin.source == 0))


def intersection(sigma):
    lin = m2_intersection_network(3, A1, B1, TAU, 0.0, 0.0, sigma)
    return lin, lin.ccc_links(2)


def fig211(pts, numbers, folder: Path):
    sigmas = (0.1, 0.2, 0.3, 0.4)
    rows_ = (("M1 + M2", cascade, 2), ("M2 U M3", union, 3), ("M2 in M3", embedment, 3),
             ("M2 n M2", intersection, 2), ("M3", lambda s: motif(3, s), 3))
    fig, axes = plt.subplots(len(rows_), 4, figsize=(15, 3.4 * len(rows_)))
    areas = {}
    for row, (name, build, ref_n) in enumerate(rows_):
        for ax, sigma in zip(axes[row], sigmas):
            lin, rows = build(sigma)
            d = compute_diagram(lin, rows, (-1, 3), (-1.5, 5), (pts, pts), trace=name != "M3")
            draw_diagram(ax, d, f"{name}, sigma = {sigma} s", True)
            ref, rrows = motif(ref_n, sigma)
            dr = compute_diagram(ref, rrows, (-1, 3), (-1.5, 5), (pts // 2, pts // 2), trace=False)
            if dr.string_stable.any() and name != "M3":
                ax.contour(dr.beta, dr.alpha, dr.string_stable.astype(float), levels=[0.5],
                           colors="k" if ref_n == 2 else "m", linestyles="-.", linewidths=1.0)
            areas[f"{name} sigma={sigma}"] = float(d.string_stable.mean())
    fig.tight_layout()
    fig.savefig(folder / "fig211_combinations.png", dpi=100)
    plt.close(fig)
    numbers["fig211_string_stable_fraction"] = areas


def fig213(pts, numbers, folder: Path):
    sizes = (3, 10, 20)
    fig, axes = plt.subplots(1, 3, figsize=(13, 3.9))
    mism = {}
    for ax, n in zip(axes, sizes):
        lin = m2_intersection_network(n, A1, B1, TAU, 0.0, 0.0, 0.2)
        d = compute_diagram(lin, lin.ccc_links(2), (-1, 3), (-1.5, 4.5), (pts, pts), theorem6=True, trace=False)
        draw_diagram(ax, d, f"M2 intersections, n = {n} (cyan: Theorem 6)", True)
        mism[str(n)] = {"string_stable": int(d.string_stable.sum()), "theorem6": int(d.theorem6_stable.sum()),
                        "mismatch": int((d.string_stable != d.theorem6_stable).sum()), "grid": pts * pts}
    fig.tight_layout()
    fig.savefig(folder / "fig213_intersections.png", dpi=110)
    plt.close(fig)
    numbers["fig213_convergence"] = mism


def sigma_cr(numbers):
    box_b, pos, free = (-1.0, 4.0), (0.0, 8.0), (-3.0, 8.0)
    cases = [("M2, alpha2 >= 0", lambda s: motif(2, s), pos, 0.3, 0.5),
             ("M2, alpha2 free", lambda s: motif(2, s), free, 0.4, 0.8),
             ("M3, alpha3 >= 0", lambda s: motif(3, s), pos, 0.25, 0.4),
             ("M3, alpha3 free", lambda s: motif(3, s), free, 0.25, 0.4),
             ("M2 U M3, alpha3 >= 0", union, pos, 0.3, 0.6),
             ("M2 U M3, alpha3 free", union, free, 0.3, 0.7),
             ("M1 + M2, alpha free", cascade, free, 0.2, 0.4),
             ("M2 in M3, alpha3 free", embedment, free, 0.3, 1.0),
             ("M2 n M2, alpha2 free", intersection, free, 0.2, 0.8)]
    out = {}
    for name, build, alim, lo, hi in cases:
        try:
            s = vanishing_delay(build, lo, hi, box_b, alim, tol=2e-3, points=41)
            lin, rows = build(s - 0.005)
            bg = best_gains(lin, rows, box_b, alim, points=41)
            out[name] = {"sigma_vanish": round(s, 4), "last_gains": [bg.beta, bg.alpha], "box_beta": box_b,
                         "box_alpha": alim}
        except ValueError as exc:
            out[name] = {"error": str(exc)}
        log(f"sigma_cr {name}: {out[name]}")
    xi = vanishing_delay(lambda x: (motif_network(1, A1, B1, x), np.array([0])), 0.25, 0.4, (1.2, 2.0), (0.0, 0.8),
                         tol=1e-3, points=61)
    out["M1 xi_cr numerical"] = {"xi_vanish": round(xi, 4), "closed_form_2.64": 1 / np.pi}
    numbers["sigma_cr"] = out


FIGURES = (fig26, fig27, fig28, fig29, fig211, fig213)


def generate(out: Path, pts: int, numbers: dict, only=None, sigma: bool = True, on_step=None) -> dict:
    """Run the figure steps (``only``: their names) with ``pts`` grid points per axis (fig213: half), then the
    sigma_cr bisections when ``sigma``; PNGs into ``out``; returns ``numbers`` filled. ``on_step(name)`` after
    each step."""
    out.mkdir(parents=True, exist_ok=True)
    for fn in FIGURES:
        if only and fn.__name__ not in only:
            continue
        t = time.perf_counter()
        fn(pts if fn is not fig213 else pts // 2, numbers, out)
        log(f"{fn.__name__}: {time.perf_counter() - t:.1f} s")
        if on_step is not None:
            on_step(fn.__name__)
    if sigma and (not only or "sigma_cr" in only):
        sigma_cr(numbers)
    return numbers
