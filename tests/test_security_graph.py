"""Attackers in a multi-process run: forged and implausible BSMs never move the truck."""
import json

import numpy as np
import pytest

from ccc_ros.bag.reader import read_messages

from .conftest import REPO, ccc, unique_domain_id


def run(name, tmp_path):
    bag = tmp_path / name
    proc = ccc("run", str(REPO / "scenarios" / f"{name}.yaml"), "--bag", str(bag), "--json",
               "--domain-id", str(unique_domain_id()))
    assert proc.returncode == 0, proc.stderr[-2000:]
    # the comparison below is to the bit: it needs a run that did not depend on delivery timing
    lockstep = json.loads(proc.stdout)["lockstep"]
    assert lockstep["exact"] is True, f"{name}: lockstep not exact, the comparison would be meaningless: {lockstep}"
    truck = np.array([m.position[3] for _, _, m in read_messages(bag, ["/sim/truth"])])
    planning = json.loads((bag / "stats" / "planning_node.json").read_text())
    return truck, planning


@pytest.fixture(scope="module")
def baseline(tmp_path_factory):
    return run("attack_none", tmp_path_factory.mktemp("attack"))


@pytest.mark.parametrize("name, reason", [("attack_outsider", "untrusted_issuer"),
                                          ("attack_insider", "position_jump")])
def test_attacks_are_rejected_and_the_truck_drives_as_without_them(baseline, tmp_path, name, reason):
    truck0, plan0 = baseline
    truck, plan = run(name, tmp_path)
    assert plan0["rejected"] == {}
    # 25 s scenario, attack from t = 8 s at 10 Hz: about 170 messages, every one rejected for the reason
    assert plan["rejected"].get(reason, 0) >= 160 and sum(plan["rejected"].values()) == plan["rejected"][reason]
    assert plan["accepted_bsm"] == plan0["accepted_bsm"]
    assert len(truck) == len(truck0) and np.max(np.abs(truck - truck0)) < 1e-9
