"""What the truck's perception sees at a tick (perception_node's and the in-process loop's inputs), and how
planning turns one perception report into link slots."""
import math
from types import SimpleNamespace

import pytest

from ccc_ros.perception.observation import ObserverInputs, link_length_from_truck
from ccc_ros.planning.planner import NO_SOURCE, RADAR, PlannerLink, perceived_assignment


def test_a_tick_sees_what_arrived_by_its_cut_the_newest_generated_bsm_and_no_stale_one():
    obs = ObserverInputs(max_bsm_age_s=0.3)
    obs.add_radar(0.0, 30.0, -1.0, True)
    obs.add_radar(0.1, 29.9, -1.0, True)                 # stamped after the cut of the tick at 0.1
    obs.add_bsm(7, received=0.05, generation=0.04, road_position=100.0, speed=19.0)
    obs.add_bsm(7, received=0.06, generation=0.02, road_position=99.9, speed=18.9)   # older, overtaken in the air
    obs.add_bsm(8, received=0.05, generation=0.05, road_position=math.nan, speed=19.0)  # no position: dropped
    ahead, gap, senders = obs.at(0.1, 0.08, own_position=60.0, own_speed=20.0)
    assert (ahead, gap) == (19.0, 30.0)
    assert senders == {7: (40.0, 19.0)}                  # generated at 0.04: the newest, though received first
    ahead, gap, senders = obs.at(0.4, 0.38, own_position=66.0, own_speed=20.0)
    assert gap == 29.9 and senders == {}                  # the BSM of 0.04 is 0.36 s old at 0.4
    obs.add_radar(0.4, math.nan, math.nan, False)         # nothing tracked any more
    ahead, gap, _ = obs.at(0.5, 0.48, own_position=68.0, own_speed=20.0)
    assert math.isnan(ahead) and math.isnan(gap)
    with pytest.raises(ValueError, match="max_bsm_age_s: 0.0 must be > 0 s"):
        ObserverInputs(0.0)


def test_a_report_fills_each_slot_with_the_most_concentrated_converged_sender_of_its_length():
    links = [PlannerLink(RADAR, 0.3, 0.5, 0.5, 1, 0.0), PlannerLink(NO_SOURCE, 0.0, 0.5, 0.3, 3, 0.0),
             PlannerLink(NO_SOURCE, 0.0, 0.3, 0.3, 4, 0.0)]

    def sender(sid, n, concentration, causal=True, converged=True):
        return SimpleNamespace(temporary_id=sid, causal=causal, converged=converged, link_length=n,
                               concentration=concentration)
    senders = [sender(5, 3, 0.6), sender(6, 3, 0.9), sender(9, 4, 0.99, converged=False), sender(2, 1, 1.0)]
    # slot n = 3: sender 6 (more concentrated than 5), its own length 16 m + 2 cars of 4.5 m; n = 4: nobody
    # converged; a sender at n = 1 is the vehicle ahead (radar's slot)
    assert perceived_assignment(links, senders, {6: 16.0}, 4.5) == {1: (6, 25.0), 2: (NO_SOURCE, 0.0)}
    assert perceived_assignment(links, [sender(6, 3, 0.9)], {}, 4.5)[1] == (6, 13.5)   # length unheard: l_av
    assert [link_length_from_truck(n) for n in (0, 1, 3)] == [0, 2, 4]


def test_the_pipeline_ticks_every_fifth_20_ms_state_from_the_first_one_despite_rounding():
    from ccc_ros.perception.observation import TickSchedule
    ticks = TickSchedule()
    states = [round(3.02 + 0.02 * k, 9) + (1e-12 if k % 3 else -1e-12) for k in range(500)]   # stamps jitter
    due = [t for t in states if ticks.due(t)]
    assert len(due) == 100 and max(abs(b - a - 0.1) for a, b in zip(due, due[1:])) < 1e-9
    assert due[0] == states[0]
