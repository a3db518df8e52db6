"""Masks of a (beta, alpha) grid from few evaluations: the D-subdivision argument (2.34)-(2.37).

The number of right-half-plane roots of d_i(s) changes only where a root crosses the imaginary axis, i.e. on
the D-curves d_i(j W) = 0 (2.34)-(2.35); likewise the sign of the string field changes only where
sup_w |G(j w)| passes 1: on the curves |G| = 1, d|G|/dw = 0 (2.36), on c2 = 0 (2.37) and where G has a
pole on the axis (a plant D-curve). So inside each connected region of the grid that no such curve cuts
the verdict is one value, and only the nodes next to a curve need their own evaluation.

:func:`curve_band` marks the nodes of every grid cell a curve passes through (a curve crossing the edge
between two nodes always marks one of them, so no 4-connected path of unmarked nodes crosses a curve);
:func:`fill_regions` evaluates those nodes and a coarse lattice of samples, labels the unmarked regions
(``scipy.ndimage.label``) and gives each region the common value of its samples. A region whose samples
disagree (a curve the caller did not know of), or that holds no sample, is evaluated node by node.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
from scipy import ndimage

from .dsubdivision import Curve


def curve_band(curves: list[Curve], beta: np.ndarray, alpha: np.ndarray, subdivide: int = 4) -> np.ndarray:
    """Nodes (rows = alpha, columns = beta) of the cells the polylines of ``curves`` pass through.

    Consecutive finite points are joined by straight segments (the curves are sampled adaptively to a
    fraction of a cell, :func:`~.dsubdivision.sample_adaptive`), clipped to the grid plus one cell and
    sampled ``subdivide`` times per cell; the four corners of each sample's cell are marked.
    """
    nb, na = len(beta), len(alpha)
    if nb < 2 or na < 2:  # a line of nodes has no cells: every node is next to whatever crosses it
        return np.ones((na, nb), dtype=bool)
    hb, ha = beta[1] - beta[0], alpha[1] - alpha[0]
    band = np.zeros((na, nb), dtype=bool)
    for c in curves:
        x = (np.asarray(c.beta, dtype=float) - beta[0]) / hb
        y = (np.asarray(c.alpha, dtype=float) - alpha[0]) / ha
        if len(x) == 1 and np.isfinite(x[0]) and np.isfinite(y[0]):
            x, y = np.r_[x, x], np.r_[y, y]
        ok = np.isfinite(x[:-1]) & np.isfinite(y[:-1]) & np.isfinite(x[1:]) & np.isfinite(y[1:])
        x0, y0, x1, y1 = x[:-1][ok], y[:-1][ok], x[1:][ok], y[1:][ok]
        x0, y0, x1, y1 = _clip_segments(x0, y0, x1, y1, (-1.0, nb), (-1.0, na))
        if not x0.size:
            continue
        k = np.ceil(np.hypot(x1 - x0, y1 - y0) * subdivide).astype(int) + 1
        seg = np.repeat(np.arange(len(k)), k)
        t = (np.arange(k.sum()) - np.repeat(np.cumsum(k) - k, k)) / np.maximum(np.repeat(k - 1, k), 1)
        px = x0[seg] + t * (x1 - x0)[seg]
        py = y0[seg] + t * (y1 - y0)[seg]
        ix, iy = np.floor(px).astype(int), np.floor(py).astype(int)
        for dy in (0, 1):
            for dx in (0, 1):
                jx, jy = ix + dx, iy + dy
                inside = (jx >= 0) & (jx < nb) & (jy >= 0) & (jy < na)
                band[jy[inside], jx[inside]] = True
    return band


def _clip_segments(x0, y0, x1, y1, xlim, ylim):
    """Liang-Barsky clipping of segments to the box xlim x ylim; segments outside are dropped."""
    dx, dy = x1 - x0, y1 - y0
    t0, t1 = np.zeros_like(x0), np.ones_like(x0)
    keep = np.ones(len(x0), dtype=bool)
    for p, q in ((-dx, x0 - xlim[0]), (dx, xlim[1] - x0), (-dy, y0 - ylim[0]), (dy, ylim[1] - y0)):
        parallel = p == 0
        keep &= ~(parallel & (q < 0))
        with np.errstate(divide="ignore", invalid="ignore"):
            r = np.where(parallel, 0.0, q / np.where(parallel, 1.0, p))
        t0 = np.where(~parallel & (p < 0), np.maximum(t0, r), t0)
        t1 = np.where(~parallel & (p > 0), np.minimum(t1, r), t1)
    keep &= t0 <= t1
    x0, y0, dx, dy, t0, t1 = x0[keep], y0[keep], dx[keep], dy[keep], t0[keep], t1[keep]
    return x0 + t0 * dx, y0 + t0 * dy, x0 + t1 * dx, y0 + t1 * dy


def sign_change_band(z: np.ndarray) -> np.ndarray:
    """Nodes of a grid field z whose sign differs from a 4-neighbour's (both are marked): the cells its
    zero level set passes through, for a field cheap enough to evaluate everywhere (c2 of 2.37)."""
    neg = z < 0
    band = np.zeros(z.shape, dtype=bool)
    dv = neg[1:] != neg[:-1]
    dh = neg[:, 1:] != neg[:, :-1]
    band[1:] |= dv
    band[:-1] |= dv
    band[:, 1:] |= dh
    band[:, :-1] |= dh
    return band


def fill_regions(band: np.ndarray, evaluate: Callable[[np.ndarray], np.ndarray],
                 key: Callable[[np.ndarray], np.ndarray], step: int = 8) -> tuple[np.ndarray, np.ndarray]:
    """Values at every node from evaluations at the band, a coarse lattice and doubtful regions only.

    Args:
        band: nodes next to a curve where the verdict may change (:func:`curve_band`).
        evaluate: flat node indices (k,) -> values (k, ...) (e.g. stable flags, or field and w_cr).
        key: values -> the verdict (k,) that is constant within a region (bool).
        step: spacing of the coarse lattice of samples (also its last row and column).

    Returns:
        (values (n_nodes, ...) with the region's sample value at unevaluated nodes, evaluated mask (n_nodes,)).
    """
    shape = band.shape
    lattice = np.zeros(shape, dtype=bool)
    rows = np.unique(np.r_[np.arange(0, shape[0], step), shape[0] - 1])
    cols = np.unique(np.r_[np.arange(0, shape[1], step), shape[1] - 1])
    lattice[np.ix_(rows, cols)] = True
    labels, n = ndimage.label(~band)
    lab = labels.ravel()
    done = (band | lattice).ravel()
    idx = np.flatnonzero(done)
    first = evaluate(idx)
    values = np.zeros((band.size,) + first.shape[1:], dtype=first.dtype)
    values[idx] = first
    k = key(first).astype(int)
    inside = lab[idx] > 0
    count = np.bincount(lab[idx][inside], minlength=n + 1)
    hits = np.bincount(lab[idx][inside], weights=k[inside], minlength=n + 1)
    agreed = (count > 0) & ((hits == 0) | (hits == count))
    agreed[0] = True  # label 0 is the band itself, evaluated already
    doubt = np.flatnonzero(~agreed[lab] & ~done)
    if doubt.size:
        values[doubt] = evaluate(doubt)
        done[doubt] = True
    # the sample of each agreed region stands for its unevaluated nodes
    sample = np.zeros(n + 1, dtype=int)
    sample[lab[idx][inside]] = idx[inside]
    rest = np.flatnonzero(~done)
    values[rest] = values[sample[lab[rest]]]
    return values, done
