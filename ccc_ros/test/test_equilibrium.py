"""Theorem 1: the uniform-flow equilibrium is unique and independent of gains, delays and topology."""
import numpy as np
import pytest

from ccc_ros.models.chain import ChainSimulator
from ccc_ros.models.equilibrium import uniform_flow_gaps
from ccc_ros.network import parse_network

RP = {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0}


def chain(links_per_vehicle, v0=20.0):
    vehicles = [{"length": 4.8, "profile": {"kind": "constant", "speed": v0}}]
    for i, links in enumerate(links_per_vehicle, start=1):
        vehicles.append({"length": 4.5, "links": [{"from": j, "alpha": a, "beta": b, "delay": d}
                                                   for j, a, b, d in links]})
    return parse_network({"range_policy": RP, "vehicles": vehicles})


NETWORKS = {
    "human chain": [[(0, 0.6, 0.7, 0.5)], [(1, 0.6, 0.7, 0.5)], [(2, 0.6, 0.7, 0.5)]],
    "ccc union": [[(0, 0.6, 0.7, 0.5)], [(1, 0.6, 0.7, 0.5)], [(2, 0.3, 0.5, 0.5), (1, 0.2, 0.4, 0.2),
                                                               (0, 0.1, 0.3, 0.2)]],
    "other gains": [[(0, 1.0, 0.1, 0.2)], [(1, 0.2, 1.5, 0.9), (0, 0.5, 0.0, 0.1)], [(2, 0.4, 0.4, 0.0)]],
}


@pytest.mark.parametrize("name", NETWORKS)
def test_equilibrium_gap_is_v_inverse_for_every_topology(name):
    net = chain(NETWORKS[name])
    gaps = uniform_flow_gaps(net, 15.0)
    assert np.allclose(gaps[1:], 20.0, atol=1e-9)   # V(20) = 15 for (5, 35, 30)


@pytest.mark.parametrize("name", NETWORKS)
def test_simulated_chain_stays_at_the_equilibrium(name):
    net = chain(NETWORKS[name], v0=15.0)
    sim = ChainSimulator(net, lambda t: 15.0, dt=0.01)
    sim.run(30.0)
    assert np.allclose(sim.gaps(), 20.0, atol=1e-9)
    assert np.allclose(sim.v, 15.0, atol=1e-9)


def test_perturbed_stable_chain_returns_to_the_same_equilibrium():
    net = chain(NETWORKS["ccc union"], v0=15.0)
    s0, v0 = ChainSimulator.initial_state(net, 15.0)
    v0 = v0 + np.array([0.0, 2.0, -1.0, 1.5])
    sim = ChainSimulator(net, lambda t: 15.0, dt=0.01, s0=s0, v0=v0)
    sim.run(200.0)
    assert np.allclose(sim.gaps(), 20.0, atol=1e-3)
