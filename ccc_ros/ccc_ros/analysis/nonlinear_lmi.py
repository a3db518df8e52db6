"""Plant stability of the nonlinear delayed chain: the Lyapunov-Krasovskii LMIs of Theorem 8 (3.13)-(3.14).

For vehicle i with the vehicles ahead in the uniform flow, the error dynamics (3.7) collected by distinct delays
0 = sigma_0 < sigma_1 < ... < sigma_m (3.8) read x~'(t) = sum_k Ahat_k(Psi) x~(t - sigma_k) (3.9), with
Ahat_0 = [[0, 1], [0, 0]] and Ahat_k = sum over links j with xi_ij = sigma_k of A_i,j(psi_ij) =
[[0, 0], [-phi_ij(psi_ij), -kappa_ij]] (3.5), phi_ij(psi) = alpha_ij V'(psi)/(i - j) (3.6), psi_ij in D_h.
Abar_q = sum_{k >= q} Ahat_k (3.12). Theorem 8 asks for P, Q_1..Q_m, R_2..R_m, W_1..W_m > 0 with

    Xi_1 = [[Z,        Y_01, ..., Y_0m,               -P Abar_1],
            [Y_10,  Y_11 - Q_1/sigma_1, ..., Y_1m,           0],
            ...
            [Y_m0,  Y_m1, ..., Y_mm - Q_m/sigma_1,           0],
            [-Abar_1^T P,  0, ..., 0,                     -W_1]]  < 0,
    Xi_q = [[-R_q, -P Abar_q], [-Abar_q^T P, -W_q]] < 0   (q = 2..m)                          (3.13)

    Y_jk = (1/sigma_1) sum_q (sigma_q - sigma_{q-1}) Ahat_j^T W_q Ahat_k,
    Z    = (1/sigma_1) (P Abar_0 + Abar_0^T P + sum_q Q_q + sum_{l>=2} (sigma_l - sigma_{l-1}) R_l) + Y_00   (3.14)

for every Psi in D_h^{i-p}. The garbled extraction of (3.14) was rebuilt from the proof (A.8)-(A.13): with
Delta/sigma_1 integrated over [t - sigma_1, t] the (0,0) block is Z - Y_00 + Y_00. Xi depends on Psi only
through the distinct values of V'(psi_ij) of the links with alpha_ij != 0, and quadratically (Y contains
Ahat^T W Ahat), so the LMIs are imposed on a grid of V' values over [min V', max V'] on D_h (the paper's
"discretise D_h") and the certificate is then re-checked on a finer grid.

Also here: the linearised plant-stability test of the same vehicle (the dashed red boundary of Fig. 3.2), by
Stepan's argument-principle formula for the retarded quasi-polynomial D_i(s) = s^2 + sum (kappa s + phi) e^{-s xi}.
"""
from __future__ import annotations

import itertools
import time
from dataclasses import dataclass, field

import numpy as np

from ..models.range_policy import RangePolicy
from ..network import Network, Vehicle

__all__ = ["LMIResult", "slope_range", "delay_structure", "vehicle_lmi", "network_lmi", "linear_unstable_roots",
           "linear_plant_stable"]

A0 = np.array([[0.0, 1.0], [0.0, 0.0]])


def slope_range(rp: RangePolicy, d_h: tuple[float, float], samples: int = 2001) -> tuple[float, float]:
    """min and max of V'(h) (2.9) over the operating domain D_h (3.2)."""
    hs = np.linspace(d_h[0], d_h[1], samples)
    vp = np.asarray(rp.slope(hs))
    return float(vp.min()), float(vp.max())


def delay_structure(vehicle: Vehicle) -> tuple[np.ndarray, list[list]]:
    """The ordered distinct delays sigma_0 = 0 < ... < sigma_m (3.8) and the links grouped by delay (3.9)."""
    sig = sorted({0.0} | {float(lk.delay) for lk in vehicle.links})
    groups = [[lk for lk in vehicle.links if float(lk.delay) == s] for s in sig]
    return np.array(sig), groups


def _ahat(vehicle: Vehicle, groups, slopes: dict) -> list[np.ndarray]:
    """Ahat_k (3.9) for given V'(psi_ij) per link source (3.5)-(3.6)."""
    out = []
    for k, links in enumerate(groups):
        A = A0.copy() if k == 0 else np.zeros((2, 2))
        for lk in links:
            phi = lk.alpha * slopes.get(lk.source, 0.0) / (vehicle.index - lk.source)
            A = A + np.array([[0.0, 0.0], [-phi, -(lk.alpha + lk.beta)]])
        out.append(A)
    return out


@dataclass
class LMIResult:
    """Outcome of Theorem 8 for one vehicle: a certificate (the matrices) or infeasible."""

    vehicle: int
    feasible: bool
    status: str
    sigma: list
    P: np.ndarray | None = None
    Q: list = field(default_factory=list)
    R: list = field(default_factory=list)
    W: list = field(default_factory=list)
    max_eig: float = float("nan")
    checked_points: int = 0
    solve_time: float = 0.0

    def as_dict(self) -> dict:
        """JSON-friendly view of the Theorem 8 certificate (3.13)-(3.14)."""
        f = (lambda M: None if M is None else np.asarray(M).tolist())
        return {"vehicle": self.vehicle, "feasible": self.feasible, "status": self.status, "sigma": self.sigma,
                "P": f(self.P), "Q": [f(m) for m in self.Q], "R": [f(m) for m in self.R],
                "W": [f(m) for m in self.W], "max_eig_checked": self.max_eig,
                "checked_points": self.checked_points, "solve_time_s": self.solve_time}


def _xi_blocks(A, sig, P, Q, R, W, cat, zeros, transpose):
    """Xi_1 and Xi_q of (3.13) built from Ahat (A) with (3.12) and (3.14), generic in the matrix type."""
    m = len(sig) - 1
    s1 = sig[1]
    Abar = [sum(A[q:], zeros) for q in range(m + 1)]
    Y = [[sum(((sig[q] - sig[q - 1]) / s1) * (A[j].T @ W[q - 1] @ A[k]) for q in range(1, m + 1))
          for k in range(m + 1)] for j in range(m + 1)]
    Z = (P @ Abar[0] + transpose(Abar[0]) @ P + sum(Q) + sum(((sig[l] - sig[l - 1]) * R[l - 2]
                                                               for l in range(2, m + 1)), zeros)) / s1 + Y[0][0]
    rows = []
    for j in range(m + 1):
        row = [Z if j == 0 else Y[j][0]]
        for k in range(1, m + 1):
            row.append(Y[j][k] - Q[k - 1] / s1 if j == k else Y[j][k])
        row.append(-(P @ Abar[1]) if j == 0 else zeros)
        rows.append(row)
    rows.append([-transpose(P @ Abar[1])] + [zeros] * m + [-W[0]])
    xis = [cat(rows)]
    for q in range(2, m + 1):
        xis.append(cat([[-R[q - 2], -(P @ Abar[q])], [-transpose(P @ Abar[q]), -W[q - 1]]]))
    return xis


def _slope_points(vehicle: Vehicle, vp_range, n_grid: int) -> list[dict]:
    """Grid of V'(psi_ij) values (3.6) over D_h for the links with alpha != 0 (the discretised D_h^{i-p})."""
    sources = sorted({lk.source for lk in vehicle.links if lk.alpha != 0.0})
    grid = np.linspace(vp_range[0], vp_range[1], n_grid) if vp_range[1] > vp_range[0] else np.array([vp_range[0]])
    return [dict(zip(sources, combo)) for combo in itertools.product(grid, repeat=len(sources))]


def vehicle_lmi(vehicle: Vehicle, d_h: tuple[float, float], *, n_grid: int = 5, check_grid: int = 17,
                solver: str = "CLARABEL", margin: float = 1e-3) -> LMIResult:
    """Theorem 8 for one following vehicle: solve the LMIs (3.13)-(3.14) on a grid of D_h.

    Strict inequalities are imposed as X >= margin I for P, Q, R, W and Xi <= -margin I with trace(P) = 1
    fixing the scale (the LMIs are homogeneous). A solution is accepted only if the largest eigenvalue of
    every Xi stays negative on a ``check_grid`` grid (finer than ``n_grid``) of V' over D_h.

    Args:
        vehicle: the follower (its links, gains, delays and range policy).
        d_h: the operating domain D_h = [h_lo, h_hi] (3.2) [m].
        n_grid: grid points per link with alpha != 0 on which the LMIs are imposed.
        check_grid: grid points per such link on which the certificate is re-checked.
        solver: a cvxpy SDP solver ("CLARABEL" or "SCS").
    """
    import cvxpy as cp

    sig, groups = delay_structure(vehicle)
    m = len(sig) - 1
    t0 = time.perf_counter()
    if m == 0:
        return LMIResult(vehicle.index, False, "no delayed link", sig.tolist())
    vp_range = slope_range(vehicle.range_policy, d_h)
    n_mat = 3 * m  # P, Q_1..Q_m, R_2..R_m, W_1..W_m
    x = cp.Variable(3 * n_mat)
    basis = [np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 1.0], [1.0, 0.0]]),
             np.array([[0.0, 0.0], [0.0, 1.0]])]

    def unpack(vec):
        mats = [sum(vec[3 * k + b] * basis[b] for b in range(3)) for k in range(n_mat)]
        return mats[0], mats[1:1 + m], mats[1 + m:2 * m], mats[2 * m:3 * m]

    def affine(fn):
        # the LMIs are linear in the decision matrices: evaluate them on the basis to get one matrix map
        cols = []
        for k in range(3 * n_mat):
            e = np.zeros(3 * n_mat)
            e[k] = 1.0
            cols.append([np.asarray(X) for X in fn(*unpack(e))])
        return [np.stack([c[b].ravel() for c in cols], axis=1) for b in range(len(cols[0]))]

    I2 = np.eye(2)
    sym = (lambda M: (M + M.T) / 2)  # noqa: E731
    mats_expr = [cp.reshape(Mk @ x, (2, 2), order="C")
                 for Mk in affine(lambda P, Q, R, W: [P, *Q, *R, *W])]
    cons = [sym(X) >> margin * I2 for X in mats_expr] + [x[0] + x[2] == 1.0]  # trace(P) = 1
    for slopes in _slope_points(vehicle, vp_range, n_grid):
        A = _ahat(vehicle, groups, slopes)
        blocks = affine(lambda P, Q, R, W: _xi_blocks(A, sig, P, Q, R, W, np.block, np.zeros((2, 2)),
                                                      lambda M: M.T))
        for Mk in blocks:
            size = int(round(np.sqrt(Mk.shape[0])))
            X = cp.reshape(Mk @ x, (size, size), order="C")
            cons.append(sym(X) << -margin * np.eye(size))
    prob = cp.Problem(cp.Minimize(0), cons)
    try:
        prob.solve(solver=solver)
        status = prob.status
    except cp.error.SolverError as exc:  # pragma: no cover - solver failure is reported, not raised
        status = f"solver error: {exc}"
    elapsed = time.perf_counter() - t0
    res = LMIResult(vehicle.index, False, status, sig.tolist(), solve_time=elapsed)
    if status not in ("optimal", "optimal_inaccurate") or x.value is None:
        return res
    Pv, Qv, Rv, Wv = unpack(np.asarray(x.value))
    Qv, Rv, Wv = list(Qv), list(Rv), list(Wv)
    worst = -np.inf
    pts = _slope_points(vehicle, vp_range, check_grid)
    for slopes in pts:
        A = _ahat(vehicle, groups, slopes)
        for X in _xi_blocks(A, sig, Pv, Qv, Rv, Wv, np.block, np.zeros((2, 2)), lambda M: M.T):
            worst = max(worst, float(np.linalg.eigvalsh((X + X.T) / 2).max()))
    pd = min(float(np.linalg.eigvalsh(X).min()) for X in [Pv, *Qv, *Rv, *Wv])
    res.P, res.Q, res.R, res.W = Pv, Qv, Rv, Wv
    res.max_eig, res.checked_points = worst, len(pts)
    res.feasible = bool(worst < 0.0 and pd > 0.0)
    if not res.feasible:
        res.status = f"{status}, certificate fails the check (max eig {worst:.3g}, min PD eig {pd:.3g})"
    return res


def _signature(vehicle: Vehicle) -> tuple:
    """What (3.9) depends on: link lengths, gains, delays and the range policy."""
    return (tuple((vehicle.index - lk.source, lk.alpha, lk.beta, lk.delay) for lk in vehicle.links),
            vehicle.range_policy)


def network_lmi(network: Network, d_h: tuple[float, float], *, cache: dict | None = None, **kwargs) -> dict:
    """Theorem 8 for every follower of the chain (one solve per distinct link signature).

    The chain is plant stable in the sense of Theorem 8 when every follower has a certificate (the forward-
    looking topology lets vehicles be added one by one). Returns ``{"plant_stable": bool, "vehicles": {i:
    LMIResult}, "first_failure": i or None}``; ``cache`` (a dict) is reused across calls.
    """
    cache = {} if cache is None else cache
    out, first = {}, None
    for veh in network.vehicles[1:]:
        key = (_signature(veh), tuple(d_h), tuple(sorted(kwargs.items())))
        if key not in cache:
            cache[key] = vehicle_lmi(veh, d_h, **kwargs)
        out[veh.index] = cache[key]
        if not cache[key].feasible and first is None:
            first = veh.index
    return {"plant_stable": first is None, "vehicles": out, "first_failure": first}


def linear_unstable_roots(vehicle: Vehicle, h_star: float, w_max: float = 400.0, n: int = 40001) -> int:
    """Number of roots of D_i(s) = s^2 + sum (kappa_ij s + phi_ij) e^{-s xi_ij} (2.23, 2.31) in Re s > 0.

    Stepan's formula for a retarded quasi-polynomial of degree 2: N = 1 - Delta arg D(j w)|_{w=0}^{inf} / pi,
    with the phase unwrapped on a grid (dense at low w) up to ``w_max`` where s^2 dominates. D(0) = sum phi must
    be > 0 (a zero root otherwise: reported as 1 unstable root).
    """
    vp = float(vehicle.range_policy.slope(h_star))
    phis = [lk.alpha * vp / (vehicle.index - lk.source) for lk in vehicle.links]
    if sum(phis) <= 0.0:
        return 1
    w = np.unique(np.concatenate([np.linspace(0.0, 20.0, n), np.geomspace(20.0, w_max, n // 4)]))
    s = 1j * w
    D = s * s
    for lk, phi in zip(vehicle.links, phis):
        D = D + ((lk.alpha + lk.beta) * s + phi) * np.exp(-s * lk.delay)
    ph = np.unwrap(np.angle(D))
    return int(round(1.0 - (ph[-1] - ph[0]) / np.pi))


def linear_plant_stable(network: Network, h_star: float | None = None) -> bool:
    """Linearised plant stability (Thm 3 of ch. 2): every follower's D_i(s) has all roots in Re s < 0."""
    h = network.h_star if h_star is None else h_star
    return all(linear_unstable_roots(v, h) == 0 for v in network.vehicles[1:])
