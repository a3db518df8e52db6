"""``ccc run`` checks the design before any node starts: a plant-unstable truck is refused (exit 2, nothing
written) unless ``--allow-unstable``, and summary.json carries the verdict."""
from __future__ import annotations

import json

import pytest
import yaml

from ccc_ros.network import read_scenario

from .conftest import REPO, ccc, ccc_parallel, unique_domain_id

pytestmark = pytest.mark.graph
DEFAULT = REPO / "scenarios" / "default.yaml"


def unstable_default(tmp_path):
    """default.yaml with alpha = 3 on the truck's radar link: rightmost root 0.473 +- 3.51j (Re > 0)."""
    data = read_scenario(DEFAULT)
    data["vehicles"][3]["links"][0]["alpha"] = 3.0
    data["vehicles"][0]["profile"]["path"] = str(DEFAULT.parent / data["vehicles"][0]["profile"]["path"])
    path = tmp_path / "unstable.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_a_plant_unstable_truck_is_refused_and_runs_with_allow_unstable(tmp_path):
    scenario = unstable_default(tmp_path)
    refused = ccc("run", str(scenario), "--bag", str(tmp_path / "refused"), timeout=60)
    assert refused.returncode == 2
    assert "vehicles[3] (the truck): its links are not plant stable: rightmost characteristic root 0.4733 + " \
           "3.51j has Re >= 0" in refused.stderr
    assert not (tmp_path / "refused").exists()

    runs = ccc_parallel({
        "unstable": ["run", str(scenario), "--bag", str(tmp_path / "unstable"), "--duration", "2",
                     "--allow-unstable", "--domain-id", str(unique_domain_id())],
        "default": ["run", str(DEFAULT), "--bag", str(tmp_path / "default"), "--duration", "2",
                    "--domain-id", str(unique_domain_id())]})
    for key, proc in runs.items():
        assert proc.returncode == 0, key + proc.stderr[-3000:]
    assert "running anyway (--allow-unstable)" in runs["unstable"].stderr
    unstable = json.loads((tmp_path / "unstable" / "summary.json").read_text())["design_check"]
    assert unstable["plant_stable"] is False and unstable["rightmost_root"] == pytest.approx([0.4733, 3.5101],
                                                                                             abs=1e-4)
    default = json.loads((tmp_path / "default" / "summary.json").read_text())["design_check"]
    check = ccc("design", "check", str(DEFAULT), timeout=60)
    theirs = json.loads(check.stdout)
    assert default["plant_stable"] is theirs["plant_stable"] is True
    assert default["string_stable"] is theirs["string_stable"] is True
    assert (default["sup_gain"], default["peak_omega"]) == (theirs["sup_gain"], theirs["peak_omega"])
    assert default["rightmost_root"][0] <= theirs["rightmost_root_real"] < 0
    assert "design check: warning" not in runs["default"].stderr
