"""Anchor points (2.63) and the critical delay (2.64) of motif M1.

The M1 string boundary (2.59) for w_cr -> 0 ends at two anchor points (L'Hospital on 2.59):
(alpha1-, beta1-) = ((2 V' xi - 1) / (xi (V' xi - 1)), (2 V'^2 xi^2 - 4 V' xi + 1) / (2 xi (V' xi - 1))),
which lies on the w_cr = 0 boundary alpha1 = 2 (V' - beta1) (2.62), and (alpha1+, beta1+) = (0, 1 / (2 xi))
on alpha1 = 0 (2.61). The string-stable domain is the curved triangle between them; it vanishes when both
reach (beta1, alpha1) = (V', 0), i.e. at xi_cr = 1 / (2 V'(h*)) (2.64) — half the time gap 1/V'(h*).
"""
from __future__ import annotations

from dataclasses import dataclass

from ..network import Network, NetworkError
from .linear_network import check_theory, equilibrium_gaps


@dataclass(frozen=True)
class AnchorPoints:
    """The two anchor points (2.63) as (beta, alpha) pairs and the critical delay (2.64)."""

    vprime: float
    xi: float
    minus: tuple[float, float]
    plus: tuple[float, float]
    xi_cr: float

    def as_dict(self) -> dict:
        """JSON-friendly summary (the ``ccc design critical-delay`` output)."""
        return {"vprime": self.vprime, "time_gap": 1.0 / self.vprime, "xi": self.xi,
                "anchor_minus": {"beta1": self.minus[0], "alpha1": self.minus[1]},
                "anchor_plus": {"beta1": self.plus[0], "alpha1": self.plus[1]},
                "xi_cr": self.xi_cr, "string_stable_domain_exists": bool(self.xi < self.xi_cr)}


def anchor_points(vprime: float, xi: float) -> tuple[tuple[float, float], tuple[float, float]]:
    """Anchor points (2.63) of the M1 string boundary: ((beta1-, alpha1-), (beta1+, alpha1+))."""
    if xi <= 0:
        raise ValueError(f"xi: {xi} must be > 0 for anchor points (2.63)")
    v = vprime
    den = xi * (v * xi - 1.0)
    if abs(den) < 1e-15:
        raise ValueError(f"xi: {xi} = 1/V' makes (2.63) singular")
    alpha_m = (2 * v * xi - 1.0) / den
    beta_m = (2 * v ** 2 * xi ** 2 - 4 * v * xi + 1.0) / (2 * den)
    return (beta_m, alpha_m), (1.0 / (2 * xi), 0.0)


def critical_delay(vprime: float) -> float:
    """Critical delay of M1 (2.64): xi_cr = 1 / (2 V'(h*))."""
    if vprime <= 0:
        raise ValueError(f"V'(h*) = {vprime} must be > 0")
    return 1.0 / (2.0 * vprime)


def m1_anchor_report(vprime: float, xi: float) -> AnchorPoints:
    """Anchor points (2.63) and critical delay (2.64) for V'(h*) and delay xi."""
    minus, plus = anchor_points(vprime, xi)
    return AnchorPoints(vprime=float(vprime), xi=float(xi), minus=minus, plus=plus, xi_cr=critical_delay(vprime))


def network_anchor_report(network: Network, xi: float | None = None) -> AnchorPoints:
    """(2.63)-(2.64) for the tail vehicle of a network: V'(h*) of its range policy at its equilibrium gap
    (:func:`~.linear_network.equilibrium_gaps`), xi of its predecessor link unless given.

    Raises:
        NetworkError: no h*, or the tail's predecessor link has zero delay (no anchor points).
    """
    gaps = equilibrium_gaps(network)
    check_theory(network, gaps)
    tail = network.vehicles[-1]
    vp = float(tail.range_policy.slope(gaps[tail.index]))
    if xi is None:
        xi = tail.link_from(tail.index - 1).delay
        if xi <= 0:
            raise NetworkError(f"vehicles[{tail.index}].links: the predecessor link has delay {xi}; "
                               "(2.63) needs xi > 0")
    return m1_anchor_report(vp, float(xi))


def anchors_on_boundaries(report: AnchorPoints) -> tuple[float, float]:
    """Residuals of the anchor points on (2.62) and (2.61) — both zero by construction (self-check)."""
    (bm, am), (bp, ap) = report.minus, report.plus
    return float(am - 2 * (report.vprime - bm)), float(ap)


__all__ = ["AnchorPoints", "anchor_points", "critical_delay", "m1_anchor_report", "network_anchor_report",
           "anchors_on_boundaries"]
