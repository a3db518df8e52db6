"""Link transfer functions (2.22)-(2.23) and the head-to-tail transfer function (2.21), (2.25)-(2.27).

Three ways to the HTTF G_n,0(s):

- :func:`httf` — the forward recursion G_i,0 = sum_j T_i,j G_j,0 with G_0,0 = 1 (2.21), linear in the
  number of links, vectorised over frequencies and over a grid of gains; optionally with dG/ds;
- :func:`httf_permanent` — perm of the modified coupling matrix (2.26)-(2.27) by Ryser's formula;
- :func:`httf_matrix_series` — the [n, 0] entry of sum_{k=1}^n T^k (2.25).

All functions take complex Laplace variables ``s`` (any shape is flattened to S values) and return arrays
of shape (G, S) (G design points of the :class:`~ccc_ros.analysis.linear_network.LinearNetwork`).
"""
from __future__ import annotations

from itertools import product

import numpy as np

from .linear_network import LinearNetwork

_CHUNK = 250_000  # complex entries per block of link transfer functions (smaller blocks cost more in calls)


def _s(s) -> np.ndarray:
    return np.atleast_1d(np.asarray(s, dtype=complex)).ravel()


def link_numerators(lin: LinearNetwork, s) -> np.ndarray:
    """Numerators (beta_ij s + phi_ij) e^{-s xi_ij} of (2.23), shape (L, G, S)."""
    s = _s(s)
    return (lin.beta[:, :, None] * s + lin.phi[:, :, None]) * np.exp(-np.outer(lin.delay, s))[:, None, :]


def characteristic_functions(lin: LinearNetwork, s) -> np.ndarray:
    """Denominators d_i(s) = s^2 + sum_k (kappa_ik s + phi_ik) e^{-s xi_ik} of (2.23), shape (n+1, G, S).

    Row 0 (the head, no dynamics of its own) is 1. The characteristic function of the whole forward-looking
    network is the product of the rows (the system (2.18) is block lower triangular), so plant stability
    (Theorem 3) is the stability of every row.
    """
    s = _s(s)
    terms = (lin.kappa[:, :, None] * s + lin.phi[:, :, None]) * np.exp(-np.outer(lin.delay, s))[:, None, :]
    d = np.ones((lin.n_vehicles, lin.grid_size, len(s)), dtype=complex)
    d[1:] = s ** 2
    np.add.at(d, lin.follower, terms)
    return d


def link_transfer_functions(lin: LinearNetwork, s) -> np.ndarray:
    """T_i,j(s) of (2.23) for every link, shape (L, G, S)."""
    return link_numerators(lin, s) / characteristic_functions(lin, s)[lin.follower]


def _row_ids(X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Equal rows of X get equal ids (numbered in order of first occurrence); returns (ids, first row of each)."""
    order = np.lexsort(X.T[::-1]) if X.shape[1] else np.arange(len(X))
    Xs = X[order]
    new = np.ones(len(X), dtype=bool)
    new[1:] = (Xs[1:] != Xs[:-1]).any(axis=1)
    sorted_id = np.cumsum(new) - 1
    ids = np.empty(len(X), dtype=int)
    ids[order] = sorted_id
    first = np.full(int(sorted_id[-1]) + 1 if len(X) else 0, len(X), dtype=int)
    np.minimum.at(first, ids, np.arange(len(X)))
    rank = np.empty(len(first), dtype=int)
    rank[np.argsort(first, kind="stable")] = np.arange(len(first))
    return rank[ids], np.sort(first)


def _vehicle_types(lin: LinearNetwork, starts: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Group followers with identical link parameters (their T_i,j are equal): type per vehicle (numbered
    along the chain), the first vehicle of each type."""
    row_id, _ = _row_ids(np.concatenate([lin.beta, lin.phi, lin.kappa, lin.delay[:, None]], axis=1))
    sizes = np.diff(starts)[1:]
    width = int(sizes.max())
    keys = np.full((lin.n_vehicles - 1, width + 1), -1, dtype=int)
    keys[:, 0] = sizes
    k = np.arange(width)
    take = k < sizes[:, None]
    keys[:, 1:][take] = row_id[(starts[1:-1, None] + k)[take]]
    ids, first = _row_ids(keys)
    vtype = np.r_[-1, ids]
    return vtype, (first + 1).tolist()


def _delay_combination(c_s: np.ndarray, c_1: np.ndarray, u: np.ndarray, Zf: np.ndarray) -> np.ndarray:
    """(c_s s + c_1) e^{-s xi_u} for link rows with real coefficients c_s, c_1 (R, G) and delay classes u (R,),
    as one real product (einsum) per delay class: the rows (c_s, c_1) times the basis (s e^{-s xi}, e^{-s xi})
    whose complex entries are viewed as (re, im) pairs (real coefficients act on both alike). Shape (R, G, S)."""
    R, G = c_s.shape
    out = np.empty((R, G, Zf.shape[-1] // 2), dtype=complex)
    of = out.view(float)
    for k in np.unique(u).tolist():
        sel = np.flatnonzero(u == k)
        A = np.stack([c_s[sel], c_1[sel]], axis=-1).reshape(len(sel) * G, 2)
        # einsum, not matmul: a product this thin gains nothing from BLAS threads, which stall on a loaded machine
        of[sel] = np.einsum("gk,kx->gx", A, Zf[k]).reshape(len(sel), G, -1)
    return out


def _denominators(kap: np.ndarray, phi: np.ndarray, u: np.ndarray, Zf: np.ndarray) -> np.ndarray:
    """sum_k (kappa_ik s + phi_ik) e^{-s xi_ik} of d_i (2.23) for vehicles with m links each: kap, phi (V, m, G),
    u (V, m). Links of one delay class are first added per vehicle (one e^{-s xi} each), unless the block has
    more delay classes than links per vehicle (then link by link). Shape (V, G, S)."""
    V, m, G = kap.shape
    classes, col = np.unique(u, return_inverse=True)
    col = col.reshape(V, m)
    if len(classes) > m:
        return _delay_combination(kap.reshape(V * m, G), phi.reshape(V * m, G), u.ravel(), Zf) \
            .reshape(V, m, G, -1).sum(axis=1)
    C = np.zeros((V, G, 2 * len(classes)))
    veh = np.arange(V)
    for q in range(m):  # one link per vehicle and q: no repeated index
        C[veh, :, 2 * col[:, q]] += kap[:, q]
        C[veh, :, 2 * col[:, q] + 1] += phi[:, q]
    out = np.empty((V, G, Zf.shape[-1] // 2), dtype=complex)
    np.einsum("gk,kx->gx", C.reshape(V * G, -1), Zf[classes].reshape(2 * len(classes), -1),
              out=out.view(float).reshape(V * G, -1))
    return out


def _type_tfs(lin: LinearNetwork, s: np.ndarray, starts: np.ndarray, reps: np.ndarray, types: list[int],
              derivative: bool) -> dict[int, tuple]:
    """For the vehicle types ``types`` (all with the same number m of links; ``reps`` their first vehicles):
    the numerators (beta_ij s + phi_ij) e^{-s xi_ij} of (2.23), shape (m, G, S), and 1/d_i (G, S) (the
    recursion divides once per vehicle); with ``derivative``, T_i,j (2.23) and dT/ds instead."""
    tb = np.asarray(types, dtype=int)
    first = reps[tb]
    m = int(starts[first[0] + 1] - starts[first[0]])
    R = starts[first][:, None] + np.arange(m)  # (types, m) link rows
    rows = R.ravel()
    ud, inv = np.unique(lin.delay[rows], return_inverse=True)
    u = inv.reshape(R.shape)
    E_u = np.exp(-np.outer(ud, s))
    Zf = np.ascontiguousarray(np.stack([s * E_u, E_u], axis=1)).view(float)  # (U, 2, 2S)
    alpha, beta = lin.alpha[rows], lin.beta[rows]
    phi = alpha * (lin.vprime[rows] / (lin.follower[rows] - lin.source[rows]))[:, None]  # (2.20) for these rows
    num = _delay_combination(beta, phi, u.ravel(), Zf)
    num = num.reshape(len(tb), m, *num.shape[1:])
    dv = _denominators((alpha + beta).reshape(len(tb), m, -1), phi.reshape(len(tb), m, -1), u, Zf)
    dv += s ** 2
    if not derivative:
        inv_dv = 1.0 / dv
        return {t: (num[q], inv_dv[q]) for q, t in enumerate(tb.tolist())}
    xi = lin.delay[R][:, :, None, None]
    E = E_u[u][:, :, None, :]
    b, p, k = (x[R][:, :, :, None] for x in (lin.beta, lin.phi, lin.kappa))
    T = num / dv[:, None]
    dnum = (b - xi * (b * s + p)) * E
    dd = 2 * s + ((k - xi * (k * s + p)) * E).sum(axis=1)
    dT = (dnum - T * dd[:, None]) / dv[:, None]
    return {t: (T[q], dT[q]) for q, t in enumerate(tb.tolist())}


class _LazyTypeTFs:
    """Link transfer functions of each vehicle type, computed in blocks of about _CHUNK entries of types
    met next along the chain and dropped after the type's last vehicle: memory stays bounded and blocks stay
    cache-sized however many vehicles differ."""

    def __init__(self, lin: LinearNetwork, s: np.ndarray, starts: np.ndarray, vtype: np.ndarray, reps: list[int],
                 derivative: bool):
        self.args = (lin, s, starts, np.asarray(reps, dtype=int))
        self.derivative = derivative
        self.size = (starts[np.asarray(reps) + 1] - starts[np.asarray(reps)]).tolist()
        self.budget = _CHUNK // (lin.grid_size * len(s))
        last = np.zeros(len(reps), dtype=int)
        np.maximum.at(last, vtype[1:], np.arange(1, lin.n_vehicles))
        self.release: dict[int, list[int]] = {}
        for t, v in enumerate(last.tolist()):
            self.release.setdefault(v, []).append(t)
        self.cache: dict[int, tuple] = {}
        self.done = 0

    def __getitem__(self, t: int):
        if t not in self.cache:
            m = self.size[t]
            block, u = [t], t + 1
            while u < len(self.size) and self.size[u] == m and u not in self.cache and \
                    (len(block) + 1) * m <= max(self.budget, m):
                block.append(u)
                u += 1
            self.cache.update(_type_tfs(*self.args, block, self.derivative))
        return self.cache[t]

    def passed(self, v: int) -> None:
        """Vehicles up to v are done: drop the types whose last vehicle that was."""
        while self.done < v:
            self.done += 1
            for t in self.release.get(self.done, ()):
                self.cache.pop(t, None)


def _runs(lin: LinearNetwork, vtype: np.ndarray, starts: np.ndarray, keep: set, last_use: np.ndarray,
          min_length: int = 8) -> dict[int, tuple[int, int]]:
    """Runs of consecutive identical vehicles (same links, same spans) that :func:`httf` can jump over:
    first vehicle -> (last vehicle, window m = longest span). The run ends at a vehicle to return, and only
    its last m vehicles may be sources of vehicles after it (the others are never materialised)."""
    n = lin.n_vehicles
    sizes = np.diff(starts)
    width = int(sizes[1:].max())
    k = np.arange(width)
    take = k < sizes[:, None]
    spans = np.zeros((n, width), dtype=int)
    spans[take] = lin.span[(starts[:-1, None] + k)[take]]
    same = np.zeros(n, dtype=bool)
    same[2:] = (vtype[2:] == vtype[1:-1]) & (spans[2:] == spans[1:-1]).all(axis=1)
    for j in keep:
        if 0 <= j < n - 1:
            same[j + 1] = False  # a vehicle to return ends its run
    heads = np.flatnonzero(~same[1:]) + 1
    ends = np.r_[heads[1:] - 1, n - 1]
    runs: dict[int, tuple[int, int]] = {}
    for v, e in zip(heads.tolist(), ends.tolist()):
        m = int(spans[v].max())
        if e - v + 1 >= min_length and v - m >= 0 and (e - m + 1 <= v or last_use[v:e - m + 1].max() <= e):
            runs[v] = (e, m)
    return runs


def _run_power(num: np.ndarray, inv_d: np.ndarray, offsets: tuple[int, ...], window: list[np.ndarray],
               length: int) -> np.ndarray:
    """``length`` steps of the recursion (2.21) through identical vehicles as one power of its companion
    matrix per design point and frequency: x_v = M x_(v-1), x_v = (G_v, ..., G_(v-m+1)), first row of M the
    link transfer functions T_k (2.23) by span k (the product of powers of (2.27) for a repetitive chain).
    ``window`` = (G_(v-1), ..., G_(v-m)); returns x after the run, shape (m, G, S)."""
    m = len(window)
    M = np.zeros(num.shape[1:] + (m, m), dtype=complex)
    for r, k in enumerate(offsets):
        M[..., 0, k - 1] += num[r] * inv_d
    if m > 1:
        M[..., np.arange(1, m), np.arange(m - 1)] = 1.0
    x = np.stack(window, axis=-1)[..., None]  # (G, S, m, 1)
    out = np.linalg.matrix_power(M, length) @ x
    return np.moveaxis(out[..., 0], -1, 0)


def httf(lin: LinearNetwork, s, vehicles=None, derivative: bool = False):
    """G_i,0(s) by the forward recursion (2.21) G_i,0 = sum_j T_i,j G_j,0, G_0,0 = 1.

    Link transfer functions are computed once per group of vehicles with identical links (a repetitive
    chain needs one), then the recursion costs one multiply-add per link and frequency; a run of identical
    vehicles is one power of the recursion's companion matrix (:func:`_run_power`).

    Args:
        lin: the linearised network (gains possibly over a grid of G design points).
        s: Laplace variables (S values).
        vehicles: indices to return (default: the tail only); ``"all"`` for every vehicle.
        derivative: also return dG_i,0/ds (by the same recursion on T' = (N' d - N d') / d^2).

    Returns:
        dict index -> array (G, S) (and a second dict of derivatives when ``derivative``).
    """
    s = _s(s)
    n = lin.n_vehicles
    keep = set(range(n)) if vehicles == "all" else ({lin.tail} if vehicles is None else set(vehicles))
    fol, src = lin.follower, lin.source
    last_use = np.zeros(n, dtype=int)
    np.maximum.at(last_use, src, fol)
    starts = np.searchsorted(fol, np.arange(n + 1))
    vtype, reps = _vehicle_types(lin, starts)
    tfs = _LazyTypeTFs(lin, s, starts, vtype, reps, derivative)
    one = np.ones((lin.grid_size, len(s)), dtype=complex)
    G = {0: one}
    dG = {0: np.zeros_like(one)} if derivative else None
    out = {0: one} if 0 in keep else {}
    dout = {0: dG[0]} if derivative and 0 in keep else {}
    src_all, st = src.tolist(), starts.tolist()
    src_list = [src_all[st[v]:st[v + 1]] for v in range(n)]
    runs = {} if derivative else _runs(lin, vtype, starts, keep, last_use)
    vtype_l, last = vtype.tolist(), last_use.tolist()
    zero = np.zeros_like(one)
    v = 1
    while v < n:
        if v in runs:
            e, m = runs[v]
            num, inv_d = tfs[vtype_l[v]]
            x = _run_power(num, inv_d, tuple(v - j for j in src_list[v]),
                           [G.get(v - k, zero) for k in range(1, m + 1)], e - v + 1)
            for k in range(m):
                G[e - k] = x[k]
            if e in keep:
                out[e] = G[e]
            for j in list(G):
                if last[j] <= e and j not in keep:
                    del G[j]
            tfs.passed(e)
            v = e + 1
            continue
        srcs = src_list[v]
        if derivative:
            T, dT = tfs[vtype_l[v]]
            gi = T[0] * G[srcs[0]]
            for r in range(1, len(srcs)):
                gi += T[r] * G[srcs[r]]
        else:
            num, inv_d = tfs[vtype_l[v]]
            gi = num[0] * G[srcs[0]]
            for r in range(1, len(srcs)):
                gi += num[r] * G[srcs[r]]
            gi *= inv_d
        G[v] = gi
        if derivative:
            dgi = dT[0] * G[srcs[0]] + T[0] * dG[srcs[0]]
            for r in range(1, len(srcs)):
                dgi += dT[r] * G[srcs[r]] + T[r] * dG[srcs[r]]
            dG[v] = dgi
        if v in keep:
            out[v] = gi
            if derivative:
                dout[v] = dG[v]
        for j in srcs + [v]:
            if last[j] <= v and j not in keep and j in G:
                del G[j]
                if derivative:
                    del dG[j]
        tfs.passed(v)
        v += 1
    return (out, dout) if derivative else out


def httf_tail(lin: LinearNetwork, s) -> np.ndarray:
    """G_n,0(s) of the tail by the recursion (2.21), shape (G, S)."""
    return httf(lin, s)[lin.tail]


def coupling_matrix(lin: LinearNetwork, s) -> np.ndarray:
    """The dynamic coupling matrix T(s) = [T_i,j(s)] (2.28), shape (S, n+1, n+1) (single design point)."""
    if lin.grid_size != 1:
        raise ValueError("coupling_matrix: one design point only")
    T = link_transfer_functions(lin, s)[:, 0, :]
    M = np.zeros((T.shape[1], lin.n_vehicles, lin.n_vehicles), dtype=complex)
    M[:, lin.follower, lin.source] = T.T
    return M


def modified_coupling_matrix(lin: LinearNetwork, s) -> np.ndarray:
    """T_hat = R (T + I) R^T (2.26): T + I without its first row and last column, shape (S, n, n)."""
    M = coupling_matrix(lin, s) + np.eye(lin.n_vehicles)
    return M[:, 1:, :-1]


def permanent(A: np.ndarray) -> np.ndarray:
    """perm of each matrix in a stack (..., n, n) by Ryser's formula (used for 2.27); O(2^n n^2)."""
    A = np.asarray(A)
    n = A.shape[-1]
    masks = np.array(list(product((0, 1), repeat=n))[1:], dtype=float)  # (2^n - 1, n), non-empty subsets
    sizes = masks.sum(axis=1)
    row_sums = A @ masks.T  # (..., n, 2^n - 1)
    terms = np.prod(row_sums, axis=-2) * (-1.0) ** sizes
    return (-1) ** n * terms.sum(axis=-1)


def httf_permanent(lin: LinearNetwork, s) -> np.ndarray:
    """G_n,0(s) = perm(T_hat(s)) (Theorem 2, 2.27), shape (S,) (single design point)."""
    return permanent(modified_coupling_matrix(lin, s))


def httf_matrix_series(lin: LinearNetwork, s) -> np.ndarray:
    """G_n,0(s) as the [n, 0] entry of G(s) = sum_{k=1}^n T(s)^k (2.25), shape (S,)."""
    T = coupling_matrix(lin, s)
    P = T.copy()
    total = T.copy()
    for _ in range(2, lin.n_vehicles):
        P = P @ T
        total += P
    return total[:, lin.tail, 0]


def low_frequency_series(lin: LinearNetwork, vehicles=None) -> dict[int, np.ndarray]:
    """Taylor coefficients (g0, g1, g2) of G_i,0(s) at s = 0 by the recursion (2.21) on truncated series.

    Each link: N = (beta s + phi) e^{-s xi} = phi + (beta - phi xi) s + (phi xi^2/2 - beta xi) s^2; each
    vehicle: d = sum phi + sum (kappa - phi xi) s + (1 + sum (phi xi^2/2 - kappa xi)) s^2. Returns
    dict i -> array (3, G); g0 = 1 whenever sum_j phi_ij > 0 (G_n,0(0) = 1, section 2.2).
    """
    n = lin.n_vehicles
    keep = set(range(n)) if vehicles == "all" else ({lin.tail} if vehicles is None else set(vehicles))
    phi, kap, bet = lin.phi, lin.kappa, lin.beta
    xi = lin.delay[:, None]
    N = np.stack([phi, bet - phi * xi, phi * xi ** 2 / 2 - bet * xi], axis=1)  # (L, 3, G)
    Dt = np.stack([phi, kap - phi * xi, phi * xi ** 2 / 2 - kap * xi], axis=1)
    G = {0: np.stack([np.ones(lin.grid_size), np.zeros(lin.grid_size), np.zeros(lin.grid_size)])}
    for i in range(1, n):
        rows = lin.links_of(i)
        d = Dt[rows].sum(axis=0)
        d[2] += 1.0
        p = np.zeros_like(d)
        for r in rows:
            a, g = N[r], G[lin.source[r]]
            p[0] += a[0] * g[0]
            p[1] += a[0] * g[1] + a[1] * g[0]
            p[2] += a[0] * g[2] + a[1] * g[1] + a[2] * g[0]
        with np.errstate(divide="ignore", invalid="ignore"):  # d0 = sum phi = 0: no equilibrium (NaN)
            q0 = p[0] / d[0]
            q1 = (p[1] - q0 * d[1]) / d[0]
            q2 = (p[2] - q0 * d[2] - q1 * d[1]) / d[0]
        G[i] = np.stack([q0, q1, q2])
    return {i: G[i] for i in keep}


def low_frequency_curvature(lin: LinearNetwork, vehicle: int | None = None) -> np.ndarray:
    """c2 in |G_i,0(j w)|^2 = 1 + c2 w^2 + O(w^4); c2 = 0 is the string boundary at w_cr = 0 (2.37).

    c2 = g1^2 - 2 g0 g2 with the Taylor coefficients of :func:`low_frequency_series`; shape (G,).
    """
    i = lin.tail if vehicle is None else vehicle
    g0, g1, g2 = low_frequency_series(lin, [i])[i]
    return g1 ** 2 - 2 * g0 * g2
