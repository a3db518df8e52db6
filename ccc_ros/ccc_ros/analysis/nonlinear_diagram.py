"""The nonlinear stability diagram of Fig. 3.2 in the (beta, alpha) plane of the links of one length K.

For every gain pair on a grid (the links of length K of every CCC vehicle set to (alpha, beta)):

* ``lmi_plant``: Theorem 8, the LMIs (3.13)-(3.14) over D_h hold for every follower (solid red, grey shading);
* ``linear_plant``: all roots of each follower's D_i(s) (2.23) in Re s < 0 at h* (dashed red);
* ``linear_string``: sup_omega |G_n,0(j omega, h*)| < 1 (2.33) at h*, with linear plant stability (dashed blue);
* ``linf_string``: Theorem 10, sup_omega Phi_n,0(omega, v_amp) < 1 (3.20) with Phi from the Taylor
  approximation (A.35), with Theorem 8 (solid black, "\\" hatching);
* ``eventual_string``: Theorem 11, sup over omega and h* in D_h of |G_n,0| < 1 (3.23), (3.22), with Theorem 8
  (solid blue, "/" hatching).

The continuous fields (the sups) are kept so that the boundaries are the level-1 contours. The LMI is the
expensive part (~0.3-1 s per solve) and may run on a coarser grid than the rest.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from ..network import Network
from .amplification import (default_omegas, eventual_string_condition, link_response, policy_condition,
                            sup_over_omega, taylor_amplification)
from .nonlinear_lmi import linear_unstable_roots, network_lmi

__all__ = ["with_link_gains", "section34_network_dict", "point_verdicts", "NonlinearDiagram", "nonlinear_diagram",
           "plot_diagram", "plot_feasible",
           "write_outputs"]

CCC_KINDS = ("ccc", "truck")


def with_link_gains(network: Network, length: int, alpha: float, beta: float) -> Network:
    """The network with every link of length ``length`` (i - j) of each CCC vehicle set to (alpha, beta) (2.12)."""
    vehicles = []
    for veh in network.vehicles:
        if veh.kind in CCC_KINDS:
            links = tuple(replace(lk, alpha=float(alpha), beta=float(beta)) if veh.index - lk.source == length
                          else lk for lk in veh.links)
            veh = replace(veh, links=links)
        vehicles.append(veh)
    return replace(network, vehicles=tuple(vehicles))


@dataclass
class NonlinearDiagram:
    """Fields of Fig. 3.2 on the grid ``alphas`` (rows) x ``betas`` (columns)."""

    length: int
    betas: np.ndarray
    alphas: np.ndarray
    h_star: float
    d_h: tuple
    v_amp: float
    linear_unstable: np.ndarray
    linear_sup: np.ndarray
    taylor_sup: np.ndarray
    eventual_sup: np.ndarray
    policy_ok: bool
    lmi_betas: np.ndarray
    lmi_alphas: np.ndarray
    lmi_feasible: np.ndarray
    timings: dict = field(default_factory=dict)

    @property
    def linear_plant(self) -> np.ndarray:
        """No root of any D_i(s) (2.23) in Re s >= 0 at h* (2.31)."""
        return self.linear_unstable == 0

    @property
    def lmi_plant(self) -> np.ndarray:
        """Theorem 8 mask on the main grid: the LMI-grid mask interpolated bilinearly, > 1/2 (the level of the
        red boundary), or the nearest LMI point when that grid has a single row or column."""
        if len(self.lmi_betas) < 2 or len(self.lmi_alphas) < 2:
            kb = np.abs(self.betas[None, :] - self.lmi_betas[:, None]).argmin(axis=0)
            ka = np.abs(self.alphas[None, :] - self.lmi_alphas[:, None]).argmin(axis=0)
            return self.lmi_feasible[np.ix_(ka, kb)]
        from scipy.interpolate import RegularGridInterpolator
        f = RegularGridInterpolator((self.lmi_alphas, self.lmi_betas), self.lmi_feasible.astype(float),
                                    bounds_error=False, fill_value=None)
        A, B = np.meshgrid(self.alphas, self.betas, indexing="ij")
        return f(np.stack([A, B], axis=-1)) > 0.5

    @property
    def linear_string(self) -> np.ndarray:
        """Linear plant stability and sup |G_n,0(j w, h*)| < 1 (2.33)."""
        return self.linear_plant & (self.linear_sup < 1.0)

    @property
    def linf_string(self) -> np.ndarray:
        """Theorem 8 and sup Phi_n,0 < 1 (3.20) with the Taylor Phi (A.35)."""
        return self.lmi_plant & (self.taylor_sup < 1.0)

    @property
    def eventual_string(self) -> np.ndarray:
        """Theorem 8, (3.22) and (3.23)."""
        return self.lmi_plant & (self.eventual_sup < 1.0) & self.policy_ok

    def point(self, beta: float, alpha: float) -> dict:
        """The Fig. 3.2 verdicts at the grid point nearest to (beta, alpha)."""
        kb, ka = int(np.abs(self.betas - beta).argmin()), int(np.abs(self.alphas - alpha).argmin())
        return {"beta": float(self.betas[kb]), "alpha": float(self.alphas[ka]),
                "linear_plant": bool(self.linear_plant[ka, kb]), "lmi_plant": bool(self.lmi_plant[ka, kb]),
                "linear_sup": float(self.linear_sup[ka, kb]), "taylor_sup": float(self.taylor_sup[ka, kb]),
                "eventual_sup": float(self.eventual_sup[ka, kb]),
                "linear_string": bool(self.linear_string[ka, kb]), "linf_string": bool(self.linf_string[ka, kb]),
                "eventual_string": bool(self.eventual_string[ka, kb])}

    @classmethod
    def from_dict(cls, data: dict) -> "NonlinearDiagram":
        """Rebuild a Fig. 3.2 diagram from :meth:`as_dict` output (e.g. to re-plot a stored diagram.json)."""
        arr = (lambda key: np.array([[np.nan if x is None else x for x in row] for row in data[key]], dtype=float))
        return cls(length=data["length"], betas=np.array(data["beta"]), alphas=np.array(data["alpha"]),
                   h_star=data["h_star"], d_h=tuple(data["d_h"]), v_amp=data["v_amp"],
                   linear_unstable=np.array(data["linear_unstable_roots"], dtype=int),
                   linear_sup=arr("linear_sup_gain"), taylor_sup=arr("taylor_sup_phi"),
                   eventual_sup=arr("eventual_sup_gain"), policy_ok=data["policy_condition"],
                   lmi_betas=np.array(data["lmi_beta"]), lmi_alphas=np.array(data["lmi_alpha"]),
                   lmi_feasible=np.array(data["lmi_feasible"], dtype=bool), timings=data.get("timings_s", {}))

    def as_dict(self) -> dict:
        """JSON-friendly view of Fig. 3.2 (grids, fields, masks, boundary polylines)."""
        f = (lambda a: np.where(np.isfinite(a), a, None).tolist())
        return {"length": self.length, "beta": self.betas.tolist(), "alpha": self.alphas.tolist(),
                "h_star": self.h_star, "d_h": list(self.d_h), "v_amp": self.v_amp,
                "linear_unstable_roots": self.linear_unstable.tolist(), "linear_sup_gain": f(self.linear_sup),
                "taylor_sup_phi": f(self.taylor_sup), "eventual_sup_gain": f(self.eventual_sup),
                "policy_condition": self.policy_ok, "lmi_beta": self.lmi_betas.tolist(),
                "lmi_alpha": self.lmi_alphas.tolist(), "lmi_feasible": self.lmi_feasible.tolist(),
                "masks": {k: getattr(self, k).tolist() for k in
                          ("linear_plant", "lmi_plant", "linear_string", "linf_string", "eventual_string")},
                "boundaries": _boundaries(self), "timings_s": self.timings}


def nonlinear_diagram(network: Network, length: int, betas, alphas, *, d_h: tuple[float, float],
                      h_star: float | None = None, v_amp: float = 6.0, omegas=None, lmi_betas=None,
                      lmi_alphas=None, lmi: bool = True, lmi_kwargs: dict | None = None, n_h: int = 11,
                      progress: bool = False) -> NonlinearDiagram:
    """Compute the Fig. 3.2 fields for the links of length ``length`` of the CCC vehicles (see module doc)."""
    import time

    h_star = network.h_star if h_star is None else float(h_star)
    if h_star is None:
        raise ValueError("h_star: the network has no h_star and none was given")
    betas, alphas = np.asarray(betas, dtype=float), np.asarray(alphas, dtype=float)
    w = default_omegas(0.01, 3.0, 240) if omegas is None else np.asarray(omegas, dtype=float)
    shape = (len(alphas), len(betas))
    lin_unst = np.zeros(shape, dtype=int)
    lin_sup, tay_sup, ev_sup = np.full(shape, np.nan), np.full(shape, np.nan), np.full(shape, np.nan)
    pts = [(ka, kb) for ka in range(len(alphas)) for kb in range(len(betas))]
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=len(pts), desc="diagram", unit="pt")
    t0 = time.perf_counter()
    root_cache: dict = {}
    for ka, kb in pts:
        net = with_link_gains(network, length, alphas[ka], betas[kb])
        unstable = 0
        for veh in net.vehicles[1:]:
            key = (tuple((veh.index - lk.source, lk.alpha, lk.beta, lk.delay) for lk in veh.links),
                   veh.range_policy)
            if key not in root_cache:
                root_cache[key] = linear_unstable_roots(veh, h_star)
            unstable = max(unstable, root_cache[key])
        lin_unst[ka, kb] = unstable
        if unstable == 0:
            lin_sup[ka, kb] = sup_over_omega(lambda x: np.abs(link_response(net, 1j * x, h_star)[-1]), w)[0]
            tay_sup[ka, kb] = sup_over_omega(lambda x: taylor_amplification(net, x, v_amp, h_star)[0], w)[0]
            ev_sup[ka, kb] = eventual_string_condition(net, d_h, w, n_h=n_h)["sup_gain"]
        if bar is not None:
            bar.update()
    if bar is not None:
        bar.close()
    t1 = time.perf_counter()
    lb = betas if lmi_betas is None else np.asarray(lmi_betas, dtype=float)
    la = alphas if lmi_alphas is None else np.asarray(lmi_alphas, dtype=float)
    feas = np.zeros((len(la), len(lb)), dtype=bool)
    if lmi:
        cache: dict = {}
        lpts = [(ka, kb) for ka in range(len(la)) for kb in range(len(lb))]
        if progress:
            from tqdm import tqdm
            lpts = tqdm(lpts, desc="Theorem 8 LMIs", unit="pt")
        for ka, kb in lpts:
            res = network_lmi(with_link_gains(network, length, la[ka], lb[kb]), d_h, cache=cache,
                              **(lmi_kwargs or {}))
            feas[ka, kb] = res["plant_stable"]
    t2 = time.perf_counter()
    pol = policy_condition(network.vehicles[-1].range_policy)["holds"]
    return NonlinearDiagram(length=length, betas=betas, alphas=alphas, h_star=h_star, d_h=tuple(d_h),
                            v_amp=float(v_amp), linear_unstable=lin_unst, linear_sup=lin_sup, taylor_sup=tay_sup,
                            eventual_sup=ev_sup, policy_ok=pol, lmi_betas=lb, lmi_alphas=la, lmi_feasible=feas,
                            timings={"linear_taylor_eventual": t1 - t0, "lmi": t2 - t1})


def point_verdicts(network: Network, length: int, beta: float, alpha: float, *, d_h: tuple[float, float],
                   h_star: float | None = None, v_amp: float = 6.0, omegas=None, lmi_kwargs: dict | None = None
                   ) -> dict:
    """Thm 8, linear (2.31, 2.33), Thm 10 (3.20) and Thm 11 (3.23) verdicts exactly at one gain pair."""
    h_star = network.h_star if h_star is None else float(h_star)
    net = with_link_gains(network, length, alpha, beta)
    w = default_omegas(0.01, 3.0, 240) if omegas is None else np.asarray(omegas, dtype=float)
    unstable = max(linear_unstable_roots(v, h_star) for v in net.vehicles[1:])
    lin = sup_over_omega(lambda x: np.abs(link_response(net, 1j * x, h_star)[-1]), w)
    tay = sup_over_omega(lambda x: taylor_amplification(net, x, v_amp, h_star)[0], w)
    ev = eventual_string_condition(net, d_h, w)
    lmi = network_lmi(net, d_h, **(lmi_kwargs or {}))
    ok = unstable == 0
    return {"beta": float(beta), "alpha": float(alpha), "linear_plant": ok, "lmi_plant": lmi["plant_stable"],
            "linear_sup": lin[0], "linear_peak_omega": lin[1], "taylor_sup": tay[0], "taylor_peak_omega": tay[1],
            "eventual_sup": ev["sup_gain"], "eventual_worst_h_star": ev["worst_h_star"],
            "linear_string": bool(ok and lin[0] < 1.0),
            "linf_string": bool(lmi["plant_stable"] and tay[0] < 1.0),
            "eventual_string": bool(lmi["plant_stable"] and ev["string_stable"])}


def _contours(x, y, field2d, level):
    import contourpy

    z = np.where(np.isfinite(field2d), field2d, np.nanmax(np.where(np.isfinite(field2d), field2d, 0)) + 1.0)
    gen = contourpy.contour_generator(x, y, z)
    return [seg.tolist() for seg in gen.lines(level)]


def _boundaries(d: NonlinearDiagram) -> dict:
    """Boundary polylines [(beta, alpha), ...] of every Fig. 3.2 region (level sets of the fields)."""
    out = {"linear_plant": _contours(d.betas, d.alphas, d.linear_plant.astype(float), 0.5),
           "linear_string": _contours(d.betas, d.alphas, np.where(d.linear_plant, d.linear_sup, 2.0), 1.0),
           "linf_string": _contours(d.betas, d.alphas, np.where(d.linear_plant, d.taylor_sup, 2.0), 1.0),
           "eventual_string": _contours(d.betas, d.alphas, np.where(d.linear_plant, d.eventual_sup, 2.0), 1.0)}
    if len(d.lmi_betas) > 1 and len(d.lmi_alphas) > 1:
        out["lmi_plant"] = _contours(d.lmi_betas, d.lmi_alphas, d.lmi_feasible.astype(float), 0.5)
    return out


def plot_diagram(d: NonlinearDiagram, path: str | Path, points: dict | None = None, title: str | None = None,
                 zoom: tuple | None = None) -> None:
    """Fig. 3.2(a)-style PNG: Thm 8 region grey (solid red), Thm 10 "\\\\" (solid black), Thm 11 "/" (solid
    blue), linear plant (dashed red) and string (dashed blue) boundaries; ``points`` = {label: (beta, alpha)}."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    B, A = np.meshgrid(d.betas, d.alphas)
    bnd = _boundaries(d)
    fig, ax = plt.subplots(figsize=(6.4, 5.2))
    ax.contourf(d.lmi_betas, d.lmi_alphas, d.lmi_feasible.astype(float), levels=[0.5, 1.5], colors=["0.82"])
    ax.contourf(B, A, d.linf_string.astype(float), levels=[0.5, 1.5], colors="none", hatches=["\\\\\\"])
    ax.contourf(B, A, d.eventual_string.astype(float), levels=[0.5, 1.5], colors="none", hatches=["///"])
    styles = {"lmi_plant": ("r", "-", "Thm 8 (LMI) plant"), "linf_string": ("k", "-", f"Thm 10 L∞ (v_amp={d.v_amp:g})"),
              "eventual_string": ("b", "-", "Thm 11 eventual"), "linear_plant": ("r", "--", "linear plant"),
              "linear_string": ("b", "--", f"linear string (h*={d.h_star:g})")}
    for key, (c, ls, label) in styles.items():
        for k, seg in enumerate(bnd.get(key, [])):
            seg = np.asarray(seg)
            if len(seg) > 1:
                ax.plot(seg[:, 0], seg[:, 1], color=c, ls=ls, lw=1.4, label=label if k == 0 else None)
    for label, (b, a) in (points or {}).items():
        ax.plot([b], [a], "k*", ms=10)
        ax.annotate(label, (b, a), textcoords="offset points", xytext=(5, 5))
    K = d.length
    ax.set_xlabel(f"β_k,k−{K} [1/s]")
    ax.set_ylabel(f"α_k,k−{K} [1/s]")
    if zoom:
        ax.set_xlim(zoom[0], zoom[1])
        ax.set_ylim(zoom[2], zoom[3])
    ax.set_title(title or "Nonlinear stability diagram (cf. Fig. 3.2)")
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def plot_feasible(regions: dict, path: str | Path) -> None:
    """Fig. 3.2(c,d)-style PNG: feasible regions (Definition 6), D_h x D_v dash-dotted red, h*, v* a star."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(regions), figsize=(4.2 * len(regions), 3.8), squeeze=False)
    for ax, (label, r) in zip(axes[0], regions.items()):
        dh = (r.h[1] - r.h[0]) / 2 if len(r.h) > 1 else 0.5
        dv = (r.v[1] - r.v[0]) / 2 if len(r.v) > 1 else 0.5
        ax.pcolormesh(np.r_[r.h - dh, r.h[-1] + dh], np.r_[r.v - dv, r.v[-1] + dv], r.feasible.astype(float),
                      cmap="Greys", vmin=0, vmax=2.5, shading="flat")
        h0, h1 = r.d_h
        v0, v1 = r.d_v
        ax.plot([h0, h1, h1, h0, h0], [v0, v0, v1, v1, v0], "r-.", lw=1.2)
        ax.plot([r.h_star], [r.v_star], "k*", ms=10)
        ax.set_xlabel("h [m]")
        ax.set_ylabel("v [m/s]")
        ax.set_title(f"feasible region, {label}")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_outputs(d: NonlinearDiagram, out_dir: str | Path, points: dict | None = None,
                  extra: dict | None = None, point_data: dict | None = None) -> tuple[Path, Path]:
    """Write the Fig. 3.2 OUT/nonlinear_diagram.png and OUT/nonlinear_diagram.json.

    ``point_data``: exact verdicts of the marked points from :func:`point_verdicts` (default: the nearest grid
    point's)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png, js = out / "nonlinear_diagram.png", out / "nonlinear_diagram.json"
    plot_diagram(d, png, points)
    data = d.as_dict()
    data["points"] = point_data if point_data is not None else {
        k: {"grid_point": d.point(b, a), "beta": b, "alpha": a} for k, (b, a) in (points or {}).items()}
    data.update(extra or {})
    js.write_text(json.dumps(data, indent=1))
    return png, js


def section34_network_dict(beta3: float | None = 1.0, alpha3: float | None = 1.0, *, n_vehicles: int = 41,
                           alpha2: float = 0.0, beta2: float = 1.0, sigma: float = 0.2, h_star: float = 25.0,
                           profile: dict | None = None, initial_gap: float | None = None,
                           initial_speed: float | None = None, length: float = 4.5) -> dict:
    """The network of §3.4 / Fig. 3.1 as a scenario mapping (parse it with ``parse_network``).

    Every vehicle has the human link (alpha, beta, xi) = (0.3, 0.5, 0.5 s) to its predecessor; every even
    vehicle 2k is CCC with links to 2k-2 (alpha2, beta2) and 2k-3 (alpha3, beta3), delay sigma = 0.2 s
    (3.24 ff.). ``beta3=None`` gives the benchmark without communication (odd and even vehicles human).
    Range policy v_max = 30, h_st = 5, h_go = 35 m, so V(25) = 22.5 m/s.
    """
    comm = beta3 is not None
    vehicles = [{"kind": "head", "length": length, "broadcasts": comm,
                 "profile": profile or {"kind": "constant", "speed": 22.5}}]
    for i in range(1, n_vehicles):
        links = [{"from": i - 1, "alpha": 0.3, "beta": 0.5, "delay": 0.5}]
        ccc = comm and i % 2 == 0
        if ccc:
            links.append({"from": i - 2, "alpha": float(alpha2), "beta": float(beta2), "delay": float(sigma)})
            if i >= 3:
                links.append({"from": i - 3, "alpha": float(alpha3), "beta": float(beta3), "delay": float(sigma)})
        veh = {"kind": "ccc" if ccc else "human", "length": length, "broadcasts": comm, "links": links}
        if initial_gap is not None:
            veh["initial_gap"] = float(initial_gap)
        if initial_speed is not None:
            veh["initial_speed"] = float(initial_speed)
        vehicles.append(veh)
    return {"range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0}, "h_star": float(h_star),
            "vehicles": vehicles}
