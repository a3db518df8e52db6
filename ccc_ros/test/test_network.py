"""Scenario / network files: a bad field is rejected with its name and value."""
import copy
from pathlib import Path

import pytest
import yaml

from ccc_ros.network import NetworkError, load_network, parse_network

REPO = Path(__file__).resolve().parents[2]
GOOD = {
    "range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0},
    "vehicles": [{"length": 4.8, "broadcasts": True, "profile": {"kind": "constant", "speed": 20.0}},
                 {"length": 4.5, "links": [{"from": 0, "alpha": 0.5, "beta": 0.7, "delay": 0.8}]},
                 {"kind": "truck", "links": [{"from": 1, "alpha": 0.3, "beta": 0.5, "delay": 0.5},
                                             {"from": 0, "alpha": 0.2, "beta": 0.2, "delay": 0.2}]}],
    "channel": {"latency": 0.0, "jitter": 0.0, "loss": 0.0, "range": 1000.0},
    "duration": 30.0, "seed": 1,
}


def broken(path, value):
    data = copy.deepcopy(GOOD)
    node = data
    for key in path[:-1]:
        node = node[key]
    if value is KeyError:
        del node[path[-1]]
    else:
        node[path[-1]] = value
    return data


def test_the_good_file_parses_and_sorts_links_nearest_first():
    net = parse_network(GOOD)
    assert [lk.source for lk in net.truck.links] == [1, 0]
    assert net.broadcasters == [0, 2]     # the truck broadcasts unless told not to


def test_several_trucks_are_one_scenario_each_a_broadcaster_unless_told_not_to():
    data = copy.deepcopy(GOOD)
    data["vehicles"].append({"kind": "truck", "length": 12.0, "broadcasts": False,
                             "links": [{"from": 2, "alpha": 0.3, "beta": 0.5, "delay": 0.5}]})
    net = parse_network(data)
    assert [v.index for v in net.trucks] == [2, 3]
    assert net.truck.index == 2
    assert net.broadcasters == [0, 2]


@pytest.mark.parametrize("path, value, message", [
    (["bogus"], 1, r"scenario\.bogus: unknown key"),
    (["vehicles", 1, "colour"], "red", r"vehicles\[1\]\.colour: unknown key"),
    (["duration"], "long", r"duration: 'long' is not a number"),
    (["vehicles", 1, "links", 0, "delay"], -0.1, r"vehicles\[1\]\.links\[0\]\.delay: -0\.1 must be >= 0"),
    (["channel", "loss"], 1.5, r"channel\.loss: 1\.5 must be <= 1"),
    (["channel", "loss"], -0.1, r"channel\.loss: -0\.1 must be >= 0"),
    (["vehicles", 1, "links", 0, "from"], 2, r"vehicles\[1\]\.links\[0\]\.from: 2 is not a vehicle ahead"),
    (["vehicles", 2, "links", 0, "from"], 0, r"vehicles\[2\]\.links\[1\]\.from: 0 appears twice"),
    (["vehicles", 1, "links", 0, "alpha"], float("nan"), r"alpha: nan is not finite"),
    (["vehicles", 0, "profile"], KeyError, r"vehicles\[0\]\.profile: missing"),
    (["range_policy", "h_go"], 4.0, r"range_policy.*h_go: 4\.0 must be > h_st"),
    (["vehicles", 1, "links"], [], r"vehicles\[1\]\.links: .* no link from the predecessor 0"),
    (["perception"], {"method": "magic"}, r"perception\.method: 'magic' must be one of"),
    (["perception"], {"own_gap_is_traffic": "no"}, r"perception\.own_gap_is_traffic: 'no' must be true or false"),
    (["perception"], {"own_gap": True}, r"perception\.own_gap: unknown key"),
    (["perception"], {"penetration": 1.0}, r"perception\.penetration: 1\.0 must be a number in \[0, 1\)"),
    (["perception"], {"penetration": "half"}, r"perception\.penetration: 'half' must be a number"),
    (["perception"], {"penetration_prior_mean": -0.5}, r"perception\.penetration_prior_mean: -0\.5 must be a number"),
    (["perception"], {"penetration": 0.3, "penetration_prior_mean": 0.1},
     r"perception\.penetration: 0\.3 \(fixed\) and perception\.penetration_prior_mean: 0\.1 \(learnt\) exclude"),
])
def test_bad_fields_are_named_with_their_value(path, value, message):
    with pytest.raises(NetworkError, match=message):
        parse_network(broken(path, value))


def test_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(broken(["channel", "loss"], 2.0)))
    with pytest.raises(NetworkError, match=r"bad\.yaml: channel\.loss: 2\.0"):
        load_network(bad)
    (tmp_path / "syntax.yaml").write_text("vehicles: [\n")
    with pytest.raises(NetworkError, match="not valid YAML"):
        load_network(tmp_path / "syntax.yaml")
    with pytest.raises(NetworkError, match="cannot read"):
        load_network(tmp_path / "missing.yaml")


def test_default_scenario_is_the_chapter4_network():
    net = load_network(REPO / "scenarios" / "default.yaml")
    truck = net.truck
    assert truck.index == 3 and net.vehicles[0].length == 4.8
    assert {(lk.source, lk.alpha, lk.beta, lk.delay) for lk in truck.links} == {
        (2, 0.3, 0.5, 0.5), (1, 0.0, 1.0, 0.2), (0, 0.2, 0.2, 0.2)}
    assert (truck.range_policy.h_st, truck.range_policy.h_go, truck.range_policy.v_max) == (5.0, 35.0, 30.0)
    # the recorded profile lives in the repository
    assert Path(net.vehicles[0].profile.params["path"]).is_relative_to(REPO)
