"""`ccc design` sub-commands and input validation (errors name the vehicle and the field)."""
import json
from pathlib import Path

import numpy as np
import pytest
import yaml

from ccc_ros.analysis.linear_network import LinearNetwork, design_network
from ccc_ros.cli.main import main
from ccc_ros.network import NetworkError

RP = {"v_max": 30, "h_st": 5, "h_go": 35}


def m2(alpha2=0.0, beta2=0.8, **top):
    return {"range_policy": RP, "h_star": 20, **top, "vehicles": [
        {"kind": "head"},
        {"kind": "human", "links": [{"from": 0, "alpha": 0.6, "beta": 0.7, "delay": 0.5}]},
        {"kind": "ccc", "links": [{"from": 1, "alpha": 0.6, "beta": 0.7, "delay": 0.5},
                                  {"from": 0, "alpha": alpha2, "beta": beta2, "delay": 0.2}]}]}


def write(tmp_path, data, name="net.yaml"):
    p = tmp_path / name
    p.write_text(yaml.safe_dump(data))
    return str(p)


def test_check_prints_the_verdict_json_and_bode(tmp_path, capsys):
    bode = tmp_path / "bode.png"
    assert main(["design", "check", write(tmp_path, m2()), "--bode", str(bode)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["plant_stable"] is True and out["string_stable"] is True
    assert out["rightmost_root_real"] < 0 and out["sup_gain"] == 1.0 and out["peak_omega"] == 0.0
    assert bode.stat().st_size > 1000
    assert main(["design", "check", write(tmp_path, m2(0.0, 0.0))]) == 1   # a verdict "unstable": exit 1
    out = json.loads(capsys.readouterr().out)
    assert out["string_stable"] is False and abs(out["sup_gain"] - 3.0009) < 1e-3 and abs(out["peak_omega"] - 1.449) < 0.01


def test_critical_delay_command(tmp_path, capsys):
    data = {"range_policy": RP, "h_star": 20, "vehicles": [
        {"kind": "head"}, {"kind": "ccc", "links": [{"from": 0, "alpha": 0.6, "beta": 0.7, "delay": 0.2}]}]}
    assert main(["design", "critical-delay", write(tmp_path, data)]) == 0
    out = json.loads(capsys.readouterr().out)
    assert abs(out["xi_cr"] - 1 / np.pi) < 1e-12
    assert abs(out["anchor_plus"]["beta1"] - 2.5) < 1e-12 and out["anchor_plus"]["alpha1"] == 0
    assert abs(out["anchor_minus"]["alpha1"] - 2 * (np.pi / 2 - out["anchor_minus"]["beta1"])) < 1e-12


def test_diagram_command_writes_png_and_json(tmp_path, capsys):
    out_dir = tmp_path / "d"
    rc = main(["design", "diagram", write(tmp_path, m2()), "--vary", "2", "--out", str(out_dir),
               "--points", "40", "30", "--no-progress"])
    assert rc == 0
    d = json.loads((out_dir / "diagram.json").read_text())
    assert (out_dir / "diagram.png").stat().st_size > 1000
    assert len(d["beta"]) == 40 and len(d["alpha"]) == 30 and d["motif"] == "M2" and d["links"] == [[2, 0]]
    plant, string = np.array(d["plant_stable"]), np.array(d["string_stable"])
    assert plant.shape == (30, 40) and string.any() and not (string & ~plant).any()
    kinds = {c["kind"] for c in d["curves"]}
    assert kinds == {"plant", "string"} and all(len(c["points"]) > 0 for c in d["curves"])
    # gains I = (beta2, alpha2) = (0.8, 0) is inside the string-stable domain (Fig. 2.8 a)
    jb, ja = np.argmin(np.abs(np.array(d["beta"]) - 0.8)), np.argmin(np.abs(np.array(d["alpha"]) - 0.0))
    assert string[ja, jb]


@pytest.mark.parametrize("mutate,match", [
    (lambda d: d["vehicles"][2]["links"].__setitem__(1, {"from": 3, "alpha": 0, "beta": 0, "delay": 0.2}),
     r"vehicles\[2\]\.links\[1\]\.from: 3 is not a vehicle ahead"),
    (lambda d: d["vehicles"][1]["links"][0].__setitem__("alpha", -0.6), r"vehicles\[1\]\.links\[0\]\.alpha: -0\.6 < 0"),
    (lambda d: d["vehicles"][2]["links"][0].__setitem__("beta", -0.1), r"vehicles\[2\]\.links\[0\]\.beta"),
    (lambda d: d.__setitem__("h_star", 40), r"h_star: 40.*vehicle 0"),
    (lambda d: d.pop("h_star"), r"h_star: missing"),
    (lambda d: d.__setitem__("vehicles", []), r"vehicles: \[\] must be a non-empty list"),
    (lambda d: d.__setitem__("vehicles", d["vehicles"][:1]), r"vehicles: only the head"),
    (lambda d: d["vehicles"][2]["links"][1].__setitem__("alpha", -2.0),
     r"vehicles\[2\]\.links: sum of alpha/\(i-j\) is <= 0"),
    (lambda d: d["vehicles"][2]["links"].pop(0), r"vehicles\[2\]\.links: .*no link from the predecessor 1"),
])
def test_bad_input_names_vehicle_and_field(tmp_path, capsys, mutate, match):
    data = m2()
    mutate(data)
    with pytest.raises(NetworkError, match=match):
        LinearNetwork.from_network(design_network(data))
    assert main(["design", "check", write(tmp_path, data)]) == 2
    err = capsys.readouterr().err
    assert "ccc design: error:" in err and "net.yaml" in err


def test_vary_without_ccc_link_is_an_error(tmp_path, capsys):
    assert main(["design", "diagram", write(tmp_path, m2()), "--vary", "3", "--out", str(tmp_path / "x")]) == 2
    assert "no CCC vehicle" in capsys.readouterr().err
    assert not Path(tmp_path / "x").exists()


def test_h_star_option_supplies_the_equilibrium(tmp_path, capsys):
    data = m2()
    data.pop("h_star")
    path = write(tmp_path, data)
    assert main(["design", "check", path]) == 2 and "h_star: missing" in capsys.readouterr().err
    assert main(["design", "check", path, "--h-star", "20"]) == 0
    assert json.loads(capsys.readouterr().out)["string_stable"] is True
    assert main(["design", "check", path, "--h-star", "36"]) == 2
    assert "h_star: 36" in capsys.readouterr().err
