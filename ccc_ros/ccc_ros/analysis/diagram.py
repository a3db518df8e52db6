"""Stability diagrams in the (beta, alpha) plane of chosen links (Fig. 2.6 style) and their JSON form.

For every grid point the varied links (e.g. all links of length K of the CCC vehicles) get the gains
(alpha, beta); then

- plant stability (Theorem 3, 2.31): fixed followers once by the spectral method, followers owning a
  varied link by the argument principle on d_i(j w) (:func:`~.roots.rhp_root_count`), with the spectral
  method where the phase sampling is not conclusive;
- string stability (Theorem 4, 2.33): the sign of :func:`~.string_stability.string_field`, and only where
  the network is plant stable;
- boundaries: exact plant D-subdivision curves (2.34)-(2.35) for any network, the zero level set of the
  string field (2.36)-(2.37), and the closed forms (2.50)-(2.62) when the network is a motif M1 / Mn.

The boundaries also decide where the tests run: the verdicts are constant inside each region the curves
cut out (:mod:`.regions`), so only the nodes next to a curve and a coarse lattice of samples are evaluated.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm import tqdm

from .dsubdivision import Curve, detect_motif, motif_boundaries, plant_boundaries, trace_string_boundaries
from .linear_network import LinearNetwork
from .regions import curve_band, fill_regions, sign_change_band
from .repetitive import theorem6_field
from .roots import STABILITY_TOL, axis_grid, plant_stability, rhp_root_count, spectral_roots
from .string_stability import W_MIN, gain_bound_frequency, string_field
from .transfer import low_frequency_curvature

PLANT_COLOR, STRING_COLOR = "#d9d9d9", "#808080"


@dataclass
class Diagram:
    """A stability diagram: grids, masks (rows = alpha, columns = beta), boundary curves.

    ``string_field`` and ``omega_cr`` are exact at the nodes next to a boundary curve and at the region
    samples; the other nodes of a region carry one sample's values (same sign), unless the diagram was
    computed with ``field_everywhere``.
    """

    beta: np.ndarray
    alpha: np.ndarray
    plant_stable: np.ndarray
    string_stable: np.ndarray
    string_field: np.ndarray
    omega_cr: np.ndarray
    curves: list[Curve]
    links: list[tuple[int, int]]
    motif: str | None = None
    theorem6_stable: np.ndarray | None = None
    fallback_points: int = 0
    meta: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        """The diagram.json content: grids, boolean masks, curves as point lists."""
        out = {"axes": {"x": "beta", "y": "alpha"}, "links": [list(map(int, lk)) for lk in self.links],
               "motif": self.motif, "beta": self.beta.round(12).tolist(), "alpha": self.alpha.round(12).tolist(),
               "plant_stable": self.plant_stable.tolist(), "string_stable": self.string_stable.tolist(),
               "curves": [c.as_dict() for c in self.curves], "meta": self.meta,
               "fallback_points": self.fallback_points}
        if self.theorem6_stable is not None:
            out["theorem6_stable"] = self.theorem6_stable.tolist()
        return out


def _grid_bound_network(lin: LinearNetwork, rows, beta_lim, alpha_lim) -> LinearNetwork:
    a = max(abs(alpha_lim[0]), abs(alpha_lim[1]))
    b = max(abs(beta_lim[0]), abs(beta_lim[1]))
    return lin.take([0]).with_gains(rows, a, b)


def compute_diagram(lin: LinearNetwork, rows, beta_lim=(-1.0, 2.5), alpha_lim=(-1.5, 2.5), points=(200, 200),
                    omega_points: int = 300, axis_points: int = 300, progress: bool = False,
                    theorem6: bool = False, chunk: int = 150_000, trace: bool | None = None,
                    trace_omega=None, field_everywhere: bool = False) -> Diagram:
    """Masks and boundaries in the (beta, alpha) plane of the links ``rows`` (all get the same gains).

    The verdicts change only across boundary curves (:mod:`.regions`): the plant test runs at the nodes next
    to a follower's exact D-curves (2.34)-(2.35) and at a coarse lattice, the string field next to the plant
    curves, the closed-form string boundaries of a motif (2.50)-(2.62) and the sign changes of c2 (2.37);
    each region cut out by the curves takes the verdict of its samples. Where no exact curves exist (a
    follower with two varied links; the string field of a network that is not a motif) every node is
    evaluated.

    Args:
        lin: the network (gains of the other links fixed at design point 0).
        rows: link rows to vary (e.g. ``lin.ccc_links(K)``).
        beta_lim, alpha_lim: plotting box; points: (n_beta, n_alpha).
        omega_points: frequencies of the string scan (log-spaced, W_MIN*10 .. the gain bound).
        axis_points: frequencies of the argument-principle plant test.
        progress: tqdm progress bar on stderr.
        theorem6: also evaluate Theorem 6 (2.42) for the tail's link pattern (repetitive chains).
        trace: trace every w_cr branch of the string boundary numerically (2.36) (default: only when the
            network is not a motif with closed forms); trace_omega: its frequencies (default 0.02..8, 240).
        field_everywhere: evaluate the string field at every node (``Diagram.string_field`` exact
            everywhere, e.g. for its minimum); otherwise nodes inside a region carry its sample's value.
    """
    rows = np.atleast_1d(rows)
    base = lin.take([0])
    nb, na = points
    beta = np.linspace(*beta_lim, nb)
    alpha = np.linspace(*alpha_lim, na)
    Bg, Ag = np.meshgrid(beta, alpha)
    Bf, Af = Bg.ravel(), Ag.ravel()
    varied = sorted(set(base.follower[rows].tolist()))
    vset = set(rows.tolist())
    signature = {i: tuple((int(base.span[r]), float(base.alpha[r, 0]), float(base.beta[r, 0]), float(base.delay[r]),
                           float(base.vprime[r]), r in vset) for r in base.links_of(i)) for i in varied}
    fixed_ok = True
    fixed_plant = plant_stability(base)
    for i, rs in fixed_plant.roots.items():
        if i not in varied and rs[0].real >= -STABILITY_TOL:
            fixed_ok = False
    bound = _grid_bound_network(base, rows, beta_lim, alpha_lim)
    omega = np.geomspace(W_MIN * 10, gain_bound_frequency(bound), omega_points)
    w_axis = axis_grid(bound, axis_points)
    step = max(1, chunk // max(omega_points, axis_points))
    bar = tqdm(total=Bf.size * (len(set(signature.values())) + 1), desc="diagram", unit="point",
               disable=not progress)

    def chunked(idx: np.ndarray, fn) -> np.ndarray:
        out = [fn(idx[a:a + step]) for a in range(0, len(idx), step)]
        bar.update(len(idx))
        return np.concatenate(out) if out else np.zeros((0,))

    # exact plant D-curves (2.34)-(2.35) per varied link; their w range covers every crossing in the box
    # (w^2 <= K w + F there, below the gain bound)
    plant_omega = np.linspace(1e-3, max(40.0, omega[-1]), 2000)
    own_curves = {int(r): plant_boundaries(base, [r], plant_omega, beta_lim, alpha_lim) for r in rows.tolist()}
    motif = detect_motif(base, rows)
    closed = [] if motif is None else motif_boundaries(motif, np.linspace(1e-4, max(40.0, omega[-1]), 2000),
                                                       beta_lim, alpha_lim)
    fallback = 0
    plant = np.full(Bf.size, fixed_ok)
    done: dict[tuple, np.ndarray] = {}
    for i in varied:
        key = signature[i]
        if key not in done:
            mine = [r for r in rows.tolist() if base.follower[r] == i]

            def stable_at(idx, i=i):
                nonlocal fallback
                st, nfb = vehicle_stable_mask(base.with_gains(rows, Af[idx], Bf[idx]), i, w_axis,
                                              np.full(len(idx), fixed_ok))
                fallback += nfb
                return st

            if len(mine) == 1:
                band = curve_band(own_curves[mine[0]], beta, alpha)
                done[key], _ = fill_regions(band, lambda idx: chunked(idx, stable_at), lambda v: v)
            else:  # two varied links of one follower: its D-set is not the curves of one link
                done[key] = chunked(np.arange(Bf.size), stable_at)
        plant &= done[key]
    plant_curves = [c for r in rows.tolist() for c in own_curves[int(r)]]

    def field_at(idx):
        f, w = string_field(base.with_gains(rows, Af[idx], Bf[idx]), omega)
        return np.column_stack([f, w])

    if motif is not None and not field_everywhere:
        c2 = low_frequency_curvature(base.with_gains(rows, Af, Bf)).reshape(na, nb)
        band = curve_band(plant_curves + [c for c in closed if c.kind == "string"], beta, alpha)
        band |= sign_change_band(c2)
        fw, _ = fill_regions(band, lambda idx: chunked(idx, field_at), lambda v: v[:, 0] < 0)
    else:
        fw = chunked(np.arange(Bf.size), field_at)
    bar.close()
    sfield, wcr = fw[:, 0], fw[:, 1]
    t6 = None
    if theorem6:
        w6 = np.geomspace(W_MIN, omega[-1] * 2, omega_points)
        f6 = np.concatenate([theorem6_field(base.with_gains(rows, Af[a:a + step], Bf[a:a + step]), w6)[0]
                             for a in range(0, Bf.size, step)])
        t6 = plant & (f6 < 0)
    shape = (na, nb)
    plant = plant.reshape(shape)
    sfield = sfield.reshape(shape)
    string = plant & (sfield < 0)
    curves = plant_curves + string_contours(beta, alpha, sfield, wcr.reshape(shape))
    if trace if trace is not None else motif is None:
        w_tr = np.linspace(0.02, 8.0, 240) if trace_omega is None else np.asarray(trace_omega)
        curves += trace_string_boundaries(base, rows, beta_lim, alpha_lim, w_tr)
    curves += closed
    curves = [clip_curve(c, beta_lim, alpha_lim) for c in curves]
    curves = [c for c in curves if np.isfinite(c.beta).any()]
    meta = {"omega_scan": [float(omega[0]), float(omega[-1]), int(omega_points)],
            "axis_scan": [float(w_axis[0]), float(w_axis[-1]), int(axis_points)]}
    if motif is not None:
        meta["motif_parameters"] = motif.__dict__
    return Diagram(beta=beta, alpha=alpha, plant_stable=plant, string_stable=string, string_field=sfield,
                   omega_cr=wcr.reshape(shape), curves=curves,
                   links=[(int(base.follower[r]), int(base.source[r])) for r in rows],
                   motif=None if motif is None else f"M{motif.n}",
                   theorem6_stable=None if t6 is None else t6.reshape(shape), fallback_points=fallback, meta=meta)


def _axis_values(lg: LinearNetwork, i: int, w: np.ndarray, points=None) -> np.ndarray:
    """d_i(j w) (2.31) at design points ``points``: w (W,) for all points alike, or (k, m) per point."""
    lr = lg.links_of(i)
    s = 1j * np.asarray(w, dtype=float)
    kap, phi = lg.kappa[lr], lg.phi[lr]
    if points is not None:
        kap, phi = kap[:, points], phi[:, points]
    if s.ndim == 1:
        E = np.exp(-np.outer(lg.delay[lr], s))[:, None, :]
    else:
        E = np.exp(-lg.delay[lr][:, None, None] * s)
    sE = s * E
    return s ** 2 + (kap[:, :, None] * sE + phi[:, :, None] * E).sum(axis=0)


def _interval_phase(values, points: np.ndarray, lo: np.ndarray, hi: np.ndarray, max_step: float,
                    factor: int, levels: int) -> tuple[np.ndarray, np.ndarray]:
    """Change of arg d(j w) over [lo, hi] for each (point, interval), sampled ``factor`` times and, where a
    sub-step is still larger than ``max_step``, again inside that sub-interval (``levels`` deep)."""
    t = np.linspace(0.0, 1.0, factor + 1)
    W = lo[:, None] + (hi - lo)[:, None] * t
    d = values(W, points)
    with np.errstate(divide="ignore", invalid="ignore"):
        sub = np.angle(d[:, 1:] / d[:, :-1])
    ok = np.abs(sub) < max_step  # NaN (a zero on the axis) is not ok
    if levels > 1 and not ok.all():
        q, r = np.nonzero(~ok)
        sub[q, r], ok[q, r] = _interval_phase(values, points[q], W[q, r], W[q, r + 1], max_step, factor, levels - 1)
    return sub.sum(axis=1), ok.all(axis=1)


def refined_root_count(lg: LinearNetwork, i: int, w_axis: np.ndarray, points: np.ndarray,
                       max_step: float = np.pi / 3, factor: int = 64, levels: int = 2) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~.roots.rhp_root_count` of d_i (2.31) at ``points``, with the axis sampled ``factor`` times
    finer (and ``factor`` times again) only inside the steps of ``w_axis`` where the phase moves more than
    ``max_step``: a root close to the axis turns the phase by about pi over a frequency band as narrow as
    its distance, and only there. Returns (count, reliable) like rhp_root_count."""
    d = _axis_values(lg, i, w_axis, points)
    with np.errstate(divide="ignore", invalid="ignore"):
        steps = np.angle(d[:, 1:] / d[:, :-1])
    ok = np.abs(steps) < max_step
    p, j = np.nonzero(~ok)
    if p.size:
        steps[p, j], ok[p, j] = _interval_phase(lambda W, pts: _axis_values(lg, i, W, pts), points[p],
                                                w_axis[j], w_axis[j + 1], max_step, factor, levels)
    total = steps.sum(axis=1)
    finite = np.isfinite(total)
    count = np.where(finite, np.rint(1.0 - np.where(finite, total, 0.0) / np.pi), 1).astype(int)
    reliable = ok.all(axis=1) & finite & (np.abs(np.angle(-d[:, -1])) < np.pi / 2)
    return count, reliable


def vehicle_stable_mask(lg: LinearNetwork, i: int, w_axis: np.ndarray, todo: np.ndarray) -> tuple[np.ndarray, int]:
    """Plant stability of follower i at every design point (2.31): argument principle on w_axis, then
    with the axis refined where the phase moves fast (:func:`refined_root_count`), then the spectral method
    where the phase sampling is still not conclusive."""
    count, reliable = rhp_root_count(_axis_values(lg, i, w_axis))
    stable = (count == 0) & reliable
    bad = np.flatnonzero(~reliable & todo)
    fallback = 0
    if bad.size:
        c2, r2 = refined_root_count(lg, i, w_axis, bad)
        stable[bad] = (c2 == 0) & r2
        bad = bad[~r2]
        lr = lg.links_of(i)
        for p in bad:
            fallback += 1
            r = spectral_roots(lg.kappa[lr, p], lg.phi[lr, p], lg.delay[lr], N=24, count=2)
            stable[p] = r[0].real < -STABILITY_TOL
    return stable, fallback


def string_contours(beta, alpha, sfield, wcr) -> list[Curve]:
    """Zero level set of the string field (2.36)-(2.37) as curves, with w_cr interpolated at the points."""
    import contourpy

    gen = contourpy.contour_generator(x=beta, y=alpha, z=sfield)
    out = []
    for line in gen.lines(0.0):
        if len(line) < 2:
            continue
        jb = np.clip(np.searchsorted(beta, line[:, 0]), 0, len(beta) - 1)
        ja = np.clip(np.searchsorted(alpha, line[:, 1]), 0, len(alpha) - 1)
        out.append(Curve("string", "numerical |G| = 1 (2.36)", line[:, 0], line[:, 1], wcr[ja, jb]))
    return out


def clip_curve(c: Curve, beta_lim, alpha_lim, margin: float = 0.05) -> Curve:
    """Points outside the box (with a margin) become NaN (curve breaks)."""
    wb = (beta_lim[1] - beta_lim[0]) * margin
    wa = (alpha_lim[1] - alpha_lim[0]) * margin
    inside = ((c.beta >= beta_lim[0] - wb) & (c.beta <= beta_lim[1] + wb)
              & (c.alpha >= alpha_lim[0] - wa) & (c.alpha <= alpha_lim[1] + wa))
    beta = np.where(inside, c.beta, np.nan)
    alpha = np.where(inside, c.alpha, np.nan)
    jump = np.hypot(np.diff(beta) / (beta_lim[1] - beta_lim[0]), np.diff(alpha) / (alpha_lim[1] - alpha_lim[0]))
    cut = np.flatnonzero(jump > 0.03) + 1  # branch switches / poles (after adaptive sampling): do not join
    beta[cut] = np.nan
    alpha[cut] = np.nan
    return Curve(c.kind, c.label, beta, alpha, c.omega)


def draw_diagram(ax, d: Diagram, title: str | None = None, closed_form_only: bool = False,
                 marks: dict[str, tuple[float, float]] | None = None) -> None:
    """Draw the diagram on a matplotlib axis like Fig. 2.6(a): plant-stable light grey, string-stable dark
    grey, plant boundaries red, string boundaries blue (closed forms solid, numerical ones dashed), the
    Theorem 6 domain (if computed) cyan; ``marks`` = {label: (beta, alpha)} points."""
    from matplotlib.colors import ListedColormap

    level = d.plant_stable.astype(int) + d.string_stable.astype(int)
    ax.pcolormesh(d.beta, d.alpha, level, cmap=ListedColormap(["white", PLANT_COLOR, STRING_COLOR]),
                  vmin=0, vmax=2, shading="nearest", rasterized=True)
    if d.theorem6_stable is not None and d.theorem6_stable.any():
        ax.contour(d.beta, d.alpha, d.theorem6_stable.astype(float), levels=[0.5], colors="c", linewidths=1.2)
    has_closed = any("(2.5" in c.label or "(2.6" in c.label for c in d.curves)
    for c in d.curves:
        numerical = c.label.startswith("numerical") or c.label.startswith("vehicle")
        if closed_form_only and numerical and has_closed:
            continue
        color = "r" if c.kind == "plant" else "b"
        style = "--" if numerical and has_closed else "-"
        ax.plot(c.beta, c.alpha, style, color=color, lw=1.0 if style == "-" else 0.8)
    for label, (b, a) in (marks or {}).items():
        ax.plot([b], [a], "k+", ms=8)
        ax.annotate(label, (b, a), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlim(d.beta[0], d.beta[-1])
    ax.set_ylim(d.alpha[0], d.alpha[-1])
    (i, j) = d.links[0]
    ax.set_xlabel(f"beta (links of length {i - j}) [1/s]")
    ax.set_ylabel(f"alpha (links of length {i - j}) [1/s]")
    ax.set_title(title or (d.motif or "network") + f": links {d.links}", fontsize=9)


def plot_diagram(d: Diagram, path, title: str | None = None, closed_form_only: bool = False,
                 marks: dict[str, tuple[float, float]] | None = None) -> None:
    """Write the Fig. 2.6(a)-style figure of :func:`draw_diagram` to ``path`` (Agg backend)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.2, 4.4))
    draw_diagram(ax, d, title, closed_form_only, marks)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def write_diagram(d: Diagram, out_dir, title: str | None = None) -> tuple[Path, Path]:
    """Write DIR/diagram.png and DIR/diagram.json."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    png, js = out / "diagram.png", out / "diagram.json"
    plot_diagram(d, png, title)
    js.write_text(json.dumps(d.as_dict()))
    return png, js
