"""Section 5.4 through the graph: perception finds the head's BSMs causal, sizes the link, planning uses it."""
import json

from ccc_ros.bag.reader import read_messages, stamp_s

from .conftest import REPO, ccc, unique_domain_id


def test_perception_assigns_the_head_to_the_link_of_length_4(tmp_path):
    bag = tmp_path / "bag"
    proc = ccc("run", str(REPO / "scenarios" / "perception_5_4.yaml"), "--bag", str(bag), "--json",
               "--duration", "150", "--domain-id", str(unique_domain_id()), timeout=400)
    assert proc.returncode == 0, proc.stderr[-2000:]
    summary = json.loads(proc.stdout)
    assert summary["collision"] is False
    reports = [(stamp_s(m.header.stamp), {s.temporary_id: s for s in m.senders})
               for _, _, m in read_messages(bag, ["/perception/links"])]
    assert abs(len(reports) - 150 / 0.1) <= 2                       # 10 Hz
    head = [(t, r[1]) for t, r in reports if 1 in r]
    causal = [t for t, s in head if s.causal]
    converged = [t for t, s in head if s.converged and s.link_length == 4]
    assert causal and converged, "the head (BSM id 1) was never found causal with link length 4"
    # the head is 4 vehicles ahead of the truck: never another length once converged
    assert {s.link_length for t, s in head if s.converged} == {4}
    assert converged[0] >= causal[0]
    plan = json.loads((bag / "stats" / "planning_node.json").read_text())
    assert plan["perception_assignments"][0]["sender"] == 1 and plan["perception_assignments"][0]["link_length"] == 4
    links = [m.links for _, _, m in read_messages(bag, ["/planning/desired"])]
    assert any(lk.source_id == 1 and lk.active for ls in links for lk in ls)   # the law used it
