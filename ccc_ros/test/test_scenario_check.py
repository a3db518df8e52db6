"""The design check ``ccc run`` does at load (analysis.scenario_check via launch.graph.design_check)."""
import copy
import json
import time
from pathlib import Path

import numpy as np
import pytest

from ccc_ros.analysis.linear_network import LinearNetwork, equilibrium_gaps, equilibrium_speed
from ccc_ros.analysis.scenario_check import UnstableDesignError, scenario_design_check, slot_fillings
from ccc_ros.cli.main import main
from ccc_ros.launch.graph import design_check
from ccc_ros.models.profiles import make_profile
from ccc_ros.network import NetworkError, load_network, parse_network, read_scenario

REPO = Path(__file__).resolve().parents[2]
DEFAULT = REPO / "scenarios" / "default.yaml"
EXCERPT = REPO / "ccc_ros" / "test" / "data" / "openacc" / "short4_v1-4_45s.csv"


def default_with(**truck_link0):
    """default.yaml with the truck's predecessor link changed."""
    data = copy.deepcopy(read_scenario(DEFAULT))
    data["vehicles"][3]["links"][0].update(truck_link0)
    return parse_network(data, base_dir=DEFAULT.parent, source="default_variant")


def test_default_is_plant_stable_with_the_numbers_of_ccc_design_check(capsys):
    t0 = time.perf_counter()
    check = design_check(load_network(DEFAULT), DEFAULT)
    elapsed = time.perf_counter() - t0
    assert main(["design", "check", str(DEFAULT)]) == 0
    ours, theirs = check.as_dict(), json.loads(capsys.readouterr().out)
    assert ours["plant_stable"] and theirs["plant_stable"]
    assert ours["string_stable"] is theirs["string_stable"] is True
    assert (ours["sup_gain"], ours["peak_omega"]) == (theirs["sup_gain"], theirs["peak_omega"]) == (1.0, 0.0)
    # the truck's own rightmost root, not right of the network's (vehicles 1-2 have the rightmost one)
    assert ours["rightmost_root"][0] == pytest.approx(-0.2746, abs=1e-4)
    assert ours["rightmost_root"][0] <= theirs["rightmost_root_real"] == pytest.approx(-0.1764, abs=1e-4)
    assert ours["v_star_mps"] == pytest.approx(22.089, abs=1e-3) and ours["h_star_m"] == pytest.approx(24.15, abs=0.01)
    assert elapsed < 2.0


def test_the_equilibrium_is_the_heads_mean_speed_at_theorem1_gaps():
    net = load_network(DEFAULT)
    t = np.linspace(0.0, net.duration, 3001)
    assert equilibrium_speed(net) == pytest.approx(make_profile(net.vehicles[0].profile)(t).mean(), abs=1e-3)
    gaps = equilibrium_gaps(net)
    lin = LinearNetwork.from_network(net)
    # vehicle 1 follows only the head: V_1(h_1*) = v*, and its link slope is V_1'(h_1*) (2.20)
    v1 = net.vehicles[1].range_policy
    assert v1.speed(gaps[1]) == pytest.approx(equilibrium_speed(net), abs=1e-9)
    assert lin.vprime[lin.links_of(1)][0] == pytest.approx(v1.slope(gaps[1]))
    # with h_star in the file, every gap is h* (the design files' convention), as before
    data = {**read_scenario(DEFAULT), "h_star": 20.0}
    fixed = parse_network(data, base_dir=DEFAULT.parent)
    assert np.all(equilibrium_gaps(fixed)[1:] == 20.0)


def test_a_plant_unstable_truck_is_refused_naming_its_rightmost_root():
    net = default_with(alpha=3.0)
    with pytest.raises(UnstableDesignError, match=r"vehicles\[3\] \(the truck\): its links are not plant stable: "
                                                  r"rightmost characteristic root 0\.4733 \+ 3\.51j has Re >= 0") as e:
        design_check(net, Path("x.yaml"))
    assert "vehicles[3].links[0]: from 2 via radar, alpha 3, beta 0.5, delay 0.5" in str(e.value)
    assert isinstance(e.value, NetworkError)            # ccc run's exit 2
    check = design_check(net, Path("x.yaml"), allow_unstable=True)
    assert check.as_dict()["plant_stable"] is False
    assert check.as_dict()["rightmost_root"] == pytest.approx([0.4733, 3.5101], abs=1e-4)


def test_a_negative_predecessor_beta_is_refused_with_field_and_value():
    with pytest.raises(NetworkError, match=r"vehicles\[3\]\.links\[0\]\.beta: -5\.0 < 0 — the predecessor link"):
        design_check(default_with(beta=-5.0), Path("x.yaml"), allow_unstable=True)


def test_a_string_unstable_network_is_reported_not_refused(capsys):
    net = load_network(REPO / "scenarios" / "chain41.yaml")
    check = design_check(net, Path("chain41.yaml"))
    assert check.plant_stable and check.string_stable is False
    assert check.sup_gain == pytest.approx(2.356, abs=1e-3)
    assert "design check: warning: chain41.yaml: the network is not head-to-tail string stable" in \
        capsys.readouterr().err


def test_perception_mode_checks_every_slot_filling():
    net = load_network(REPO / "scenarios" / "perception_5_6_cut_in.yaml")
    # links sorted nearest first: [from 3 radar, from 1 v2v, from 0 v2v] -> slots are rows 1 and 2
    assert slot_fillings(net, 4, slots=True) == [(), (1,), (2,), (1, 2)]
    assert slot_fillings(net, 4, slots=False) == [(1, 2)]
    check = scenario_design_check(net, slots=True)
    configured = scenario_design_check(net, slots=False)
    assert check.plant_stable and check.filled == ()          # the radar link alone is the least damped
    assert check.rightmost_root.real > configured.rightmost_root.real


def test_an_empty_slot_that_destabilises_the_truck_refuses_perception_mode():
    data = copy.deepcopy(read_scenario(DEFAULT))
    data["vehicles"][3]["links"][0].update(alpha=2.0, beta=0.0)     # unstable alone, damped by the V2V links
    data["vehicles"][3]["links"][1].update(beta=1.5)
    net = parse_network(data, base_dir=DEFAULT.parent)
    assert scenario_design_check(net, slots=False).plant_stable
    check = scenario_design_check(net, slots=True)
    assert not check.plant_stable and check.filled == ()
    assert check.rightmost_root.real == pytest.approx(0.1737, abs=1e-4)
    with pytest.raises(UnstableDesignError, match=r"with the V2V slots of none filled"):
        design_check(net, Path("x.yaml"), links="perception")


def test_replayed_traffic_checks_the_truck_only():
    src = {"path": str(EXCERPT), "vehicle": 1}
    net = parse_network({"vehicles": [{"kind": "replay", "source": src},
                                      {"kind": "replay", "source": {**src, "vehicle": 2}},
                                      {"kind": "truck", "links": [{"from": 1, "alpha": 0.4, "beta": 0.5,
                                                                   "delay": 0.3}]}], "duration": 40.0})
    check = scenario_design_check(net)
    assert check.plant_stable and check.string_stable is None and "replay" in check.string_note
    assert 0 < check.v_star < 30
