"""Feasible region (Definition 6) and the ``ccc design nonlinear`` command (Fig. 3.2)."""
import argparse
import json

import numpy as np
import yaml

from ccc_ros.analysis.feasible_region import feasible_point, feasible_region
from ccc_ros.analysis.nonlinear_diagram import section34_network_dict, with_link_gains
from ccc_ros.cli.design_nonlinear import add_nonlinear_parser
from ccc_ros.network import parse_network

D_H, D_V = (15.0, 25.0), (0.0, 30.0)


def test_feasible_point_outcomes():
    network = parse_network(section34_network_dict(0.25, 0.25, n_vehicles=5))
    assert feasible_point(network, 25.0, 22.5, D_H, D_V, duration=30.0) == "feasible"  # the equilibrium
    assert feasible_point(network, 21.0, 25.0, D_H, D_V, duration=60.0) == "feasible"  # §3.4's start
    assert feasible_point(network, 25.0, 15.0, D_H, D_V, duration=30.0) == "left_domain"  # opens the gap


def test_feasible_region_grid_shape():
    network = parse_network(section34_network_dict(0.25, 0.25, n_vehicles=5))
    r = feasible_region(network, D_H, D_V, n_h=2, n_v=2, duration=20.0)
    assert r.feasible.shape == (2, 2) and r.reason.shape == (2, 2)
    assert json.dumps(r.as_dict())


def test_with_link_gains_only_touches_ccc_links_of_that_length():
    network = parse_network(section34_network_dict(0.25, 0.25, n_vehicles=7))
    changed = with_link_gains(network, 3, 1.5, -0.5)
    for old, new in zip(network.vehicles, changed.vehicles):
        for a, b in zip(old.links, new.links):
            if new.kind == "ccc" and new.index - a.source == 3:
                assert (b.alpha, b.beta) == (1.5, -0.5)
            else:
                assert a == b


def test_cli_writes_png_and_json(tmp_path):
    f = tmp_path / "net.yaml"
    f.write_text(yaml.safe_dump(section34_network_dict(0.25, 0.25, n_vehicles=7)))
    parser = argparse.ArgumentParser()
    add_nonlinear_parser(parser.add_subparsers())
    out = tmp_path / "out"
    args = parser.parse_args(["nonlinear", str(f), "--vary", "3", "--out", str(out), "--points", "3",
                              "--lmi-points", "2", "--lmi-grid", "3", "--beta-range", "0", "0.5",
                              "--alpha-range", "0", "0.5", "--mark", "B=0.25,0.25", "--no-progress"])
    assert args.func(args) == 0
    data = json.loads((out / "nonlinear_diagram.json").read_text())
    assert (out / "nonlinear_diagram.png").stat().st_size > 1000
    assert np.array(data["masks"]["lmi_plant"]).shape == (3, 3)
    for key in ("linear_plant", "linear_string", "linf_string", "eventual_string"):
        assert key in data["masks"] and key in data["boundaries"]
    b = data["points"]["B"]
    assert b["lmi_plant"] and b["linf_string"] and b["eventual_string"]


def test_cli_rejects_missing_link_length(tmp_path, capsys):
    f = tmp_path / "net.yaml"
    f.write_text(yaml.safe_dump(section34_network_dict(None, None, n_vehicles=5)))
    parser = argparse.ArgumentParser()
    add_nonlinear_parser(parser.add_subparsers())
    args = parser.parse_args(["nonlinear", str(f), "--vary", "3", "--out", str(tmp_path / "o")])
    assert args.func(args) == 2
    assert "no CCC vehicle" in capsys.readouterr().err
