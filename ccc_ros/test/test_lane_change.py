"""Cut-ins and driver overrides in the chain (Fig. 5.6): who follows whom before and after a lane change, the
new uniform flow (Theorem 1), the override's kinematics, and the scenario checks."""
import numpy as np
import pytest

from ccc_ros.models.chain import ChainSimulator
from ccc_ros.network import NetworkError, parse_network

RP = {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0}     # V(20 m) = 15 m/s
V = 15.0


def scenario(cut_in=None, maneuvers=None, n=4, **extra):
    vehicles = [{"length": 4.8, "profile": {"kind": "constant", "speed": V}}]
    for i in range(1, n):
        vehicles.append({"length": 4.5, "links": [{"from": i - 1, "alpha": 0.6, "beta": 0.7, "delay": 0.3}]})
    if cut_in is not None:
        vehicles[1]["cut_in"] = cut_in
    if maneuvers is not None:
        vehicles[2]["maneuvers"] = maneuvers
    vehicles[-1].update(extra)
    return {"range_policy": RP, "vehicles": vehicles}


def test_before_the_cut_in_its_follower_follows_the_vehicle_ahead_of_it():
    net = parse_network(scenario(cut_in={"time": 50.0, "speed": 17.0}))
    sim = ChainSimulator(net, lambda t: V, dt=0.01)
    g = sim.gaps()
    assert np.isnan(g[0]) and np.allclose(g[1:], 20.0, atol=1e-9)      # 0 -> 2 -> 3 in uniform flow
    assert sim.predecessor(2) == 0 and sim.predecessor(3) == 2
    sim.run(40.0)
    assert np.allclose(sim.gaps()[1:], 20.0, atol=1e-9) and np.allclose(sim.v[[0, 2, 3]], V, atol=1e-9)
    # vehicle 1 rides beside the middle of the gap 0 -> 2, at its cut-in speed
    assert sim.s[0] - 4.8 - sim.s[1] == pytest.approx(sim.s[1] - 4.5 - sim.s[2], abs=1e-9)
    assert sim.v[1] == 17.0 and sim.collision is None


def test_after_the_cut_in_the_chain_settles_to_the_new_uniform_flow():
    net = parse_network(scenario(cut_in={"time": 10.0, "speed": 17.0}))
    sim = ChainSimulator(net, lambda t: V, dt=0.01)
    sim.run(10.05)
    assert sim.predecessor(2) == 1
    g = sim.gaps()
    assert g[0] == pytest.approx((20.0 - 4.5) / 2, abs=0.2) and g[1] == pytest.approx(g[0], abs=0.3)
    sim.run(190.0)
    # Theorem 1: every gap is V^-1(15) = 20 m again, whoever is in the lane
    assert np.allclose(sim.gaps(), 20.0, atol=1e-3) and np.allclose(sim.v, V, atol=1e-4)
    assert sim.collision is None


def test_a_link_to_a_vehicle_not_yet_in_the_lane_counts_only_vehicles_in_the_lane():
    d = scenario(cut_in={"time": 100.0, "speed": 15.0})
    d["vehicles"][3]["links"].append({"from": 1, "alpha": 0.2, "beta": 0.3, "delay": 0.3})
    d["vehicles"][3]["links"].append({"from": 0, "alpha": 0.1, "beta": 0.2, "delay": 0.3})
    sim = ChainSimulator(parse_network(d), lambda t: V, dt=0.01)
    rows = sorted((int(f), int(j), float(n), round(float(ls), 9))
                  for f, j, n, ls in zip(sim._follower, sim._source, sim._n, sim._lsum))
    # vehicle 3: links from 2 (n 1) and from 0 (n 2, lengths of 0 and 2); the link from 1 folds onto 0
    assert [r for r in rows if r[0] == 3] == [(3, 0, 2.0, 4.8 + 4.5), (3, 2, 1.0, 4.5)]
    sim.run(60.0)
    assert np.allclose(sim.gaps()[1:], 20.0, atol=1e-9)      # (2.15) keeps the equilibrium exact
    sim.run(41.0)
    rows = sorted((int(f), int(j), float(n)) for f, j, n in zip(sim._follower, sim._source, sim._n))
    assert [r for r in rows if r[0] == 3] == [(3, 0, 3.0), (3, 1, 2.0), (3, 2, 1.0)]


def test_a_maneuver_sets_the_acceleration_for_its_interval():
    net = parse_network(scenario(maneuvers=[{"start": 20.0, "end": 26.0, "accel": -0.4}]))
    sim = ChainSimulator(net, lambda t: V, dt=0.01)
    out = sim.run(40.0, record_every=10)
    t, v2 = out["t"], out["v"][:, 2]
    assert np.allclose(v2[t < 19.95], V, atol=1e-9)
    assert v2[np.argmin(np.abs(t - 25.9))] == pytest.approx(V - 0.4 * 5.9, abs=0.005)
    a = np.diff(v2) / 0.1
    inside = (t[1:] > 20.2) & (t[1:] < 25.9)
    assert np.allclose(a[inside], -0.4, atol=1e-9)
    assert v2[-1] > V - 2.4 + 1.0             # the law takes over again after 26 s


@pytest.mark.parametrize("patch, field", [
    ({"cut_in": {"time": 5.0}}, "vehicles[1].cut_in.speed"),
    ({"cut_in": {"time": 0.0, "speed": 5.0}}, "vehicles[1].cut_in.time"),
    ({"cut_in": {"time": 5.0, "speed": -1.0}}, "vehicles[1].cut_in.speed"),
    ({"cut_in": {"time": 5.0, "speed": 5.0, "lane": 2}}, "vehicles[1].cut_in.lane"),
    ({"maneuvers": [{"start": 5.0, "end": 5.0, "accel": -1}]}, "vehicles[1].maneuvers[0].end"),
    ({"maneuvers": [{"start": 5.0, "end": 9.0, "accel": float("nan")}]}, "vehicles[1].maneuvers[0].accel"),
    ({"maneuvers": [{"start": 5.0, "end": 9.0, "accel": -1}, {"start": 8.0, "end": 10.0, "accel": 1}]},
     "vehicles[1].maneuvers[1].start"),
    ({"maneuvers": {"start": 5.0}}, "vehicles[1].maneuvers"),
    ({"cut_in": {"time": 5.0, "speed": 5.0}, "initial_gap": 20.0}, "vehicles[1].initial_gap"),
])
def test_bad_lane_change_fields_are_named(patch, field):
    d = scenario()
    d["vehicles"][1].update(patch)
    with pytest.raises(NetworkError, match=field.replace("[", r"\[").replace("]", r"\]")):
        parse_network(d)


def test_a_cut_in_needs_a_gap_and_a_driver():
    d = scenario()
    d["vehicles"][3]["cut_in"] = {"time": 5.0, "speed": 10.0}        # nobody behind it
    with pytest.raises(NetworkError, match=r"vehicles\[3\].cut_in: no vehicle behind"):
        parse_network(d)
    d = scenario(kind="truck")
    d["vehicles"][3]["cut_in"] = {"time": 5.0, "speed": 10.0}
    with pytest.raises(NetworkError, match=r"vehicles\[3\].cut_in: a truck vehicle cannot cut in"):
        parse_network(d)
    d = scenario()
    d["vehicles"][0]["maneuvers"] = [{"start": 1.0, "end": 2.0, "accel": -1.0}]
    with pytest.raises(NetworkError, match=r"vehicles\[0\].maneuvers: a head vehicle"):
        parse_network(d)
