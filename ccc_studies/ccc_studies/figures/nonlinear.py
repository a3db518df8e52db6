"""The §3.4 study of the dissertation (41 vehicles, Fig. 3.2-3.5) with the chapter-3 tools, written into a given
folder: ``docs/figures/nonlinear/reproduce.py`` (into docs/) and ``ccc reproduce --chapters 3`` (into its
``--out``) run these stages. Each ``stage_<name>(res, quick, folder)`` fills ``res`` (every number quoted in
docs/nonlinear.md) and writes its PNGs into ``folder``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import matplotlib
import numpy as np

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from ccc_ros.analysis.amplification import (head_cosine, linear_gains, simulated_amplification,  # noqa: E402
                                      taylor_amplification, taylor_steady_state)
from ccc_ros.analysis.feasible_region import feasible_region  # noqa: E402
from ccc_ros.analysis.nonlinear_diagram import (nonlinear_diagram, plot_diagram, plot_feasible,  # noqa: E402
                                          section34_network_dict, write_outputs)
from ccc_ros.analysis.nonlinear_lmi import network_lmi  # noqa: E402
from ccc_ros.models.chain import ChainSimulator  # noqa: E402
from ccc_ros.network import parse_network  # noqa: E402

D_H, D_V, H_STAR, V_STAR = (15.0, 25.0), (0.0, 30.0), 25.0, 22.5
V_AMP, OMEGA = 6.0, 0.18
# (beta3, alpha3); None = the benchmark without communication
POINTS = {"benchmark": None, "A": (-0.4, 1.8), "B": (0.25, 0.25), "B_ref": (1.0, 1.0)}


def network(key, **kw):
    p = POINTS[key]
    return parse_network(section34_network_dict(*(p if p else (None, None)), **kw))


def stage_diagram(res, quick, folder: Path, progress: bool = True):
    net = network("B")
    nb, na, lb, la = (13, 17, 9, 11) if quick else (31, 41, 25, 33)
    t0 = time.perf_counter()
    d = nonlinear_diagram(net, 3, np.linspace(-1, 2, nb), np.linspace(-1, 3, na), d_h=D_H, h_star=H_STAR,
                          v_amp=V_AMP, lmi_betas=np.linspace(-1, 2, lb), lmi_alphas=np.linspace(-1, 3, la),
                          progress=progress)
    pts = {k: v for k, v in POINTS.items() if v}
    write_outputs(d, folder, pts, {"network": "section34_network_dict (41 vehicles)", "vary": 3})
    plot_diagram(d, folder / "fig3_2b_zoom.png", pts, title="zoom (cf. Fig. 3.2b)", zoom=(-1.0, 1.2, -0.6, 2.0))
    res["diagram"] = {"grid": [nb, na], "lmi_grid": [lb, la], "timings_s": d.timings,
                      "wall_s": time.perf_counter() - t0, "points": {k: d.point(*v) for k, v in pts.items()},
                      "area_fraction": {k: float(np.mean(getattr(d, k))) for k in
                                        ("linear_plant", "lmi_plant", "linear_string", "linf_string",
                                         "eventual_string")}}
    # a point inside the Thm 8 region and the linear string region but outside Thm 10 (the paper's "A" role)
    cand = d.lmi_plant & d.linear_string & ~d.linf_string
    if cand.any():
        ka, kb = np.unravel_index(int(np.argmax(np.where(cand, d.taylor_sup, -1))), cand.shape)
        res["diagram"]["A_inside_lmi"] = d.point(d.betas[kb], d.alphas[ka])


def stage_replot(res, quick, folder: Path):
    """Re-plot the stored nonlinear_diagram.json and evaluate the marked points exactly (no grid snapping)."""
    from ccc_ros.analysis.nonlinear_diagram import NonlinearDiagram, point_verdicts
    data = json.loads((folder / "nonlinear_diagram.json").read_text())
    d = NonlinearDiagram.from_dict(data)
    pts = {k: v for k, v in POINTS.items() if v}
    pdata = {k: point_verdicts(network("B"), 3, b, a, d_h=D_H, h_star=H_STAR, v_amp=V_AMP)
             for k, (b, a) in pts.items()}
    write_outputs(d, folder, pts, {k: data[k] for k in ("network", "vary") if k in data}, pdata)
    plot_diagram(d, folder / "fig3_2b_zoom.png", pts, title="zoom (cf. Fig. 3.2b)", zoom=(-1.0, 1.2, -0.6, 2.0))
    res.setdefault("diagram", {})["points"] = pdata
    res["diagram"]["area_fraction"] = {k: float(np.mean(getattr(d, k))) for k in
                                       ("linear_plant", "lmi_plant", "linear_string", "linf_string",
                                        "eventual_string")}


def stage_feasible(res, quick, folder: Path, progress: bool = True):
    regions, out = {}, {}
    for key in ("A", "B"):
        net = network(key)
        t0 = time.perf_counter()
        r = feasible_region(net, D_H, D_V, n_h=6 if quick else 11, n_v=7 if quick else 13, h_star=H_STAR,
                            vehicle=4, duration=60.0, progress=progress)
        regions[f"case {key} {POINTS[key]}"] = r
        out[key] = {"fraction_feasible": float(r.feasible.mean()), "wall_s": time.perf_counter() - t0,
                    "initial_21_25_feasible": bool(r.feasible[np.abs(r.v - 25).argmin(), np.abs(r.h - 21).argmin()])}
    plot_feasible(regions, folder / "fig3_2cd_feasible.png")
    res["feasible"] = out


def _simulate(net, head, duration, dt=0.02):
    """Integrate through collisions (stop_on_collision=False) so that the benchmark's ratios can be compared
    with the paper's point-mass model; the first collision is recorded and reported."""
    s0, v0 = ChainSimulator.initial_state(net, float(head(0.0)))
    sim = ChainSimulator(net, head, dt=dt, s0=s0, v0=v0, stop_on_collision=False)
    t0 = time.perf_counter()
    run = sim.run(duration, record_every=5)
    run["wall"] = time.perf_counter() - t0
    run["collision"] = sim.collision
    run["gaps"] = run["s"][:, :-1] - 4.5 - run["s"][:, 1:]
    return run


def stage_sims(res, quick, folder: Path):
    keys = list(POINTS)
    out3, out4 = {}, {}
    runs3, runs4 = {}, {}
    for key in keys:
        net = network(key, initial_gap=21.0, initial_speed=25.0)
        r = _simulate(net, lambda t: V_STAR, 200.0)
        runs3[key] = r
        g = r["gaps"]
        out3[key] = {"collision": None if r["collision"] is None else vars(r["collision"]),
                     "min_gap": float(np.nanmin(g)), "h40_final": float(g[-1, -1]),
                     "v40_final": float(r["v"][-1, -1]),
                     "h40_range": [float(g[:, -1].min()), float(g[:, -1].max())],
                     "v40_range": [float(r["v"][:, -1].min()), float(r["v"][:, -1].max())],
                     "gap_range_all_vehicles": [float(g.min()), float(g.max())],
                     "h40_overshoot_above_h_star": float(g[:, -1].max() - H_STAR),
                     "h40_time_outside_Dh_s": float(((g[:, -1] < D_H[0] - 1e-3) | (g[:, -1] > D_H[1] + 1e-3)).sum()
                                                    * (r["t"][1] - r["t"][0])),
                     "wall_s": r["wall"]}
        T = 2 * np.pi / OMEGA
        dur = 200.0 if quick else 400.0
        r = _simulate(net, head_cosine(V_STAR, V_AMP, OMEGA), dur)
        runs4[key] = r
        keep = r["t"] >= dur - 2 * T
        keep200 = (r["t"] >= 200 - 2 * T) & (r["t"] <= 200)
        ratio = np.abs(r["v"][keep] - V_STAR).max(axis=0) / V_AMP
        ratio200 = np.abs(r["v"][keep200] - V_STAR).max(axis=0) / V_AMP
        lin = linear_gains(network(key), [OMEGA], H_STAR)[:, 0]
        tay = taylor_amplification(network(key), [OMEGA], V_AMP, H_STAR, vehicles=range(41))[:, 0]
        out4[key] = {"collision": None if r["collision"] is None else vars(r["collision"]),
                     "ratio40_sim": float(ratio[-1]), "ratio40_sim_window_to_200s": float(ratio200[-1]),
                     "ratio40_linear": float(lin[-1]), "ratio40_taylor": float(tay[-1]),
                     "ratio_max_sim": float(ratio[1:].max()), "v40_min": float(r["v"][keep, -1].min()), "t_end": float(r["t"][-1]),
                     "v40_max": float(r["v"][keep, -1].max()), "ratios_sim": ratio.tolist(),
                     "ratios_linear": lin.tolist(), "ratios_taylor": tay.tolist(), "duration": dur}
    res["fig3_3"], res["fig3_4"] = out3, out4
    # Fig. 3.3
    fig, ax = plt.subplots(2, len(keys), figsize=(3.6 * len(keys), 5.2), sharex=True)
    for c, key in enumerate(keys):
        r = runs3[key]
        ax[0, c].plot(r["t"], r["gaps"][:, -1], "b")
        ax[0, c].axhline(H_STAR, color="k", ls="-.")
        ax[0, c].axhspan(*D_H, color="0.9")
        ax[0, c].set_title(f"{key} {POINTS[key] or '(no V2V)'}", fontsize=9)
        ax[0, c].set_ylabel("h_40,39 [m]")
        ax[1, c].plot(r["t"], r["v"][:, -1], "b")
        ax[1, c].axhline(V_STAR, color="k", ls="-.")
        ax[1, c].set_ylabel("v_40 [m/s]")
        ax[1, c].set_xlabel("t [s]")
        if r["collision"] is not None:
            ax[0, c].set_title(f"{key}: COLLISION t={r['collision'].time:.1f}s veh {r['collision'].follower}",
                               fontsize=8, color="r")
    fig.tight_layout()
    fig.savefig(folder / "fig3_3_constant_head.png", dpi=120)
    plt.close(fig)
    # Fig. 3.4
    fig, ax = plt.subplots(2, len(keys), figsize=(3.6 * len(keys), 5.2))
    for c, key in enumerate(keys):
        o, r = out4[key], runs4[key]
        ax[0, c].plot(range(41), o["ratios_sim"], "r.", label="simulation")
        ax[0, c].plot(range(41), o["ratios_linear"], "g-", lw=0.8, label="linear |G_i,0|")
        ax[0, c].plot(range(41), o["ratios_taylor"], "k--", lw=0.8, label="Taylor A.4")
        ax[0, c].axhline(1.0, color="0.5", lw=0.5)
        top = 1.15 * max(max(o["ratios_sim"]), max(o["ratios_linear"]))
        if max(o["ratios_taylor"]) > top:  # the M = 3 expansion diverges once the range policy saturates
            ax[0, c].set_ylim(0.0, top)
            ax[0, c].text(0.3, 0.05, f"Taylor off scale (max {max(o['ratios_taylor']):.0f})",
                          transform=ax[0, c].transAxes, fontsize=7)
        ax[0, c].set_title(f"{key} {POINTS[key] or '(no V2V)'}", fontsize=9)
        ax[0, c].set_xlabel("vehicle index i")
        ax[0, c].set_ylabel("||v~_i||∞ / ||v~_0||∞")
        if c == 0:
            ax[0, c].legend(fontsize=6)
        m = r["t"] <= 200
        ax[1, c].plot(r["t"][m], r["v"][m, 0], "k", lw=0.8, label="v_0")
        ax[1, c].plot(r["t"][m], r["v"][m, -1], "b", label="v_40")
        ax[1, c].set_xlabel("t [s]")
        ax[1, c].set_ylabel("v [m/s]")
    fig.tight_layout()
    fig.savefig(folder / "fig3_4_sinusoid.png", dpi=120)
    plt.close(fig)


def stage_freq(res, quick, folder: Path):
    net = network("A")
    w = np.linspace(0.02, 1.0, 200)
    lin = linear_gains(net, w, H_STAR)[-1]
    tay = taylor_amplification(net, w, V_AMP, H_STAR)[0]
    ws = np.array([0.05, 0.1, 0.14, 0.18, 0.22, 0.3, 0.4, 0.5, 0.7, 1.0]) if not quick else np.array([0.1, 0.18, 0.5])
    sim = []
    t0 = time.perf_counter()
    for om in ws:
        sim.append(float(simulated_amplification(net, om, V_AMP, H_STAR, settle=max(150.0, 4 * 2 * np.pi / om))[-1]))
    res["fig3_5"] = {"point": POINTS["A"], "omega_sim": ws.tolist(), "phi_sim": sim,
                     "phi_taylor_at_sim": taylor_amplification(net, ws, V_AMP, H_STAR)[0].tolist(),
                     "phi_linear_at_sim": linear_gains(net, ws, H_STAR)[-1].tolist(),
                     "sup_taylor": float(tay.max()), "argsup_taylor": float(w[tay.argmax()]),
                     "sup_linear": float(lin.max()), "wall_s": time.perf_counter() - t0}
    # time traces at omega = 0.18
    phi, run = simulated_amplification(net, OMEGA, V_AMP, H_STAR, return_run=True)
    T = 2 * np.pi / OMEGA
    ss = taylor_steady_state(net, [OMEGA], V_AMP, H_STAR)
    t = run["t"]
    v_tay = V_STAR + ss.velocity(t)[0]
    v_lin = V_STAR + np.real(ss.V00[-1][0] * np.exp(1j * OMEGA * t))
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.8))
    ax[0].plot(w, lin, "g", label="linear |G_40,0(jω)|")
    ax[0].plot(w, tay, "r", label=f"Taylor A.4, v_amp={V_AMP:g}")
    ax[0].plot(ws, sim, "bo-", label="simulation")
    ax[0].axhline(1.0, color="0.5", lw=0.5)
    ax[0].axvline(OMEGA, color="0.5", ls=":")
    ax[0].set_xlabel("ω [rad/s]")
    ax[0].set_ylabel("Φ_40,0(ω, v_amp)")
    ax[0].legend(fontsize=7)
    ax[0].set_title(f"(a) amplification, case A {POINTS['A']}", fontsize=9)
    m = t >= t[-1] - 2 * T
    ax[1].plot(t[m], run["v"][m, -1], "b", label="simulation")
    ax[1].plot(t[m], v_tay[m], "r--", label="Taylor")
    ax[1].plot(t[m], v_lin[m], "g:", label="linear")
    ax[1].set_xlabel("t [s]")
    ax[1].set_ylabel("v_40 [m/s]")
    ax[1].legend(fontsize=7)
    ax[1].set_title("(b) tail velocity, ω = 0.18 rad/s (steady state)", fontsize=9)
    fig.tight_layout()
    fig.savefig(folder / "fig3_5_frequency.png", dpi=120)
    plt.close(fig)
    res["fig3_5"]["v40_extremes"] = {"sim": [float(run["v"][m, -1].min()), float(run["v"][m, -1].max())],
                                     "taylor": [float(v_tay[m].min()), float(v_tay[m].max())],
                                     "linear": [float(v_lin[m].min()), float(v_lin[m].max())]}


def stage_lmi(res, quick, folder: Path):
    out = {}
    for key in POINTS:
        r = network_lmi(network(key), D_H)
        out[key] = {"plant_stable": r["plant_stable"], "first_failure": r["first_failure"],
                    "solve_times_s": sorted({round(v.solve_time, 4) for v in r["vehicles"].values()})}
    res["lmi"] = out
