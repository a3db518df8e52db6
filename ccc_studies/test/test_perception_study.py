"""The §5.4 study's scenarios (:mod:`ccc_studies.perception_study`) are the graph's."""
from ccc_ros.network import parse_network
from ccc_studies.perception_study import cut_in_network


def test_the_section_5_4_cut_in_scenario_of_the_study_is_the_graphs():
    from pathlib import Path

    from ccc_ros.network import load_network
    repo = Path(__file__).resolve().parents[2]
    graph = load_network(repo / "scenarios" / "perception_5_6_cut_in.yaml")
    # the study reads the leader from ../shared/data; the scenario's in-repo copy is the same recording
    study = parse_network(cut_in_network(lead=dict(graph.vehicles[0].profile.params, kind="csv")))
    for a, b in zip(study.vehicles[1:4], graph.vehicles[1:4]):
        assert (a.cut_in, a.maneuvers, a.initial_gap, a.length, a.links, a.range_policy, a.sensing_range) == \
            (b.cut_in, b.maneuvers, b.initial_gap, b.length, b.links, b.range_policy, b.sensing_range)
    assert graph.vehicles[1].cut_in.time == 70.0 and graph.vehicles[4].initial_gap == 30.0
