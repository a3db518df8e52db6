"""Fig. 5.6 through the graph: perception finds the head's BSMs causal and sizes the link, planning uses it;
vehicle 1 cuts in at 70 s, the indicator drops, recovers, and the link is re-sized from 3 to 4 vehicles. The run
is an exact lockstep run: planning applied every perception report at the step its stamp gives."""
import json

import numpy as np
import pytest

from ccc_ros.bag.reader import read_messages, stamp_s

from .conftest import REPO, ccc, unique_domain_id

DURATION = 135.0          # the offline study (and this graph) re-detect at 123.9 s
SCENARIO = REPO / "scenarios" / "perception_5_6_cut_in.yaml"


@pytest.fixture(scope="module")
def cut_in_run(tmp_path_factory):
    """One graph run of the cut-in scenario: (bag folder, summary)."""
    bag = tmp_path_factory.mktemp("cut_in") / "bag"
    proc = ccc("run", str(SCENARIO), "--bag", str(bag), "--json",
               "--duration", str(DURATION), "--domain-id", str(unique_domain_id()), timeout=500)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return bag, json.loads(proc.stdout)


def test_perception_follows_the_head_through_a_cut_in(cut_in_run):
    bag, summary = cut_in_run
    assert summary["collision"] is False
    # every report applied at the step its stamp gives (none later): a rerun gives the same truck
    assert summary["lockstep"]["exact"] is True, summary["lockstep"]
    reports = [(stamp_s(m.header.stamp), {s.temporary_id: s for s in m.senders})
               for _, _, m in read_messages(bag, ["/perception/links"])]
    assert abs(len(reports) - DURATION / 0.1) <= 2                  # 10 Hz, none lost
    head = [(t, r[1]) for t, r in reports if 1 in r]
    causal = [t for t, s in head if s.causal]
    before = {s.link_length for t, s in head if s.converged and t < 70.0}
    # before the cut-in the head is 3 vehicles ahead of the truck (2, 3, truck), afterwards 4
    assert causal and causal[0] < 70.0 and before == {3}, (causal[:1], before)
    dropped = [t for t, s in head if 70.0 < t and not s.causal]
    assert dropped and dropped[0] < 90.0                            # the indicator falls after the cut-in
    after = [(t, s.link_length) for t, s in head if s.converged and t > dropped[0]]
    assert after and {n for _, n in after} == {4}, after[:3]
    plan = json.loads((bag / "stats" / "planning_node.json").read_text())
    steps = [(a["link_length"], a["sender"]) for a in plan["perception_assignments"]]
    assert steps == [(3, 1), (3, None), (4, 1)], steps               # planning moves the head between slots
    links = [(stamp_s(m.header.stamp), m.links) for _, _, m in read_messages(bag, ["/planning/desired"])]
    assert any(lk.source_id == 1 and lk.active for t, ls in links if t > after[0][0] for lk in ls)


def test_the_in_process_loop_reproduces_the_perception_graph(cut_in_run):
    """ccc_studies.inprocess in perception mode (the sweeps' loop) ticks the same pipeline on the same inputs and
    applies its reports at the same steps as perception_node and planning_node: the same slot changes, and the
    truck where the graph's is."""
    from ccc_ros.network import load_network
    from ccc_studies.inprocess import run_in_process
    bag, _ = cut_in_run
    res = run_in_process(load_network(SCENARIO), duration=DURATION)
    plan = json.loads((bag / "stats" / "planning_node.json").read_text())
    assert [(round(a["time"], 6), a["link_length"], a["sender"]) for a in res.extra["perception_assignments"]] == \
        [(round(a["time"], 6), a["link_length"], a["sender"]) for a in plan["perception_assignments"]]
    truth = {round(stamp_s(m.header.stamp), 6): m.position[res.truck] for _, _, m in read_messages(bag, ["/sim/truth"])}
    graph = np.array([truth[round(t, 6)] for t in res.t])
    assert np.max(np.abs(graph - res.positions[:, res.truck])) < 1e-6
