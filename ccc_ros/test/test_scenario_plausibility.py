"""Scenario loading: unreadable / binary files and implausible values are refused naming the file, field and value."""
import copy
import os
import random
from pathlib import Path

import pytest
import yaml

from ccc_ros import network as nw
from ccc_ros.network import NetworkError, load_network, parse_network

REPO = Path(__file__).resolve().parents[2]
GOOD = {
    "range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0},
    "vehicles": [{"length": 4.8, "broadcasts": True, "profile": {"kind": "constant", "speed": 20.0}},
                 {"length": 4.5, "links": [{"from": 0, "alpha": 0.5, "beta": 0.7, "delay": 0.8}]},
                 {"kind": "truck", "links": [{"from": 1, "alpha": 0.3, "beta": 0.5, "delay": 0.5},
                                             {"from": 0, "alpha": 0.2, "beta": 0.2, "delay": 0.2}]}],
    "duration": 30.0,
}


def with_value(path, value, base=GOOD):
    data = copy.deepcopy(base)
    node = data
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    return data


def test_a_binary_file_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "random.yaml"
    path.write_bytes(random.Random(22).randbytes(4096))
    with pytest.raises(NetworkError, match=r"random\.yaml: not a UTF-8 text file"):
        load_network(path)


def test_latin1_text_and_a_folder_are_refused_naming_the_file(tmp_path):
    latin = tmp_path / "latin1.yaml"
    latin.write_bytes("name: caf\xe9\n".encode("latin-1"))
    with pytest.raises(NetworkError, match=r"latin1\.yaml: not a UTF-8 text file \(byte 0xe9 at offset 9\)"):
        load_network(latin)
    with pytest.raises(NetworkError, match=f"{tmp_path.name}: cannot read"):
        load_network(tmp_path)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_an_unreadable_file_is_refused_naming_the_file(tmp_path):
    path = tmp_path / "locked.yaml"
    path.write_text(yaml.safe_dump(GOOD))
    path.chmod(0)
    with pytest.raises(NetworkError, match=r"locked\.yaml: cannot read"):
        load_network(path)


# the four values, then one of every other kind of field a user can set to an absurd value
@pytest.mark.parametrize("path, value, message", [
    (["vehicles", 2, "links", 0, "alpha"], 1e9, r"vehicles\[2\]\.links\[0\]\.alpha: 1000000000\.0 is implausible: "
                                                r"\|alpha\| <= 10"),
    (["vehicles", 2, "links", 0, "beta"], -11.0, r"vehicles\[2\]\.links\[0\]\.beta: -11\.0 is implausible"),
    (["vehicles", 2, "links", 1, "delay"], 1e6, r"vehicles\[2\]\.links\[1\]\.delay: 1000000\.0 is implausible: "
                                                r"\|delay\| <= 5"),
    (["vehicles", 0, "profile"], {"kind": "sinusoid", "mean": 20.0, "amplitude": 1e6, "omega": 1.0},
     r"vehicles\[0\]\.profile\.amplitude: 1000000\.0 is implausible: \|amplitude\| <= 45"),
    (["vehicles", 0, "profile"], {"kind": "sinusoid", "mean": 30.0, "amplitude": 20.0, "omega": 1.0},
     r"vehicles\[0\]\.profile: mean \+ amplitude = 50 m/s is implausible: <= 45"),
    (["vehicles", 0, "profile"], {"kind": "sinusoid", "mean": 5.0, "amplitude": 6.0, "omega": 1.0},
     r"vehicles\[0\]\.profile: mean - amplitude = -1 m/s: the head would reverse"),
    (["vehicles", 0, "profile"], {"kind": "sinusoid", "mean": 20.0, "amplitude": 1.0, "omega": 100.0},
     r"profile\.omega: 100\.0 is implausible: \|omega\| <= 10"),
    (["vehicles", 0, "profile"], {"kind": "constant", "speed": 50.0}, r"profile\.speed: 50\.0 is implausible"),
    (["vehicles", 0, "profile"], {"kind": "steps", "times": [0.0, 1e9], "speeds": [20.0, 20.0]},
     r"profile\.times\[1\]: 1000000000\.0 is implausible"),
    (["vehicles", 0, "profile"], {"kind": "steps", "times": [0.0, 10.0], "speeds": [20.0, 300.0]},
     r"profile\.speeds\[1\]: 300\.0 is implausible"),
    (["vehicles", 1, "initial_speed"], 100.0, r"vehicles\[1\]\.initial_speed: 100\.0 is implausible"),
    (["vehicles", 1, "initial_gap"], 1e7, r"vehicles\[1\]\.initial_gap: 10000000\.0 is implausible"),
    (["vehicles", 1, "length"], 500.0, r"vehicles\[1\]\.length: 500\.0 is implausible: \|length\| <= 60"),
    (["vehicles", 1, "sensing_range"], 1e6, r"vehicles\[1\]\.sensing_range: 1000000\.0 is implausible"),
    (["vehicles", 1, "cut_in"], {"time": 10.0, "speed": 99.0}, r"cut_in\.speed: 99\.0 is implausible"),
    (["vehicles", 1, "cut_in"], {"time": 1e12, "speed": 20.0}, r"cut_in\.time: 1000000000000\.0 is implausible"),
    (["vehicles", 1, "maneuvers"], [{"start": 1.0, "end": 2.0, "accel": -50.0}], r"accel: -50\.0 must be >= -15"),
    (["vehicles", 1, "maneuvers"], [{"start": 1.0, "end": 1e9, "accel": -1.0}], r"end: 1000000000\.0 is implausible"),
    (["range_policy", "v_max"], 100.0, r"range_policy\.v_max: 100\.0 is implausible"),
    (["range_policy", "h_go"], 1e5, r"range_policy\.h_go: 100000\.0 is implausible"),
    (["range_policy"], {"v_max": 30.0, "h_st": 5.0, "h_go": 5.5},
     r"range_policy: V'\(h\) up to 94\.2 1/s .* is implausible: <= 5 1/s"),
    (["channel"], {"latency": 60.0}, r"channel\.latency: 60\.0 is implausible"),
    (["channel"], {"jitter": 10.0}, r"channel\.jitter: 10\.0 is implausible"),
    (["channel"], {"range": 1e7}, r"channel\.range: 10000000\.0 is implausible"),
    (["channel"], {"model": "gilbert_elliott", "loss": 0.1, "burst_length": 1e6}, r"burst_length: 1000000\.0"),
    (["radar"], {"rate_hz": 1e4}, r"radar\.rate_hz: 10000\.0 is implausible"),
    (["radar"], {"max_range": 1e5}, r"radar\.max_range: 100000\.0 is implausible"),
    (["duration"], 1e9, r"duration: 1000000000\.0 is implausible"),
    (["dt"], 1.0, r"dt: 1\.0 must be <= 0\.1"),
    (["seed"], 10 ** 30, r"seed: 1000000000000000000000000000000 must be an integer in 0\.\.2147483647"),
])
def test_implausible_values_are_named_with_field_and_value(path, value, message):
    with pytest.raises(NetworkError, match=message):
        parse_network(with_value(path, value))


def test_an_implausible_csv_speed_is_named_with_file_line_and_column(tmp_path):
    (tmp_path / "lead.csv").write_text("time,speed\n0.0,20.0\n0.1,20.5\n0.2,1000000.0\n")
    data = with_value(["vehicles", 0, "profile"], {"kind": "csv", "path": "lead.csv", "column": "speed",
                                                   "time_column": "time"})
    (tmp_path / "s.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(NetworkError, match=r"s\.yaml: vehicles\[0\]\.profile: .*lead\.csv:4: column 'speed': "
                                           r"speed 1000000\.0 is implausible: <= 45 m/s"):
        load_network(tmp_path / "s.yaml")
    (tmp_path / "lead.csv").write_bytes(b"time,speed\n0.0,\xff\xfe\n")
    with pytest.raises(NetworkError, match=r"profile\.path: .*lead\.csv: cannot read as a text CSV"):
        load_network(tmp_path / "s.yaml")


def test_an_attacker_decel_and_start_are_bounded():
    data = copy.deepcopy(GOOD)
    data["security"] = {"sign": True, "attackers": [{"kind": "outsider", "impersonate": 0, "decel": 100.0}]}
    with pytest.raises(NetworkError, match=r"security\.attackers\[0\]\.decel: 100\.0 is implausible"):
        parse_network(data)


def test_values_at_the_limits_load():
    data = copy.deepcopy(GOOD)
    data["vehicles"][2]["links"][1].update(alpha=nw.MAX_GAIN, beta=-nw.MAX_GAIN, delay=nw.MAX_DELAY_S)
    data["vehicles"][0]["profile"] = {"kind": "sinusoid", "mean": 22.5, "amplitude": 22.5, "omega": nw.MAX_OMEGA}
    data["vehicles"][1]["sensing_range"] = float("inf")      # no limit means no limit
    net = parse_network(data)
    assert net.truck.links[1].alpha == nw.MAX_GAIN and net.truck.links[1].delay == nw.MAX_DELAY_S


def test_every_shipped_scenario_loads():
    paths = sorted((REPO / "scenarios").glob("*.yaml"))
    assert len(paths) >= 10
    for path in paths:
        load_network(path)


@pytest.mark.parametrize("case", ["binary", "alpha", "beta", "delay", "amplitude"])
def test_ccc_run_exits_2_naming_file_field_and_value_and_writes_nothing(tmp_path, capsys, case):
    """The issue's inputs through ``ccc run`` (in process: it stops before any node starts). beta = -5 on the
    truck's predecessor link is within |beta| <= 10; the design check at load refuses it (Theorem 1)."""
    from ccc_ros.cli.main import main
    path = tmp_path / "scenario.yaml"
    truck_link = ["vehicles", 2, "links", 0]
    data, message = {
        "binary": (None, r"scenario\.yaml: not a UTF-8 text file"),
        "alpha": (with_value(truck_link + ["alpha"], 1e9), r"vehicles\[2\]\.links\[0\]\.alpha: 1000000000\.0 is "
                                                             r"implausible"),
        "beta": (with_value(truck_link + ["beta"], -5.0), r"vehicles\[2\]\.links\[0\]\.beta: -5\.0 < 0"),
        "delay": (with_value(truck_link + ["delay"], 1e6), r"vehicles\[2\]\.links\[0\]\.delay: 1000000\.0 is "
                                                             r"implausible"),
        "amplitude": (with_value(["vehicles", 0, "profile"], {"kind": "sinusoid", "mean": 20.0, "amplitude": 1e6,
                                                               "omega": 1.0}),
                      r"profile\.amplitude: 1000000\.0 is implausible"),
    }[case]
    if data is None:
        path.write_bytes(random.Random(4096).randbytes(4096))
    else:
        path.write_text(yaml.safe_dump(data))
    bag = tmp_path / "bag"
    assert main(["run", str(path), "--bag", str(bag)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"ccc run: {path}: ")
    assert __import__("re").search(message, err), err
    assert not bag.exists()
