"""The dissertation's quantitative claims that ccc reproduces, each re-computed by the project's own analysis and
study code, with the paper's value, ccc's value and a verdict (``ccc reproduce``, :mod:`ccc_ros.cli.reproduce`).

A claim is a function ``ctx -> list[Result]`` registered with :func:`claim` under a chapter; ``ctx`` carries
``quick`` (coarser grids, shorter or fewer runs), ``out`` (the folder for figures) and ``figures`` (the list the
report shows). Verdicts:

- ``reproduced``: ccc's value agrees with the paper's within the stated tolerance (or the paper's qualitative
  statement holds);
- ``differs, explained``: it does not, and the reason (documented in docs/) is given;
- ``differs, unexplained``: it does not and no reason is known.

The figures come from the modules the docs/figures scripts call (:data:`STUDY_MODULES`), written into ``out``.
"""
from __future__ import annotations

import importlib
import json
import math
import subprocess
import sys
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

# Every study and figure module this report imports, in one table: the key is how this module calls it, the
# value the module path.
STUDY_MODULES = {
    "inprocess": "ccc_studies.inprocess",                       # the truck loop without DDS (chapter 4)
    "perception_study": "ccc_studies.perception_study",          # §5.4 offline (chapter 5)
    "figures_analysis": "ccc_studies.figures.analysis",          # Fig. 2.6-2.13 (docs/figures/analysis/generate.py)
    "figures_nonlinear": "ccc_studies.figures.nonlinear",        # Fig. 3.2-3.5 (docs/figures/nonlinear/reproduce.py)
    "figures_perception_graph": "ccc_studies.figures.perception_graph",   # docs/figures/perception/from_graph.py
}

REPRODUCED, EXPLAINED, UNEXPLAINED = "reproduced", "differs, explained", "differs, unexplained"
VERDICTS = (REPRODUCED, EXPLAINED, UNEXPLAINED)


def study(name: str):
    """The study module ``name`` of :data:`STUDY_MODULES`."""
    return importlib.import_module(STUDY_MODULES[name])


def repo_root() -> Path:
    from ccc_ros.paths import source_checkout
    root = source_checkout()
    if root is None:
        raise FileNotFoundError("ccc reproduce runs the figure scripts of docs/figures: run it from a source checkout")
    return root


@dataclass
class Result:
    """One claim's outcome."""

    id: str
    chapter: int
    where: str                 # where in the dissertation
    claim: str                 # what is claimed, in words
    paper: str                 # the paper's value as printed
    ccc: str                   # ccc's value
    verdict: str
    reason: str = ""           # why it differs (required for "differs, explained")
    figures: list[str] = field(default_factory=list)
    data: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.verdict not in VERDICTS:
            raise ValueError(f"claim {self.id}: verdict {self.verdict!r} must be one of {VERDICTS}")
        if self.verdict == EXPLAINED and not self.reason:
            raise ValueError(f"claim {self.id}: 'differs, explained' needs the reason")

    def as_dict(self) -> dict:
        return asdict(self)


def judged(ok: bool, reason: str) -> tuple[str, str]:
    """(verdict, reason): reproduced when ``ok``, else explained by ``reason`` (unexplained when it is empty)."""
    if ok:
        return REPRODUCED, ""
    return (EXPLAINED, reason) if reason else (UNEXPLAINED, "")


@dataclass
class Context:
    out: Path
    quick: bool = False
    progress: Callable[[str], None] = lambda note: None


@dataclass(frozen=True)
class Claim:
    id: str
    chapter: int
    fn: Callable[[Context], list[Result]]
    cost: float            # rough weight for the progress bar (quick-run seconds)
    full_only: bool = False


CLAIMS: list[Claim] = []


def claim(id: str, chapter: int, cost: float = 1.0, full_only: bool = False):
    """Register a claim function."""
    def deco(fn):
        CLAIMS.append(Claim(id, chapter, fn, cost, full_only))
        return fn
    return deco


def _f(x, fmt="{:.4f}"):
    return "none" if x is None or (isinstance(x, float) and not math.isfinite(x)) else fmt.format(x)


# --------------------------------------------------------------------------------------------- chapter 2
VP = np.pi / 2          # V'(h*) of the chapter-2 range policy at h* = 20 m


@claim("ch2.xi_cr", 2, 0.5)
def ch2_xi_cr(ctx: Context) -> list[Result]:
    from ccc_ros.analysis.critical_delay import critical_delay
    xi = critical_delay(VP)
    return [Result("ch2.xi_cr", 2, "§2.3.1, (2.64)", "critical delay of M1, xi_cr = 1/(2 V'(h*)) at h* = 20 m",
                   "≈ 0.325 s", f"{xi:.6f} s", *judged(abs(xi - 0.325) < 1e-3,
                   "(2.64) itself gives 1/pi = 0.318310 s for V' = pi/2; the printed 0.325 does not follow from "
                   "it (docs/analysis.md, deviations); confirmed numerically by bisection of the domain"),
                   data={"xi_cr_s": xi})]


@claim("ch2.anchor_points", 2, 0.5)
def ch2_anchor_points(ctx: Context) -> list[Result]:
    from ccc_ros.analysis.critical_delay import anchor_points
    (bm, am), (bp, ap) = anchor_points(VP, 0.2)
    # (2.63) at xi = 0.2 s: beta+ = V'/... ; the paper's Fig. 2.6(a) marks them; its (2.59)-(2.60) tend to them
    ok = abs(bp - 2.5) < 1e-9 and ap == 0.0 and 0 < bm < bp and am > 0
    return [Result("ch2.anchor_points", 2, "§2.3.1, (2.63), Fig. 2.6(a)",
                   "anchor points of the M1 string boundary at xi = 0.2 s (where (2.61), (2.62) meet the w_cr > 0 "
                   "curve)", "(beta-, alpha-), (beta+, alpha+) = (2.63), marked x in Fig. 2.6(a)",
                   f"({bm:.5f}, {am:.5f}), ({bp:.5f}, {ap:.5f})", *judged(ok, ""),
                   data={"minus": [bm, am], "plus": [bp, ap]})]


@claim("ch2.human_peak", 2, 0.5)
def ch2_human_peak(ctx: Context) -> list[Result]:
    from ccc_ros.analysis.linear_network import motif_network
    from ccc_ros.analysis.string_stability import string_stability
    r = string_stability(motif_network(1, 0.6, 0.7, 0.5))
    ok = abs(r.peak_omega - 1.45) < 0.01 and r.sup_gain > 1
    return [Result("ch2.human_peak", 2, "§2.3.2, Fig. 2.8(f)",
                   "the human driver (alpha 0.6, beta 0.7, tau 0.5 s) amplifies most near the simulated frequency",
                   "omega = 1.45 rad/s (simulated, amplified)",
                   f"sup |T_h| = {r.sup_gain:.6f} at {r.peak_omega:.6f} rad/s", *judged(ok, ""),
                   data={"sup_gain": r.sup_gain, "peak_omega": r.peak_omega})]


@claim("ch2.cases_HI", 2, 1.0)
def ch2_cases(ctx: Context) -> list[Result]:
    from ccc_ros.analysis.linear_network import motif_network
    from ccc_ros.analysis.string_stability import string_stability
    h = string_stability(motif_network(2, 0.6, 0.7, 0.5, 0.0, 0.0, 0.2))
    i = string_stability(motif_network(2, 0.6, 0.7, 0.5, 0.0, 0.8, 0.2))
    return [Result("ch2.case_H", 2, "§2.3.2, Fig. 2.8(b)", "M2, case H (alpha2 = beta2 = 0): plant stable, "
                   "not string stable (low-frequency amplification)", "not L2-HT string stable",
                   f"plant stable {h.plant_stable}, string stable {h.string_stable}, sup |G| = {h.sup_gain:.4f} "
                   f"at {h.peak_omega:.3f} rad/s", *judged(h.plant_stable and not h.string_stable, ""),
                   data=h.as_dict()),
            Result("ch2.case_I", 2, "§2.3.2, Fig. 2.8(c)", "M2, case I (alpha2 = 0, beta2 = 0.8): attenuates at all "
                   "frequencies although vehicle 1 amplifies", "L2-HT string stable",
                   f"plant stable {i.plant_stable}, string stable {i.string_stable}, sup |G| = {i.sup_gain:.4f}",
                   *judged(i.plant_stable and i.string_stable, ""), data=i.as_dict())]


def _motif_vanishing(n: int, alpha_lim, lo: float, hi: float, points: int, tol: float):
    from ccc_ros.analysis.linear_network import motif_network
    from ccc_ros.analysis.robustness import vanishing_delay

    def build(sigma):
        lin = motif_network(n, 0.6, 0.7, 0.5, 0.0, 0.0, sigma)
        return lin, lin.ccc_links(n)
    return vanishing_delay(build, lo, hi, (-1.0, 4.0), alpha_lim, tol=tol, points=points)


@claim("ch2.vanishing_delays", 2, 40.0)
def ch2_vanishing(ctx: Context) -> list[Result]:
    pts, tol = (25, 4e-3) if ctx.quick else (41, 2e-3)
    m2 = _motif_vanishing(2, (0.0, 8.0), 0.3, 0.5, pts, tol)
    ctx.progress("M2 sigma_cr")
    m3 = _motif_vanishing(3, (0.0, 8.0), 0.25, 0.4, pts, tol)
    why = ("the paper reads sigma_cr off the Fig. 2.9 diagrams ('≳ 0.3 s'); the bisection finds M2's domain "
           "lasting longer as a thin sliver along alpha2 ≈ 0 (docs/analysis.md, Fig. 2.9)")
    return [Result("ch2.m2_vanishing_delay", 2, "§2.3.2, Fig. 2.9", "M2 (alpha2 >= 0): the string-stable domain "
                   "disappears for sigma_cr ≳ 0.3 s", "σ_cr ≳ 0.3 s", f"{m2:.3f} s (41x41 search + Nelder-Mead, tol "
                   f"{tol * 1e3:.0f} ms; `ccc design vanishing-delay`)", *judged(0.3 <= m2 < 0.35, why),
                   data={"sigma_vanish_s": m2}),
            Result("ch2.m3_vanishing_delay", 2, "§2.3.2, Fig. 2.9", "M3 (alpha3 >= 0): the string-stable domain "
                   "disappears for sigma_cr ≳ 0.3 s", "σ_cr ≳ 0.3 s", f"{m3:.3f} s", *judged(0.3 <= m3 < 0.35, ""),
                   data={"sigma_vanish_s": m3})]


@claim("ch2.figures", 2, 90.0)
def ch2_figures(ctx: Context) -> list[Result]:
    out = ctx.out / "ch2"
    numbers = study("figures_analysis").generate(out, 40 if ctx.quick else 200, {}, sigma=False,
                                                 on_step=ctx.progress)
    (out / "numbers.json").write_text(json.dumps(numbers, indent=1, default=float))
    figs = sorted(str(p.relative_to(ctx.out)) for p in out.glob("*.png"))
    amps = numbers["fig28"]["H"]["simulated_vs_linear_amplitude"]["v2"]["1.45"]
    hopf = {r["point"]: r["rightmost"][0] for r in numbers["fig26_hopf"]}
    return [Result("ch2.fig26_hopf", 2, "§2.3.1, Fig. 2.6(b-d)", "crossing the red boundary (2.50) at Omega = 7 "
                   "moves a complex pair across the imaginary axis (Hopf)", "A stable, B on the axis, C unstable",
                   f"Re max A {hopf['A']:+.3f}, B {hopf['B']:+.1e}, C {hopf['C']:+.3f}",
                   *judged(hopf["A"] < 0 < hopf["C"] and abs(hopf["B"]) < 1e-6, ""), figures=["ch2/fig26_m1_xi02.png"]),
            Result("ch2.fig28_nonlinear", 2, "§2.3.2, Fig. 2.8(f)", "the nonlinear model (2.43) shows case H's "
                   "amplification as the linear |G_2,0| predicts", "v2 amplified (Fig. 2.8f)",
                   f"v2 amplitude simulated {amps[0]:.3f} vs linear {amps[1]:.3f}",
                   *judged(abs(amps[0] - amps[1]) < 0.1 and amps[0] > 1, ""), figures=figs,
                   data={k: numbers[k] for k in numbers if k.endswith("fraction")})]


# --------------------------------------------------------------------------------------------- chapter 3
@claim("ch3.lmi_and_points", 3, 20.0)
def ch3_lmi(ctx: Context) -> list[Result]:
    res: dict = {}
    study("figures_nonlinear").stage_lmi(res, ctx.quick, ctx.out / "ch3")
    lmi = res["lmi"]
    ok = bool(lmi["B"]["plant_stable"]) and not lmi["A"]["plant_stable"]
    return [Result("ch3.lmi_points", 3, "§3.4, Theorem 8, Fig. 3.2(a,b)", "gain point B lies in the LMI (Theorem 8) "
                   "region, A outside it (A only in the linear region)", "B certified, A not",
                   f"B certified {lmi['B']['plant_stable']}, A certified {lmi['A']['plant_stable']}, "
                   f"benchmark {lmi['benchmark']['plant_stable']}", *judged(ok, ""), data=lmi)]


@claim("ch3.regions", 3, 300.0, full_only=True)
def ch3_regions(ctx: Context) -> list[Result]:
    # on the coarse grids of the figure script's --quick (13 x 17 points, 9 x 11 LMI solves; 6 x 7 starts):
    # the docs' 31 x 41 grid takes over half an hour on two shared cores, beyond the full run's budget
    res: dict = {}
    out = ctx.out / "ch3"
    out.mkdir(parents=True, exist_ok=True)
    nl = study("figures_nonlinear")
    nl.stage_diagram(res, True, out, progress=False)
    ctx.progress("Fig. 3.2(a,b) diagram")
    nl.stage_feasible(res, True, out, progress=False)
    area, feas = res["diagram"]["area_fraction"], res["feasible"]
    grid = "x".join(map(str, res["diagram"]["grid"]))
    return [Result("ch3.lmi_region", 3, "§3.4, Theorem 8, Fig. 3.2(a,b)", "the LMI (Theorem 8) plant-stable region "
                   "is a part of the linear plant-stable region", "Thm 8 region inside the linear one (no numbers)",
                   f"area fractions ({grid} grid): linear plant {area['linear_plant']:.3f}, Thm 8 "
                   f"{area['lmi_plant']:.3f}, linear string {area['linear_string']:.3f}",
                   *judged(0 < area["lmi_plant"] < area["linear_plant"], ""),
                   figures=["ch3/nonlinear_diagram.png", "ch3/fig3_2b_zoom.png"], data=res["diagram"]),
            Result("ch3.feasible_start", 3, "§3.4, Definition 6, Fig. 3.2(c,d)", "the §3.4 start (h = 21 m, v = 25 m/s) "
                   "lies in the feasible regions of cases A and B", "feasible",
                   f"A: {feas['A']['initial_21_25_feasible']} ({feas['A']['fraction_feasible']:.0%} of the grid), B: "
                   f"{feas['B']['initial_21_25_feasible']} ({feas['B']['fraction_feasible']:.0%})",
                   *judged(feas["A"]["initial_21_25_feasible"] and feas["B"]["initial_21_25_feasible"], ""),
                   figures=["ch3/fig3_2cd_feasible.png"], data=feas)]


@claim("ch3.sims", 3, 100.0)
def ch3_sims(ctx: Context) -> list[Result]:
    res: dict = {}
    (ctx.out / "ch3").mkdir(parents=True, exist_ok=True)
    study("figures_nonlinear").stage_sims(res, ctx.quick, ctx.out / "ch3")
    ctx.progress("Fig. 3.3/3.4 runs")
    f3, f4 = res["fig3_3"], res["fig3_4"]
    figs = ["ch3/fig3_3_constant_head.png", "ch3/fig3_4_sinusoid.png"]
    a = f4["A"]
    bench_bad = f3["benchmark"]["collision"] is not None or f3["benchmark"]["h40_time_outside_Dh_s"] > 0
    return [Result("ch3.fig33_benchmark", 3, "§3.4, Fig. 3.3(a)", "without V2V (benchmark) the 41-vehicle chain "
                   "has long stop-and-go transients and leaves D_h", "leaves D_h (stop-and-go)",
                   f"collision {'yes' if f3['benchmark']['collision'] else 'no'}, time outside D_h "
                   f"{f3['benchmark']['h40_time_outside_Dh_s']:.0f} s", *judged(bench_bad, ""), figures=figs[:1]),
            Result("ch3.fig33_B", 3, "§3.4, Fig. 3.3(c)", "case B: no overshoot of h* (stays in D_h)", "no overshoot",
                   f"overshoot {f3['B']['h40_overshoot_above_h_star']:.3f} m, time outside D_h "
                   f"{f3['B']['h40_time_outside_Dh_s']:.0f} s",
                   *judged(f3["B"]["h40_overshoot_above_h_star"] < 0.05, ""), figures=figs[:1]),
            Result("ch3.fig34_A", 3, "§3.4, Fig. 3.4(b)", "case A: linear analysis attenuates but the nonlinear "
                   "chain amplifies (ratio > 1)", "simulated ratio > 1 while |G_40,0| < 1",
                   f"simulated {a['ratio40_sim']:.3f}, linear {a['ratio40_linear']:.3f}, Taylor "
                   f"{a['ratio40_taylor']:.3f}" + (" (200 s run, --quick)" if ctx.quick else ""),
                   *judged(a["ratio40_sim"] > 1 > a["ratio40_linear"], ""), figures=figs[1:],
                   data={k: {kk: v for kk, v in f4[k].items() if not kk.startswith("ratios_")} for k in f4})]


@claim("ch3.frequency", 3, 60.0, full_only=True)
def ch3_freq(ctx: Context) -> list[Result]:
    res: dict = {}
    (ctx.out / "ch3").mkdir(parents=True, exist_ok=True)
    study("figures_nonlinear").stage_freq(res, ctx.quick, ctx.out / "ch3")
    f = res["fig3_5"]
    k = f["omega_sim"].index(0.18) if 0.18 in f["omega_sim"] else 0
    return [Result("ch3.fig35", 3, "§3.4, Fig. 3.5", "the Taylor approximation (A.4) predicts the simulated "
                   "amplification of case A", "Taylor ≈ simulation", f"at {f['omega_sim'][k]} rad/s: simulated "
                   f"{f['phi_sim'][k]:.3f}, Taylor {f['phi_taylor_at_sim'][k]:.3f}, linear "
                   f"{f['phi_linear_at_sim'][k]:.3f}", *judged(abs(f["phi_sim"][k] - f["phi_taylor_at_sim"][k]) < 0.05,
                                                               ""), figures=["ch3/fig3_5_frequency.png"])]


# --------------------------------------------------------------------------------------------- chapter 4
def _loop(controller: str, **kw) -> dict:
    from ccc_ros.network import load_network
    net = load_network(repo_root() / "scenarios" / "default.yaml")
    return study("inprocess").run_in_process(net, controller, **kw).metrics()


@claim("ch4.benchmark_vs_asmc", 4, 210.0)
def ch4(ctx: Context) -> list[Result]:
    bench = _loop("benchmark")
    ctx.progress("benchmark")
    tuned = _loop("asmc")
    ctx.progress("ASMC tuned")
    paper = _loop("asmc", asmc_gains="paper")
    ctx.progress("ASMC paper gains")
    nobrake = _loop("benchmark", engine_braking=False)
    ctx.progress("benchmark without engine braking")
    r_t = tuned["tracking_rms_gap_m"] / bench["tracking_rms_gap_m"]
    r_p = paper["tracking_rms_gap_m"] / bench["tracking_rms_gap_m"]
    where = "§4.2-4.3, Fig. 4.3 / 4.4"
    return [Result("ch4.asmc_tuned", 4, where, "the ASMC (4.15)-(4.19) tracks the plan far better than the benchmark "
                   "(4.6) (target ratio ≤ 0.1)", "ASMC error ≪ benchmark error (Fig. 4.3 vs 4.4)",
                   f"RMS gap error ASMC {tuned['tracking_rms_gap_m']:.4f} m / benchmark "
                   f"{bench['tracking_rms_gap_m']:.4f} m = {r_t:.3f} (tuned gains, Gamma_1 = 3e4)",
                   *judged(r_t <= 0.1, ""), data={"benchmark": bench, "asmc_tuned": tuned}),
            Result("ch4.asmc_paper_gains", 4, "§4.2 gains", "the same with the paper's gains (Gamma_1 = 100)",
                   "ASMC error ≪ benchmark error", f"ratio {r_p:.3f} (ASMC {paper['tracking_rms_gap_m']:.4f} m)",
                   *judged(r_p <= 0.1, "with Gamma_1 = 100 theta_hat_1 barely adapts in 300 s (18008 -> 16987 kg m, "
                           "truth 8011): the tuned Gamma_1 = 3e4 converges within 2 % in 100 s (docs/execution.md)"),
                   data={"asmc_paper": paper}),
            Result("ch4.benchmark_no_engine_brake", 4, "§4.2, Fig. 4.3", "the benchmark oscillates with gap swings "
                   "of hundreds of metres", "hundreds of metres (Fig. 4.3)", f"without engine braking: RMS gap "
                   f"error {nobrake['tracking_rms_gap_m']:.3f} m, min gap {nobrake['min_gap_m']:.1f} m, collision "
                   f"{nobrake['collision']}", *judged(nobrake["tracking_rms_gap_m"] > 50,
                   "the truck's service brakes and saturation bound what the wrong-mass loop can do, engine brake or "
                   "not; Fig. 4.3's swings need more than the §4.2 estimates (docs/execution.md)"),
                   data={"benchmark_no_engine_braking": nobrake})]


# --------------------------------------------------------------------------------------------- chapter 5
@claim("ch5.offline", 5, 90.0)
def ch5_offline(ctx: Context) -> list[Result]:
    ps = study("perception_study")
    out = ctx.out / "ch5"
    out.mkdir(parents=True, exist_ok=True)
    base, cut = ps.simulate_section54(sensing_m=150.0), ps.simulate_cut_in(sensing_m=150.0)
    cfg = ps.section54_config()
    L = ps.SECTION54[2]["length"]
    ob = ps.run_pipeline(base["t"], base["s"], base["v"], 4, 0, L, config=cfg)
    ctx.progress("Fig. 5.5 offline")
    oc = ps.run_pipeline(cut["t"], cut["s"], cut["v"], 4, 0, L, config=cfg)
    ps.plot_fig55(out / "fig5_5.png", base, ob, "§5.4 (Fig. 5.5) offline, Δ = 400, N = 60, γ = 1")
    ps.plot_fig55(out / "fig5_6_cut_in.png", cut, oc, "§5.4 cut-in (Fig. 5.6) offline")
    b, c = ps.summarise(base, ob), ps.summarise(cut, oc, 70.0)
    rows = []
    if not ctx.quick:
        grid = [dict(gamma=g, n_lags=n, window=w) for w in (200, 400) for n in (60, 150) for g in (0.1, 1.0, 10.0)]
        rows = ps.sensitivity(base, cut, grid)
        (out / "sensitivity.json").write_text(json.dumps(rows, indent=1, default=float))
    why = ("no UMTRI Safety Pilot trace is in the repository: the OpenACC handling file's leader stands in for the "
           "paper's leader (docs/perception.md), so the times differ while n = 3 and t2 - t1 agree in kind")
    return [Result("ch5.fig55_offline", 5, "§5.4, Fig. 5.5", "causality detected at t1, link length converged to "
                   "n = 3 at t2", "t1 = 96.4 s, t2 = 100.9 s, n = 3",
                   f"t1 = {_f(b['t1_causal_s'], '{:.1f}')} s, t2 = {_f(b['t2_converged_s'], '{:.1f}')} s, "
                   f"n = {b['n_final']}", *judged(b["t1_causal_s"] is not None and abs(b["t1_causal_s"] - 96.4) < 2
                                                  and b["n_final"] == 3, why),
                   figures=["ch5/fig5_5.png"], data=b),
            Result("ch5.fig56_offline", 5, "§5.4, Fig. 5.6", "after vehicle 1 cuts in at 70 s the indicator drops, "
                   "comes back and n̂ converges to 3", "drop, recovery, n = 3",
                   f"n {c['n_before_cut_in']} -> {c['n_final']}, drop {_f(c['drop_after_cut_in_s'], '{:.1f}')} s, "
                   f"back {_f(c['recover_after_cut_in_s'], '{:.1f}')} s",
                   *judged(c["n_final"] == 3 and c["drop_after_cut_in_s"] is not None
                           and c["recover_after_cut_in_s"] is not None, ""), figures=["ch5/fig5_6_cut_in.png"],
                   data={**c, "sensitivity": rows})]


def _graph_run(scenario: str, bag: Path) -> None:
    cmd = [sys.executable, "-m", "ccc_ros.cli.main", "run", str(repo_root() / "scenarios" / scenario), "--bag",
           str(bag), "--quiet"]
    done = subprocess.run(cmd, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"ccc run {scenario} failed ({done.returncode}): {done.stderr[-2000:]}")


@claim("ch5.graph", 5, 900.0, full_only=True)
def ch5_graph(ctx: Context) -> list[Result]:
    from ccc_ros.bag.link_events import link_events, read_links
    out = ctx.out / "ch5"
    out.mkdir(parents=True, exist_ok=True)
    plot = study("figures_perception_graph").plot
    results = []
    for scen, cut_in, name in (("perception_5_4.yaml", None, "fig5_5_graph"),
                               ("perception_5_6_cut_in.yaml", 70.0, "fig5_6_graph")):
        bag = ctx.out / "bags" / name
        if not (bag / "metadata.yaml").exists():
            _graph_run(scen, bag)
        run = read_links(bag, 1)
        res = link_events(run["rt"], run["rep"], cut_in)
        plot(run, res, out / f"{name}.png", f"{scen} through the graph (ccc reproduce)", cut_in)
        (out / f"{name}.json").write_text(json.dumps(res, indent=1) + "\n")
        ctx.progress(name)
        results.append(res)
    b, c = results
    return [Result("ch5.fig55_graph", 5, "§5.4, Fig. 5.5", "the same through the ROS graph (perception_node)",
                   "t1 = 96.4 s, t2 = 100.9 s, n = 3", f"t1 = {_f(b['t1_causal_s'], '{:.1f}')} s, converged "
                   f"{_f(b['t2_converged_s'], '{:.1f}')} s, n = {None if b['n_final'] is None else b['n_final'] - 1}",
                   *judged(b["t1_causal_s"] is not None and abs(b["t1_causal_s"] - 96.4) < 2
                           and b["n_final"] is not None and b["n_final"] - 1 == 3,
                           "the stand-in leader profile, as offline (ch5.fig55_offline); perception_node hears BSMs "
                           "at 10 Hz, so its times may differ from the offline pipeline's by a few tenths"),
                   figures=["ch5/fig5_5_graph.png"], data=b),
            Result("ch5.fig56_graph", 5, "§5.4, Fig. 5.6", "the cut-in through the ROS graph: drop and recovery",
                   "drop, recovery, n = 3", f"drop {_f(c.get('drop_after_cut_in_s'), '{:.1f}')} s, back "
                   f"{_f(c.get('recover_after_cut_in_s'), '{:.1f}')} s, n = "
                   f"{None if c['n_final'] is None else c['n_final'] - 1}",
                   *judged(c.get("drop_after_cut_in_s") is not None and c.get("recover_after_cut_in_s") is not None,
                           ""), figures=["ch5/fig5_6_graph.png"], data=c)]
