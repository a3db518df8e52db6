"""The linearised network (2.18)-(2.20) at the uniform-flow equilibrium, with vectorised gains.

The equilibrium (:func:`equilibrium_gaps`) is the file's ``h_star`` (every gap h*, the design files' convention)
or, without one, the uniform flow at the head's mean speed v* (:func:`equilibrium_speed`), each vehicle at its
Theorem-1 gap for v*.

A :class:`LinearNetwork` keeps one row per link (follower i, source j, span i - j, gains, delay, V'(h*)).
Gains may be arrays over a grid of design points (axis 1), so a whole stability diagram is evaluated in
one numpy call: every per-link array has shape ``(L, G)``, G = 1 for a single network.

:func:`design_network` is the adapter from the scenario description (``network.parse_network``) used by
the design tools: it fills what the analysis does not need (the head's speed profile) and checks what the
theory needs (h*, at least one follower, non-negative predecessor gains, sum_j phi_ij > 0).
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..network import Network, NetworkError, Vehicle, parse_network, read_scenario

CCC_KINDS = ("ccc", "truck")


@dataclass(frozen=True)
class LinearNetwork:
    """Links of the linearised chain (2.18)-(2.20); per-link arrays have shape (L, G).

    Links are grouped by follower (increasing) and, within a follower, sorted nearest source first.
    """

    n_vehicles: int
    follower: np.ndarray
    source: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    delay: np.ndarray
    vprime: np.ndarray
    kinds: tuple[str, ...] = ()

    @property
    def tail(self) -> int:
        """Index n of the tail vehicle."""
        return self.n_vehicles - 1

    @property
    def span(self) -> np.ndarray:
        """Link lengths i - j."""
        return self.follower - self.source

    @property
    def grid_size(self) -> int:
        """Number G of design points the gains are vectorised over."""
        return self.alpha.shape[1]

    @property
    def phi(self) -> np.ndarray:
        """phi_ij = alpha_ij V'(h*) / (i - j) (2.20), shape (L, G)."""
        return self.alpha * (self.vprime / self.span)[:, None]

    @property
    def kappa(self) -> np.ndarray:
        """kappa_ij = alpha_ij + beta_ij (2.20), shape (L, G)."""
        return self.alpha + self.beta

    def links_of(self, i: int) -> np.ndarray:
        """Row indices of the links of follower i."""
        return np.flatnonzero(self.follower == i)

    def with_gains(self, rows, alpha, beta) -> "LinearNetwork":
        """A copy whose links ``rows`` all get gains (alpha, beta) (scalars or arrays over the grid)."""
        alpha = np.atleast_1d(np.asarray(alpha, dtype=float)).ravel()
        beta = np.atleast_1d(np.asarray(beta, dtype=float)).ravel()
        g = max(alpha.size, beta.size, self.grid_size)
        A = np.broadcast_to(self.alpha, (len(self.follower), g)).copy()
        B = np.broadcast_to(self.beta, (len(self.follower), g)).copy()
        rows = np.atleast_1d(rows)
        A[rows] = np.broadcast_to(alpha, (g,))
        B[rows] = np.broadcast_to(beta, (g,))
        return replace(self, alpha=A, beta=B)

    def take(self, points) -> "LinearNetwork":
        """The sub-grid of design points ``points`` (a slice or index array)."""
        pick = lambda x: x if x.shape[1] == 1 else x[:, points]  # noqa: E731
        return replace(self, alpha=pick(self.alpha), beta=pick(self.beta))

    def ccc_links(self, span: int) -> np.ndarray:
        """Rows of the links of length ``span`` whose follower is a CCC vehicle (kind 'ccc'/'truck')."""
        ccc = np.array([self.kinds[i] in CCC_KINDS for i in self.follower], dtype=bool) if self.kinds \
            else np.ones(len(self.follower), dtype=bool)
        return np.flatnonzero(ccc & (self.span == span))

    @classmethod
    def from_links(cls, links, vprime: float, n_vehicles: int | None = None,
                   kinds: tuple[str, ...] = ()) -> "LinearNetwork":
        """Build from (follower, source, alpha, beta, delay) tuples with one V'(h*) for every vehicle."""
        links = sorted(links, key=lambda lk: (lk[0], -lk[1]))
        arr = np.array(links, dtype=float).reshape(-1, 5)
        n = int(n_vehicles if n_vehicles is not None else arr[:, 0].max() + 1)
        missing = sorted(set(range(1, n)) - set(arr[:, 0].astype(int).tolist()))
        if missing:
            raise ValueError(f"vehicles[{missing[0]}].links: a follower without links")
        if np.any(arr[:, 1] >= arr[:, 0]) or np.any(arr[:, 1] < 0):
            raise ValueError("links: every link must point forward (0 <= source < follower)")
        return cls(n_vehicles=n, follower=arr[:, 0].astype(int), source=arr[:, 1].astype(int),
                   alpha=arr[:, 2:3].copy(), beta=arr[:, 3:4].copy(), delay=arr[:, 4].copy(),
                   vprime=np.full(len(arr), float(vprime)), kinds=kinds)

    @classmethod
    def from_network(cls, network: Network, v_star: float | None = None, check: bool = True) -> "LinearNetwork":
        """Linearise a scenario (2.18)-(2.20) at :func:`equilibrium_gaps` (h_star, else the head's v*, or the
        given ``v_star``): link (i, j) gets V_i'(h_ij*), the slope of follower i's range policy at the average
        (2.15) of the equilibrium gaps between j and i (h* itself when all gaps are equal).

        ``check=False`` skips :func:`check_theory` (the roots of a network outside it still exist; the caller
        judges it); replayed vehicles (no law) then contribute no rows.

        Raises:
            NetworkError: no equilibrium, no follower, or (``check``) a vehicle violating :func:`check_theory`.
        """
        gaps = equilibrium_gaps(network, v_star)
        if check:
            check_theory(network, gaps)
        rows = []
        for veh in network.vehicles[1:]:
            for lk in veh.links:
                h_ij = float(np.mean(gaps[lk.source + 1:veh.index + 1]))
                rows.append((veh.index, lk.source, lk.alpha, lk.beta, lk.delay, veh.range_policy.slope(h_ij)))
        rows.sort(key=lambda r: (r[0], -r[1]))
        arr = np.array(rows, dtype=float)
        return cls(n_vehicles=len(network.vehicles), follower=arr[:, 0].astype(int),
                   source=arr[:, 1].astype(int), alpha=arr[:, 2:3].copy(), beta=arr[:, 3:4].copy(),
                   delay=arr[:, 4].copy(), vprime=arr[:, 5].copy(),
                   kinds=tuple(v.kind for v in network.vehicles))


def equilibrium_speed(network: Network) -> float:
    """v* [m/s]: the head's mean speed, the uniform flow the chain moves about (Theorem 1).

    constant: its speed; sinusoid: its mean; steps (ramps between the points) and csv: the time average over
    [0, duration] as the sim drives the head; a replayed head: its recorded mean speed over [start, start +
    duration]. The mean rather than the initial speed: a recorded leader may start at rest (the OpenACC
    handling file), where V'(h_st) = 0 leaves nothing to linearise.
    """
    head = network.vehicles[0]
    if head.kind == "replay":
        from ..io.openacc import read_openacc     # reads the recording: only replay scenarios pay for it
        rec = read_openacc(head.replay.path)
        t = rec.time - rec.time[0]
        window = (t >= head.replay.start) & (t <= head.replay.start + network.duration)
        return float(np.nanmean(rec.vehicle(head.replay.vehicle).speed[window]))
    p = head.profile.params
    if head.profile.kind == "constant":
        return float(p["speed"])
    if head.profile.kind == "sinusoid":
        return float(p["mean"])
    from ..models.profiles import make_profile
    t = np.linspace(0.0, network.duration, max(2, int(network.duration / 0.1) + 1))
    return float(np.mean(make_profile(head.profile)(t)))


def equilibrium_gaps(network: Network, v_star: float | None = None) -> np.ndarray:
    """Equilibrium gap h*_i of every vehicle to the one ahead (entry 0 NaN) that (2.18)-(2.20) linearise about.

    The file's ``h_star`` for every vehicle when given (and ``v_star`` is not), the design tools' convention;
    otherwise the uniform flow at ``v_star`` (default :func:`equilibrium_speed`), each gap from Theorem 1
    (:func:`~ccc_ros.models.equilibrium.uniform_flow_gaps`: V_i^-1(v*) for a single range policy).

    Raises:
        NetworkError: no h_star and a head at rest on average (V'(h_st) = 0: nothing to linearise about), or
            v* above a follower's v_max.
    """
    if v_star is None and network.h_star is not None:
        return np.r_[np.nan, np.full(len(network.vehicles) - 1, float(network.h_star))]
    v = equilibrium_speed(network) if v_star is None else float(v_star)
    if v <= 0:
        raise NetworkError(f"h_star: missing (the equilibrium gap h* [m] the analysis linearises about), and the "
                           f"head's mean speed {v:g} m/s gives none")
    from ..models.equilibrium import uniform_flow_gaps
    try:
        return uniform_flow_gaps(network, v)
    except ValueError as exc:
        raise NetworkError(f"h_star: missing, and the head's mean speed gives no equilibrium: {exc}") from None


def check_theory(network: Network, gaps: np.ndarray | None = None) -> None:
    """Check what the linear analysis (Theorem 1, 2.20) needs; raise NetworkError naming vehicle and field.

    - an equilibrium (``gaps``, default :func:`equilibrium_gaps`): h_star, which lies in (h_st, h_go) of every
      vehicle (checked by parse_network), or the head's mean speed;
    - there is at least one following vehicle, and every follower follows the law (no replayed vehicle);
    - the predecessor link of every follower has alpha >= 0 and beta >= 0 (Theorem 1 needs alpha > 0;
      alpha = 0 is the boundary (2.61) itself), longer links may have any sign (the paper's diagrams allow
      alpha_n < 0) but sum_j alpha_ij / (i - j) must be > 0, otherwise there is no unique equilibrium
      (D(0) = 0, 2.35) and G_i,0(0) = 1 fails.
    """
    if len(network.vehicles) < 2:
        raise NetworkError("vehicles: only the head vehicle — the analysis needs at least one follower")
    gaps = equilibrium_gaps(network) if gaps is None else gaps
    for veh in network.vehicles[1:]:
        check_vehicle_theory(veh, gaps[veh.index])


def check_vehicle_theory(veh: Vehicle, gap: float) -> None:
    """The conditions of :func:`check_theory` on one follower, ``gap`` its equilibrium gap h*_i [m]."""
    if veh.kind == "replay":
        raise NetworkError(f"vehicles[{veh.index}].kind: 'replay' — a replayed vehicle follows no law, so the "
                           "chain has no transfer function through it")
    for k, lk in enumerate(veh.links):
        if lk.source == veh.index - 1:
            for name in ("alpha", "beta"):
                if getattr(lk, name) < 0:
                    raise NetworkError(
                        f"vehicles[{veh.index}].links[{k}].{name}: {getattr(lk, name)} < 0 — the predecessor "
                        f"link of vehicle {veh.index} needs {name} >= 0 (Theorem 1)")
    if sum(lk.alpha / (veh.index - lk.source) for lk in veh.links) <= 0:
        raise NetworkError(f"vehicles[{veh.index}].links: sum of alpha/(i-j) is <= 0 — vehicle {veh.index} has "
                           "no unique equilibrium (Theorem 1, D(0) = 0 in 2.35)")
    if veh.range_policy.slope(gap) <= 0:
        raise NetworkError(f"vehicles[{veh.index}].range_policy: V'(h*={gap:g}) = 0 (the equilibrium gap is at "
                           "h_st or h_go: no distance feedback to linearise)")


def design_network_dict(data: Any) -> dict:
    """Fill the fields the design tools do not need: the head's profile (constant V(h*)) and kinds."""
    if not isinstance(data, Mapping):
        raise NetworkError(f"scenario: expected a mapping, got {type(data).__name__}")
    data = dict(data)
    vehicles = data.get("vehicles")
    if isinstance(vehicles, list) and vehicles and isinstance(vehicles[0], Mapping):
        head = dict(vehicles[0])
        if "profile" not in head:
            head["profile"] = {"kind": "constant", "speed": 0.0}
        vehicles = [head] + list(vehicles[1:])
        data["vehicles"] = vehicles
    return data


def design_network(data: Any, *, base_dir: str | Path = ".", source: str = "<dict>") -> Network:
    """parse_network for design use: head profile optional (the analysis is about the linearisation).

    Raises:
        NetworkError: naming the vehicle and field.
    """
    net = parse_network(design_network_dict(data), base_dir=base_dir, source=source)
    check_theory(net)
    return net


def load_design_network(path: str | Path, h_star: float | None = None) -> Network:
    """Read a network YAML for the design tools (see :func:`design_network`); ``h_star`` [m] overrides or
    supplies the file's equilibrium gap.

    Raises:
        NetworkError: unreadable file, bad YAML, or a bad field (named with its value).
    """
    path = Path(path)
    data = read_scenario(path)
    if h_star is not None and isinstance(data, Mapping):
        data = {**data, "h_star": h_star}
    try:
        return design_network(data, base_dir=path.parent, source=str(path))
    except NetworkError as exc:
        raise NetworkError(f"{path}: {exc}") from None


def motif_network(n: int, alpha1: float, beta1: float, tau: float, alpha_n: float = 0.0, beta_n: float = 0.0,
                  sigma: float = 0.0, xi: float | None = None, vprime: float = np.pi / 2) -> LinearNetwork:
    """Motif Mn (2.43)-(2.47): human chain 1..n-1 (alpha1, beta1, tau), CCC vehicle n with its predecessor
    link (alpha1, beta1, xi; xi = tau by default) and a link to vehicle 0 (alpha_n, beta_n, sigma).
    n = 1 gives M1 with delay xi (the alpha_n link is then absent)."""
    xi = tau if xi is None else xi
    links = [(j, j - 1, alpha1, beta1, tau) for j in range(1, n)]
    links.append((n, n - 1, alpha1, beta1, xi))
    if n > 1:
        links.append((n, 0, alpha_n, beta_n, sigma))
    kinds = ("head",) + ("human",) * (n - 1) + ("ccc",)
    return LinearNetwork.from_links(links, vprime, n + 1, kinds)
