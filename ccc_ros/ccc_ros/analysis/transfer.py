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

_CHUNK = 250_000  # complex entries per block of link transfer functions (cache-sized)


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


def _vehicle_types(lin: LinearNetwork, starts: np.ndarray) -> tuple[np.ndarray, list[int]]:
    """Group followers with identical link parameters (their T_i,j are equal): type per vehicle, representatives."""
    params = np.ascontiguousarray(np.concatenate([lin.beta, lin.phi, lin.kappa, lin.delay[:, None]], axis=1))
    seen: dict[bytes, int] = {}
    row_id = np.array([seen.setdefault(row.tobytes(), len(seen)) for row in params], dtype=int)
    kinds: dict[tuple, int] = {}
    vtype = np.full(lin.n_vehicles, -1, dtype=int)
    reps: list[int] = []
    for i in range(1, lin.n_vehicles):
        key = tuple(row_id[starts[i]:starts[i + 1]].tolist())
        t = kinds.get(key)
        if t is None:
            t = kinds[key] = len(reps)
            reps.append(i)
        vtype[i] = t
    return vtype, reps


def _type_tfs(lin: LinearNetwork, s: np.ndarray, starts: np.ndarray, reps: list[int], derivative: bool):
    """T_i,j(s) (2.23) and dT/ds of the links of each representative vehicle (list of (l, G, S) arrays), or,
    without ``derivative``, the numerators of (2.23) with 1/d_i (the recursion then divides once per vehicle)."""
    ud, inv = np.unique(lin.delay, return_inverse=True)
    E_u = np.exp(-np.outer(ud, s))
    phi, kap, bet = lin.phi, lin.kappa, lin.beta
    per_row = lin.grid_size * len(s)
    Ts, dTs = [], []
    t = 0
    while t < len(reps):
        u = t + 1
        count = starts[reps[t] + 1] - starts[reps[t]]
        while u < len(reps) and (count + starts[reps[u] + 1] - starts[reps[u]]) * per_row <= _CHUNK:
            count += starts[reps[u] + 1] - starts[reps[u]]
            u += 1
        rows = np.concatenate([np.arange(starts[r], starts[r + 1]) for r in reps[t:u]])
        sizes = [starts[r + 1] - starts[r] for r in reps[t:u]]
        local = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        row_veh = np.repeat(np.arange(u - t), sizes)
        E = E_u[inv[rows]][:, None, :]
        sE = s * E
        b, p, k = bet[rows, :, None], phi[rows, :, None], kap[rows, :, None]
        pE = p * E
        num = b * sE + pE
        den_terms = k * sE + pE
        dv = s ** 2 + np.add.reduceat(den_terms, local, axis=0) if len(rows) > 1 else s ** 2 + den_terms
        if not derivative:  # the recursion divides once per vehicle: return numerators and 1/d
            inv_dv = 1.0 / dv
            for m in range(u - t):
                Ts.append((num[local[m]:local[m] + sizes[m]], inv_dv[m]))
            t = u
            continue
        d = dv[row_veh]
        T = num / d
        if derivative:
            xi = lin.delay[rows, None, None]
            dnum = (b - xi * (b * s + p)) * E
            dd = (2 * s + np.add.reduceat((k - xi * (k * s + p)) * E, local, axis=0))[row_veh]
            dT = (dnum - T * dd) / d
        for m in range(u - t):
            Ts.append(T[local[m]:local[m] + sizes[m]])
            if derivative:
                dTs.append(dT[local[m]:local[m] + sizes[m]])
        t = u
    return Ts, dTs


def httf(lin: LinearNetwork, s, vehicles=None, derivative: bool = False):
    """G_i,0(s) by the forward recursion (2.21) G_i,0 = sum_j T_i,j G_j,0, G_0,0 = 1.

    Link transfer functions are computed once per group of vehicles with identical links (a repetitive
    chain needs one), then the recursion costs one multiply-add per link and frequency.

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
    Ts, dTs = _type_tfs(lin, s, starts, reps, derivative)
    one = np.ones((lin.grid_size, len(s)), dtype=complex)
    G = {0: one}
    dG = {0: np.zeros_like(one)} if derivative else None
    out = {0: one} if 0 in keep else {}
    dout = {0: dG[0]} if derivative and 0 in keep else {}
    src_list = [src[starts[v]:starts[v + 1]].tolist() for v in range(n)]
    for v in range(1, n):
        srcs = src_list[v]
        if derivative:
            T = Ts[vtype[v]]
            gi = T[0] * G[srcs[0]]
            for r in range(1, len(srcs)):
                gi += T[r] * G[srcs[r]]
        else:
            num, inv_d = Ts[vtype[v]]
            gi = num[0] * G[srcs[0]]
            for r in range(1, len(srcs)):
                gi += num[r] * G[srcs[r]]
            gi *= inv_d
        G[v] = gi
        if derivative:
            dT = dTs[vtype[v]]
            dgi = dT[0] * G[srcs[0]] + T[0] * dG[srcs[0]]
            for r in range(1, len(srcs)):
                dgi += dT[r] * G[srcs[r]] + T[r] * dG[srcs[r]]
            dG[v] = dgi
        if v in keep:
            out[v] = gi
            if derivative:
                dout[v] = dG[v]
        for j in srcs + [v]:
            if last_use[j] <= v and j not in keep and j in G:
                del G[j]
                if derivative:
                    del dG[j]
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
