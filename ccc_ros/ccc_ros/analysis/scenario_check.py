"""The design check of a scenario before it runs: the chapter-2 verdicts of ``ccc design check`` on its network.

One implementation: the network is linearised by :meth:`LinearNetwork.from_network` at
:func:`~.linear_network.equilibrium_gaps` (the file's h_star, else the uniform flow at the head's mean speed v*,
:func:`~.linear_network.equilibrium_speed`), plant stability is :func:`~.roots.plant_stability` (Theorem 3, 2.31)
and string stability :func:`~.string_stability.string_stability` (Theorem 4, 2.33), exactly as ``ccc design
check`` calls them.

- **Plant stability of the truck** decides whether the run may start. The network (2.18) is block lower
  triangular, so the truck's own characteristic function d_i(s) = s^2 + sum_k (kappa_ik s + phi_ik) e^{-s xi_ik}
  (the denominator of 2.23) is what its configured links, delays and range policy (V' at its equilibrium gap,
  2.20) decide; the vehicles ahead do not enter it. A rightmost root with Re >= 0 refuses the run.
- **Head-to-tail string stability** of the configured network (sup_w |G_n,0(jw)| < 1 with the whole chain plant
  stable, as ``ccc design check``): only reported; the traffic ahead of the truck is the scenario's, not a
  design choice, and a string-unstable chain is what many scenarios study (chain41: sup 2.36).
- **Perception mode** (``planning.mode: perception``): the truck's V2V links are slots keyed by link length,
  filled with whichever broadcaster perception finds at that length. d_i does not depend on who fills a slot
  (phi divides by the slot's length, its gains and delay are the slot's), only on which slots are filled, and
  every filling happens: none at the start (the slots fill after perception converges) and after a perception
  timeout, all in the designed state. So every filling, from the radar link alone to all slots, must be plant
  stable; the verdict is the worst filling's. String stability is that of the configured topology (slot n
  filled with vehicle i - n).
- **Replayed traffic** (kind ``replay``): the recorded vehicles follow no law, so there is no G_n,0 (string
  stability None) and the truck is linearised at the recorded head's mean speed.

The predecessor-link conditions of Theorem 1 (alpha, beta >= 0, sum_j alpha_ij/(i - j) > 0) on the truck raise
:class:`~ccc_ros.network.NetworkError` naming the link and value, as ``ccc design check`` does: outside them the
analysis has no equilibrium to judge.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from itertools import combinations

import numpy as np

from ..network import Network, NetworkError
from .linear_network import LinearNetwork, check_theory, check_vehicle_theory, equilibrium_gaps, equilibrium_speed
from .roots import STABILITY_TOL, plant_stability
from .string_stability import string_stability


class UnstableDesignError(NetworkError):
    """The truck's configured links are not plant stable (Theorem 3); the message names the rightmost root."""


@dataclass
class DesignCheck:
    """The verdicts of the check; ``rightmost_root`` is the truck's (of its worst slot filling in perception
    mode, whose V2V sources in use are ``filled``)."""

    vehicle: int
    plant_stable: bool
    rightmost_root: complex
    filled: tuple[int, ...] | None
    string_stable: bool | None
    sup_gain: float | None
    peak_omega: float | None
    tail: int
    v_star: float | None
    h_star: float
    string_note: str | None = None
    links: list[str] = field(default_factory=list)

    def as_dict(self) -> dict:
        """The ``design_check`` entry of summary.json."""
        return {"vehicle": self.vehicle, "plant_stable": self.plant_stable,
                "rightmost_root": [float(self.rightmost_root.real), float(self.rightmost_root.imag)],
                "slots_filled": list(self.filled) if self.filled is not None else None,
                "string_stable": self.string_stable, "sup_gain": self.sup_gain, "peak_omega": self.peak_omega,
                "tail": self.tail, "v_star_mps": self.v_star, "h_star_m": self.h_star,
                "string_note": self.string_note}

    def refusal(self) -> str:
        """Why the run is refused: the truck, its rightmost root, the equilibrium and its links."""
        z = self.rightmost_root
        at = f"v* = {self.v_star:.3g} m/s, " if self.v_star is not None else ""
        slots = (f" with the V2V slots of {list(self.filled) or 'none'} filled" if self.filled is not None else "")
        return (f"vehicles[{self.vehicle}] (the truck): its links are not plant stable{slots}: rightmost "
                f"characteristic root {z.real:.4g} {'+-'[z.imag < 0]} {abs(z.imag):.4g}j has Re >= 0 "
                f"(Theorem 3, 2.31; linearised at {at}h* = {self.h_star:.3g} m); links: {'; '.join(self.links)}")

    def warnings(self) -> list[str]:
        """What is reported but not refused: a string-unstable network, or why string stability was not judged."""
        if self.string_stable is None:
            return [f"head-to-tail string stability not checked: {self.string_note}"]
        if not self.string_stable:
            return [f"the network is not head-to-tail string stable (Theorem 4, 2.33): sup |G_{self.tail},0(jw)| "
                    f"= {self.sup_gain:.4g} at w = {self.peak_omega:.3g} rad/s"
                    + (f"; {self.string_note}" if self.string_note else "")]
        return []


def link_descriptions(network: Network, vehicle: int) -> list[str]:
    """The links of ``vehicle`` as 'vehicles[i].links[k]: from j via radar, alpha a, beta b, delay d' (the
    refusal names every value that enters d_i)."""
    veh = network.vehicles[vehicle]
    return [f"vehicles[{vehicle}].links[{k}]: from {lk.source} via {lk.via}, alpha {lk.alpha:g}, beta {lk.beta:g}, "
            f"delay {lk.delay:g}" for k, lk in enumerate(veh.links)]


def slot_fillings(network: Network, vehicle: int, slots: bool) -> list[tuple[int, ...]]:
    """The sets of V2V link rows (indices into the vehicle's links) that can be in use at once: all of them
    (configured links), or in perception mode every subset of the slots, from none to all."""
    v2v = [k for k, lk in enumerate(network.vehicles[vehicle].links) if lk.via == "v2v"]
    if not slots:
        return [tuple(v2v)]
    return [c for r in range(len(v2v) + 1) for c in combinations(v2v, r)]


def truck_plant_stability(lin: LinearNetwork, network: Network, vehicle: int,
                          fillings: list[tuple[int, ...]]) -> tuple[complex, tuple[int, ...]]:
    """Rightmost root of the truck's d_i(s) (2.31) over the slot ``fillings`` and the filling that has it.

    An empty slot is a term the planner leaves out of (2.12); with alpha = beta = 0 its kappa and phi (2.20)
    vanish and so does its term of d_i, so each filling is the same network with those gains zeroed.
    """
    rows = lin.links_of(vehicle)        # sorted nearest source first, like Vehicle.links
    v2v = [k for k, lk in enumerate(network.vehicles[vehicle].links) if lk.via == "v2v"]
    worst, worst_fill = None, ()
    for fill in fillings:
        empty = [rows[k] for k in v2v if k not in fill]
        sub = lin.with_gains(empty, 0.0, 0.0) if empty else lin
        z = complex(plant_stability(sub).roots[vehicle][0])
        if worst is None or z.real > worst.real:
            worst, worst_fill = z, fill
    return worst, worst_fill


def scenario_design_check(network: Network, slots: bool = False, truck: int | None = None) -> DesignCheck:
    """The check of ``network``'s truck ``truck`` (vehicle index; default the first) (plant) and of the whole
    configured network (string); ``slots``: the truck plans in perception mode (see the module docstring).

    Raises:
        NetworkError: no truck, no equilibrium, or the truck's links outside Theorem 1 (link named with value).
    """
    truck = network.truck_at(truck, "to check")
    v_star = None if network.h_star is not None else equilibrium_speed(network)
    gaps = equilibrium_gaps(network, v_star)
    check_vehicle_theory(truck, gaps[truck.index])
    lin = LinearNetwork.from_network(network, v_star, check=False)
    fillings = slot_fillings(network, truck.index, slots)
    root, fill = truck_plant_stability(lin, network, truck.index, fillings)
    v2v_sources = {k: lk.source for k, lk in enumerate(truck.links)}
    check = DesignCheck(vehicle=truck.index, plant_stable=bool(root.real < -STABILITY_TOL), rightmost_root=root,
                        filled=tuple(v2v_sources[k] for k in fill) if slots else None,
                        string_stable=None, sup_gain=None, peak_omega=None, tail=len(network.vehicles) - 1,
                        v_star=v_star,
                        h_star=float(gaps[truck.index]), links=link_descriptions(network, truck.index))
    try:
        check_theory(network, gaps)
    except NetworkError as exc:
        check.string_note = str(exc)
        return check
    res = string_stability(lin)
    check.string_stable, check.sup_gain, check.peak_omega = res.string_stable, res.sup_gain, res.peak_omega
    if not res.plant_stable:
        check.string_note = (f"vehicle {res.plant.vehicle} is not plant stable (rightmost root "
                             f"{res.plant.rightmost_root:.4g})")
    return check


__all__ = ["DesignCheck", "UnstableDesignError", "scenario_design_check", "slot_fillings", "truck_plant_stability",
           "link_descriptions"]
