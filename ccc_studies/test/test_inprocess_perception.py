"""Perception mode in the in-process loop under V2V latency: perception looks at the world 0.5 s ago
(sample_delay_s), so BSMs that spend up to 0.4 s over the air give the same decisions at the same times."""
import dataclasses
from pathlib import Path

from ccc_ros.network import load_network
from ccc_studies.inprocess import run_in_process

SCENARIO = Path(__file__).resolve().parents[2] / "scenarios" / "default.yaml"


def test_perception_decides_the_same_under_0_4_s_of_v2v_latency():
    net = load_network(SCENARIO)

    def slots(latency):
        n = dataclasses.replace(net, channel=dataclasses.replace(net.channel, latency=latency))
        res = run_in_process(n, duration=60.0, links="perception")
        return [(round(a["time"], 2), a["link_length"], a["sender"]) for a in res.extra["perception_assignments"]]
    on_time = slots(0.0)
    # the chapter-4 network: the BSMs of vehicle 1 (id 2) fill the slot two ahead, those of the head (id 1)
    # the slot three ahead, once detected (40 s into the recorded leader profile)
    assert on_time == [(40.5, 2, 2), (40.5, 3, 1)]
    assert slots(0.2) == slots(0.4) == on_time
