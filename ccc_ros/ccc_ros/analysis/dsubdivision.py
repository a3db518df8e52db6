"""Stability boundaries by D-subdivision (2.34)-(2.37): closed forms for motifs M1 and Mn, numerical
boundary tracing for any network.

Closed forms (curves in the (beta, alpha) plane, parametrised by the frequency):

- M1 plant (2.50), (2.52)/(2.35) alpha1 = 0; M1 string (2.59)-(2.60), at w_cr = 0 (2.61)-(2.62);
- Mn plant (2.51), (2.52); Mn string (2.53)-(2.56) and at w_cr = 0 (2.57)-(2.58).

The Mn string boundary is implemented from its derivation rather than from the extracted text (whose
P1, P2, Q1, Q2, W are garbled): with u = alpha_n, w = beta_n, the HTTF (2.48) times e^{j w sigma} is
G = (A + u V'/n + w j w) / (B + u (V'/n + j w) + w j w), A = T_h^{n-1} (beta1 j w + phi1) e^{j w (sigma - xi)},
B = -w^2 e^{j w sigma} + (kappa1 j w + phi1) e^{j w (sigma - xi)}. Then F = |num|^2 - |den|^2
= -w^2 (u^2 + 2 u w) + l_u u + l_w w + C, whose quadratic part is homogeneous in w, so w F_w - 2 F = 0
(from F = 0, F_w = 0, i.e. |G| = 1, |G|' = 0 of 2.36) is linear: w = Q1 + Q2 u, and F = 0 becomes the
quadratic of (2.53) with the +-sqrt(Delta). M1 is the case A = 0, B = -w^2 e^{j w xi}, n = 1, and is
cross-checked against the printed (2.59)-(2.60).

For any network and any set of varied links (the links of length K of the CCC vehicles), the plant
boundaries are exact: each follower's d_i(j W) is linear in its own (alpha, beta), so (2.34) is a 2x2
linear solve per W, and W = 0 (2.35) is a line. String boundaries of general networks are traced as the
zero level set of :func:`~ccc_ros.analysis.string_stability.string_field` on the diagram grid.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .linear_network import LinearNetwork


@dataclass
class Curve:
    """A boundary curve in the (beta, alpha) plane with its frequency parameter and kind."""

    kind: str  # "plant" or "string"
    label: str
    beta: np.ndarray
    alpha: np.ndarray
    omega: np.ndarray

    def as_dict(self) -> dict:
        """JSON-friendly point list (NaN-free)."""
        ok = np.isfinite(self.beta) & np.isfinite(self.alpha)
        return {"kind": self.kind, "label": self.label,
                "points": np.column_stack([self.beta[ok], self.alpha[ok]]).round(9).tolist(),
                "omega": np.asarray(self.omega)[ok].round(9).tolist()}


def sample_adaptive(fn, omega, box, tol: float = 0.004, levels: int = 14):
    """Sample a frequency-parametrised curve (beta(w), alpha(w)) = fn(w), halving the frequency step
    where consecutive points inside the box ((beta_lo, beta_hi), (alpha_lo, alpha_hi)) are more than
    ``tol`` box sizes apart or where the branch ends (finite next to NaN)."""
    w = np.asarray(omega, dtype=float)
    (b0, b1), (a0, a1) = box
    scale = (b1 - b0, a1 - a0)
    b, a = fn(w)
    for _ in range(levels):
        with np.errstate(invalid="ignore"):
            jump = np.hypot(np.diff(b) / scale[0], np.diff(a) / scale[1])
            inside = (b >= b0) & (b <= b1) & (a >= a0) & (a <= a1)
        edge = np.isfinite(b[:-1]) != np.isfinite(b[1:])  # a branch ends (Delta < 0, not a maximum): locate it
        idx = np.flatnonzero(((jump > tol) | edge) & (inside[:-1] | inside[1:]))
        if idx.size == 0:
            break
        mid = 0.5 * (w[idx] + w[idx + 1])
        bm, am = fn(mid)
        w = np.insert(w, idx + 1, mid)
        b = np.insert(b, idx + 1, bm)
        a = np.insert(a, idx + 1, am)
    return w, b, a


# ----------------------------------------------------------------------------------------------- M1
def m1_plant_boundary(Omega, vprime: float, xi: float) -> tuple[np.ndarray, np.ndarray]:
    """M1 plant boundary (2.50) for W > 0: alpha1 = W^2 cos(W xi) / V', beta1 = W sin(W xi) - alpha1."""
    Omega = np.asarray(Omega, dtype=float)
    alpha = Omega ** 2 * np.cos(Omega * xi) / vprime
    return Omega * np.sin(Omega * xi) - alpha, alpha


def m1_string_boundary(omega, vprime: float, xi: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """M1 string boundary (2.59)-(2.60) for w_cr > 0: returns (beta-, alpha-, beta+, alpha+) (NaN where
    Delta < 0); alpha1 = (R2 +- sqrt(R2^2 + R3 R1)) / R3, beta1 = (alpha1 ((V' xi - 1) sin - w xi cos) + w)
    / (sin + w xi cos), with sin = sin(w xi), cos = cos(w xi)."""
    w = np.asarray(omega, dtype=float)
    sn, cs = np.sin(w * xi), np.cos(w * xi)
    R1 = w ** 2 * (sn - w * xi * cs)
    R2 = vprime * (w * xi + sn * cs) - w
    R3 = (2 * vprime * xi - 1) * sn - w * xi * cs
    with np.errstate(invalid="ignore", divide="ignore"):
        root = np.sqrt(R2 ** 2 + R3 * R1)
        out = []
        for sign in (-1.0, 1.0):
            a = (R2 + sign * root) / R3
            b = (a * ((vprime * xi - 1) * sn - w * xi * cs) + w) / (sn + w * xi * cs)
            out += [b, a]
    return tuple(out)


def m1_string_boundary_zero(beta, vprime: float) -> tuple[np.ndarray, np.ndarray]:
    """M1 string boundaries at w_cr = 0: alpha1 = 0 (2.61) and alpha1 = 2 (V' - beta1) (2.62)."""
    beta = np.asarray(beta, dtype=float)
    return np.zeros_like(beta), 2.0 * (vprime - beta)


# ----------------------------------------------------------------------------------------------- Mn
def mn_plant_boundary(Omega, n: int, vprime: float, alpha1: float, beta1: float, xi: float,
                      sigma: float) -> tuple[np.ndarray, np.ndarray]:
    """Mn plant boundary of the CCC vehicle's factor (2.51) for W > 0: returns (beta_n, alpha_n)."""
    W = np.asarray(Omega, dtype=float)
    phi1, kappa1 = alpha1 * vprime, alpha1 + beta1
    th = W * (sigma - xi)
    alpha = n / vprime * (W ** 2 * np.cos(W * sigma) - phi1 * np.cos(th) + kappa1 * W * np.sin(th))
    beta = W * np.sin(W * sigma) - phi1 / W * np.sin(th) - kappa1 * np.cos(th) - alpha
    return beta, alpha


def mn_plant_boundary_zero(n: int, alpha1: float) -> float:
    """Mn plant boundary at W = 0 (2.52): alpha_n = -n alpha1."""
    return -n * alpha1


def mn_string_boundary_zero(beta_n, n: int, vprime: float, alpha1: float, beta1: float):
    """Mn string boundaries at w_cr = 0: alpha_n = -n alpha1 (2.57), alpha_n = -2 beta_n - alpha1 + 2 (V' - beta1)
    (2.58); returns the two alpha_n arrays."""
    beta_n = np.asarray(beta_n, dtype=float)
    return np.full_like(beta_n, -n * alpha1), -2 * beta_n - alpha1 + 2 * (vprime - beta1)


def _mn_AB(omega, n, vprime, alpha1, beta1, tau, xi, sigma):
    """A, B of the module docstring and their w-derivatives (d/dw f(jw) = j f'(s))."""
    s = 1j * np.asarray(omega, dtype=float)
    phi1, kappa1 = alpha1 * vprime, alpha1 + beta1
    num_h = beta1 * s + phi1
    den_h = s ** 2 * np.exp(s * tau) + kappa1 * s + phi1
    dden_h = (2 * s + tau * s ** 2) * np.exp(s * tau) + kappa1
    Th = num_h / den_h
    e = np.exp(s * (sigma - xi))
    A = Th ** (n - 1) * num_h * e
    dlogA = (n - 1) * (beta1 / num_h - dden_h / den_h) + beta1 / num_h + (sigma - xi)
    dA = A * dlogA
    es = np.exp(s * sigma)
    B = s ** 2 * es + (kappa1 * s + phi1) * e
    dB = (2 * s + sigma * s ** 2) * es + (kappa1 + (sigma - xi) * (kappa1 * s + phi1)) * e
    return A, 1j * dA, B, 1j * dB


def _F_coefficients(om: np.ndarray, A, dA, B, dB, c: float):
    """l_u, l_w, C of F = |num|^2 - |den|^2 = -w^2 (u^2 + 2uw) + l_u u + l_w w + C and their w-derivatives."""
    au, aw, bu, bw = c + 0 * om, 1j * om, c + 1j * om, 1j * om
    dau, daw, dbu, dbw = 0 * om, 1j + 0 * om, 1j + 0 * om, 1j + 0 * om
    lu = 2 * np.real(A * np.conj(au) - B * np.conj(bu))
    lw = 2 * np.real(A * np.conj(aw) - B * np.conj(bw))
    C = np.abs(A) ** 2 - np.abs(B) ** 2
    dlu = 2 * np.real(dA * np.conj(au) + A * np.conj(dau) - dB * np.conj(bu) - B * np.conj(dbu))
    dlw = 2 * np.real(dA * np.conj(aw) + A * np.conj(daw) - dB * np.conj(bw) - B * np.conj(dbw))
    dC = 2 * np.real(dA * np.conj(A)) - 2 * np.real(dB * np.conj(B))
    return lu, lw, C, dlu, dlw, dC


def string_boundary_from_AB(omega, AB, vprime_over_n: float, maxima_only: bool = True):
    """Solve |G(jw)| = 1, d|G|/dw = 0 (2.36) for (u, w) = (alpha, beta) of the varied link when
    G = (A + u c + w j w) / (B + u (c + j w) + w j w), c = V'/n (2.53)-(2.56).

    Args:
        omega: w_cr > 0 values.
        AB: callable w -> (A, dA/dw, B, dB/dw).
        maxima_only: keep only points where |G| has a maximum at w_cr (|G|'' < 0 in 2.36).

    Returns:
        two branches (beta-, alpha-, beta+, alpha+), NaN where Delta < 0 (or not a maximum).
    """
    om = np.asarray(omega, dtype=float)
    c = vprime_over_n
    lu, lw, C, dlu, dlw, dC = _F_coefficients(om, *AB(om), c)
    with np.errstate(invalid="ignore", divide="ignore"):
        den = om * dlw - 2 * lw
        Q2 = -(om * dlu - 2 * lu) / den
        Q1 = -(om * dC - 2 * C) / den
        P = -2 * om ** 2 * Q1 + lu + lw * Q2
        Delta = P ** 2 + 4 * om ** 2 * (1 + 2 * Q2) * (lw * Q1 + C)
        root = np.sqrt(Delta)
        out = []
        h = 1e-4 * np.maximum(om, 1e-2)
        side = [_F_coefficients(om + sh, *AB(om + sh), c)[:3] for sh in (-h, h)]
        for sign in (-1.0, 1.0):
            u = (P + sign * root) / (2 * om ** 2 * (1 + 2 * Q2))
            w = Q1 + Q2 * u
            if maxima_only:
                curv = sum(-(om + sh) ** 2 * (u ** 2 + 2 * u * w) + l_u * u + l_w * w + CC
                           for sh, (l_u, l_w, CC) in zip((-h, h), side))
                keep = curv < 0
                u, w = np.where(keep, u, np.nan), np.where(keep, w, np.nan)
            out += [w, u]
    return tuple(out)


def m1_string_boundary_derived(omega, vprime: float, xi: float, maxima_only: bool = False):
    """M1 string boundary (2.59) by the elimination of the module docstring (A = 0): cross-check."""
    def AB(w):
        s = 1j * w
        B = s ** 2 * np.exp(s * xi)
        return 0 * B, 0 * B, B, 1j * (2 * s + xi * s ** 2) * np.exp(s * xi)
    return string_boundary_from_AB(omega, AB, vprime, maxima_only)


def mn_string_boundary(omega, n: int, vprime: float, alpha1: float, beta1: float, tau: float, xi: float,
                       sigma: float, maxima_only: bool = True):
    """Mn string boundary (2.53)-(2.56) for w_cr > 0: (beta_n-, alpha_n-, beta_n+, alpha_n+)."""
    return string_boundary_from_AB(omega, lambda w: _mn_AB(w, n, vprime, alpha1, beta1, tau, xi, sigma),
                                   vprime / n, maxima_only)


# ------------------------------------------------------------------------------- any network, plant
def plant_boundaries(lin: LinearNetwork, rows, Omega, beta_range=(-10.0, 10.0),
                     alpha_range=(-10.0, 10.0)) -> list[Curve]:
    """Plant boundaries (2.34)-(2.35) in the (beta, alpha) plane of the varied links ``rows``.

    Each follower i owning a varied link r (span K, delay xi) has d_i(j W) = d_rest(j W)
    + (alpha (j W + V'/K) + beta j W) e^{-j W xi}: (2.34) is a 2x2 real linear system per W > 0, and
    W = 0 (2.35) gives the line alpha = -K sum_rest phi / V'. Fixed gains are those of design point 0.
    The curves are sampled adaptively inside the box (beta_range, alpha_range).
    """
    Omega = np.asarray(Omega, dtype=float)
    Omega = Omega[Omega > 0]
    curves: list[Curve] = []
    box = (tuple(beta_range), tuple(alpha_range))
    for r in np.atleast_1d(rows):
        i = lin.follower[r]
        others = [k for k in lin.links_of(i) if k != r]
        K = lin.span[r]
        vp = lin.vprime[r]

        def solve(W, r=r, others=others, K=K, vp=vp):
            s = 1j * W
            rest = s ** 2 + sum((lin.kappa[k, 0] * s + lin.phi[k, 0]) * np.exp(-s * lin.delay[k]) for k in others)
            E = np.exp(-s * lin.delay[r])
            ca, cb = (s + vp / K) * E, s * E
            det = ca.real * cb.imag - ca.imag * cb.real
            with np.errstate(invalid="ignore", divide="ignore"):
                alpha = (-rest.real * cb.imag + rest.imag * cb.real) / det
                beta = (-ca.real * rest.imag + ca.imag * rest.real) / det
            return beta, alpha

        W, beta, alpha = sample_adaptive(solve, Omega, box)
        curves.append(Curve("plant", f"vehicle {i}: d(jW) = 0 (2.34)", beta, alpha, W))
        a0 = -K * sum(lin.phi[k, 0] for k in others) / vp
        bb = np.linspace(beta_range[0], beta_range[1], 801)
        curves.append(Curve("plant", f"vehicle {i}: d(0) = 0 (2.35)", bb, np.full_like(bb, a0), 0 * bb))
    return curves


# ----------------------------------------------------------------------------------- motif detection
@dataclass(frozen=True)
class Motif:
    """Parameters of a recognised motif Mn (n = 1: M1) whose varied link is the CCC link (2.43)."""

    n: int
    vprime: float
    alpha1: float
    beta1: float
    tau: float
    xi: float
    sigma: float


def detect_motif(lin: LinearNetwork, rows) -> Motif | None:
    """Recognise M1 (varied: the only link) or Mn (varied: the CCC vehicle's link to the head, 2.43)."""
    rows = np.atleast_1d(rows)
    if len(rows) != 1 or len(set(lin.vprime.tolist())) != 1:
        return None
    r = int(rows[0])
    vp = float(lin.vprime[0])
    n = lin.tail
    if lin.n_vehicles == 2 and len(lin.follower) == 1:
        return Motif(1, vp, 0.0, 0.0, float(lin.delay[0]), float(lin.delay[0]), 0.0)
    if lin.follower[r] != n or lin.source[r] != 0 or n < 2:
        return None
    human = [lin.links_of(i) for i in range(1, n)]
    if any(len(h) != 1 for h in human) or len(lin.links_of(n)) != 2:
        return None
    pred = [k for k in lin.links_of(n) if k != r][0]
    ref = human[0][0]
    a1, b1, tau = lin.alpha[ref, 0], lin.beta[ref, 0], lin.delay[ref]
    for k in [h[0] for h in human] + [pred]:
        if not np.isclose(lin.alpha[k, 0], a1) or not np.isclose(lin.beta[k, 0], b1):
            return None
    if any(not np.isclose(lin.delay[h[0]], tau) for h in human):
        return None
    return Motif(n, vp, float(a1), float(b1), float(tau), float(lin.delay[pred]), float(lin.delay[r]))


def motif_boundaries(m: Motif, omega, beta_range, alpha_range=(-5.0, 10.0)) -> list[Curve]:
    """The closed-form boundaries of a recognised motif as curves (2.50)-(2.62), adaptively sampled."""
    omega = np.asarray(omega, dtype=float)
    bb = np.linspace(beta_range[0], beta_range[1], 801)
    box = (tuple(beta_range), tuple(alpha_range))
    curves = []

    def add(kind, label, fn):
        w, b, a = sample_adaptive(fn, omega, box)
        curves.append(Curve(kind, label, b, a, w))

    if m.n == 1:
        add("plant", "M1 (2.50)", lambda w: m1_plant_boundary(w, m.vprime, m.xi))
        curves.append(Curve("plant", "M1 (2.52) alpha1 = 0", bb, 0 * bb, 0 * bb))

        def m1_branch(k):
            def fn(w):
                lit = m1_string_boundary(w, m.vprime, m.xi)
                keep = np.isfinite(m1_string_boundary_derived(w, m.vprime, m.xi, maxima_only=True)[2 * k])
                return np.where(keep, lit[2 * k], np.nan), np.where(keep, lit[2 * k + 1], np.nan)
            return fn

        add("string", "M1 (2.59) -", m1_branch(0))
        add("string", "M1 (2.59) +", m1_branch(1))
        a61, a62 = m1_string_boundary_zero(bb, m.vprime)
        curves.append(Curve("string", "M1 (2.61) alpha1 = 0", bb, a61, 0 * bb))
        curves.append(Curve("string", "M1 (2.62) alpha1 = 2(V'-beta1)", bb, a62, 0 * bb))
        return curves
    add("plant", f"M{m.n} (2.51)", lambda w: mn_plant_boundary(w, m.n, m.vprime, m.alpha1, m.beta1, m.xi, m.sigma))
    a0 = mn_plant_boundary_zero(m.n, m.alpha1)
    curves.append(Curve("plant", f"M{m.n} (2.52)", bb, np.full_like(bb, a0), 0 * bb))

    def mn_branch(k):
        def fn(w):
            br = mn_string_boundary(w, m.n, m.vprime, m.alpha1, m.beta1, m.tau, m.xi, m.sigma)
            return br[2 * k], br[2 * k + 1]
        return fn

    add("string", f"M{m.n} (2.53) -", mn_branch(0))
    add("string", f"M{m.n} (2.53) +", mn_branch(1))
    a57, a58 = mn_string_boundary_zero(bb, m.n, m.vprime, m.alpha1, m.beta1)
    curves.append(Curve("string", f"M{m.n} (2.57)", bb, a57, 0 * bb))
    curves.append(Curve("string", f"M{m.n} (2.58)", bb, a58, 0 * bb))
    return curves


# ------------------------------------------------------------------------------ any network, string
def _F_H(lin: LinearNetwork, omega: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """F = |G_n,0(j w)|^2 - 1 and H = d|G_n,0(j w)|^2 / dw (2.36) at every design point, shape (G, W)."""
    from .transfer import httf

    G, dG = httf(lin, 1j * omega, derivative=True)
    g, dg = G[lin.tail], dG[lin.tail]
    return np.abs(g) ** 2 - 1.0, 2.0 * np.real(np.conj(g) * 1j * dg)


def trace_string_boundaries(lin: LinearNetwork, rows, beta_lim, alpha_lim, omega, grid=(60, 60),
                            newton_steps: int = 10, tol: float = 1e-10) -> list[Curve]:
    """String boundaries (2.36) of any network by D-subdivision, numerically: for each w_cr, the gains
    (beta, alpha) of the links ``rows`` with |G_n,0(j w_cr)| = 1, d|G_n,0|/dw = 0 and d^2|G|/dw^2 < 0.

    Seeds are the cells of a coarse (beta, alpha) grid where both F = |G|^2 - 1 and H = d|G|^2/dw change
    sign; Newton's method in (beta, alpha) (finite-difference Jacobian) polishes them; points of consecutive
    frequencies closer than two cells are joined into curves. This draws every w_cr branch, also where it
    is not the active boundary (as the paper's closed-form curves do).
    """
    rows = np.atleast_1d(rows)
    base = lin.take([0])
    nb, na = grid
    beta = np.linspace(*beta_lim, nb)
    alpha = np.linspace(*alpha_lim, na)
    Bg, Ag = np.meshgrid(beta, alpha)
    coarse = base.with_gains(rows, Ag.ravel(), Bg.ravel())
    omega = np.asarray(omega, dtype=float)
    db, da = beta[1] - beta[0], alpha[1] - alpha[0]
    points: list[tuple[float, float, float]] = []
    for k0 in range(0, len(omega), 16):
        w = omega[k0:k0 + 16]
        F, H = _F_H(coarse, w)
        F, H = F.reshape(na, nb, -1), H.reshape(na, nb, -1)

        def changes(X):
            c = np.stack([X[:-1, :-1], X[1:, :-1], X[:-1, 1:], X[1:, 1:]])
            return (c.min(axis=0) < 0) & (c.max(axis=0) > 0)

        seeds = changes(F) & changes(H)
        for m in range(len(w)):
            ia, ib = np.nonzero(seeds[:, :, m])
            if ia.size == 0:
                continue
            x = np.column_stack([beta[ib] + db / 2, alpha[ia] + da / 2])
            wm = np.array([w[m]])
            for _ in range(newton_steps):
                h = 1e-6 * (1 + np.abs(x))
                bb = np.concatenate([x[:, 0], x[:, 0] + h[:, 0], x[:, 0]])
                aa = np.concatenate([x[:, 1], x[:, 1], x[:, 1] + h[:, 1]])
                Fv, Hv = _F_H(base.with_gains(rows, aa, bb), wm)
                Fv, Hv = Fv[:, 0].reshape(3, -1), Hv[:, 0].reshape(3, -1)
                J = np.stack([np.stack([(Fv[1] - Fv[0]) / h[:, 0], (Fv[2] - Fv[0]) / h[:, 1]], -1),
                              np.stack([(Hv[1] - Hv[0]) / h[:, 0], (Hv[2] - Hv[0]) / h[:, 1]], -1)], -2)
                r = np.stack([Fv[0], Hv[0]], -1)
                with np.errstate(all="ignore"):
                    det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
                    step = np.stack([(J[:, 1, 1] * r[:, 0] - J[:, 0, 1] * r[:, 1]) / det,
                                     (-J[:, 1, 0] * r[:, 0] + J[:, 0, 0] * r[:, 1]) / det], -1)
                step = np.where(np.isfinite(step), step, 0.0)
                step = np.clip(step, -2 * np.array([db, da]), 2 * np.array([db, da]))
                x = x - step
                if np.abs(step).max() < 1e-13:
                    break
            Fv, Hv = _F_H(base.with_gains(rows, x[:, 1], x[:, 0]), wm)
            hw = 1e-3 * max(w[m], 1e-2)
            Fs, _ = _F_H(base.with_gains(rows, x[:, 1], x[:, 0]), np.array([w[m] - hw, w[m] + hw]))
            ok = (np.abs(Fv[:, 0]) < tol) & (np.abs(Hv[:, 0]) < 1e-6) & (Fs[:, 0] < 0) & (Fs[:, 1] < 0)
            ok &= (x[:, 0] >= beta_lim[0]) & (x[:, 0] <= beta_lim[1]) & (x[:, 1] >= alpha_lim[0]) & (x[:, 1] <= alpha_lim[1])
            for bx, ax_ in _dedupe(x[ok], db / 4, da / 4):
                points.append((float(w[m]), float(bx), float(ax_)))
    return _join(points, 2 * db, 2 * da)


def _dedupe(x: np.ndarray, tb: float, ta: float) -> list[tuple[float, float]]:
    out: list[tuple[float, float]] = []
    for b, a in x:
        if all(abs(b - q[0]) > tb or abs(a - q[1]) > ta for q in out):
            out.append((b, a))
    return out


def _join(points, tb: float, ta: float) -> list[Curve]:
    """Greedy joining of (w, beta, alpha) points, by increasing w, into curves."""
    branches: list[list[tuple[float, float, float]]] = []
    for p in sorted(points):
        best, dist = None, np.inf
        for br in branches:
            q = br[-1]
            if q[0] < p[0] and abs(q[1] - p[1]) < tb * 3 and abs(q[2] - p[2]) < ta * 3:
                d = np.hypot((q[1] - p[1]) / tb, (q[2] - p[2]) / ta)
                if d < dist:
                    best, dist = br, d
        if best is None:
            branches.append([p])
        else:
            best.append(p)
    curves = []
    for br in branches:
        arr = np.array(br)
        curves.append(Curve("string", "traced |G| = 1, |G|' = 0 (2.36)", arr[:, 1], arr[:, 2], arr[:, 0]))
    return curves
