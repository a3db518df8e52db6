"""Issue 7: the repository's OpenACC excerpt replayed through the graph with a virtual CCC truck behind it."""
import json
import math

import numpy as np
import pytest

from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.network import NetworkError, parse_network

from .conftest import REPO, ccc, unique_domain_id

EXCERPT = REPO / "ccc_ros" / "test" / "data" / "openacc" / "short4_v1-4_45s.csv"
KEYS = ("std_ratio_vs_head", "linf_ratio_vs_head", "std_ratio_vs_predecessor", "linf_ratio_vs_predecessor",
        "min_gap_m", "gap_swing_m", "max_decel_mps2", "speed_std_mps", "rms_jerk_mps3")


def test_excerpt_through_the_graph_metrics_and_links(tmp_path):
    out, bags = tmp_path / "out", tmp_path / "bags"
    proc = ccc("study", "virtual-truck", str(EXCERPT), "--variants", "predecessor_only", "ccc_configured",
               "--duration", "40", "--out", str(out), "--keep-bags", str(bags),
               "--domain-id", str(unique_domain_id()), timeout=170)
    assert proc.returncode == 0, proc.stderr[-3000:]
    rep = json.loads((out / "report.json").read_text())
    assert set(rep["variants"]) == {"predecessor_only", "ccc_configured"}
    for m in [*rep["variants"].values(), rep["real_last_car"]]:
        for key in KEYS:
            assert math.isfinite(m[key]), (key, m)
        assert m["collision"] is False and m["min_gap_m"] > 2.0
    b, a = rep["variants"]["ccc_configured"], rep["variants"]["predecessor_only"]
    assert b["positive_traction_energy_kwh_per_km"] > 0
    # (b) links to recorded vehicles 3 and 2 (BSM ids 3 and 2): active all the evaluated time, (a) has none
    assert b["time_v2v_links_active_s"] >= 0.95 * b["time_evaluated_s"]
    assert a["time_v2v_links_active_s"] == 0.0
    run = bags / EXCERPT.stem / "ccc_configured"
    diags = [(stamp_s(m.header.stamp), {kv.key: kv.value for kv in st.values})
             for _, _, m in read_messages(run, ["/diagnostics"]) for st in m.status if "planning" in st.name]
    late = [d for t, d in diags if t >= 5.0]
    assert late and all(d["bsm_3.active"] == "True" and d["bsm_2.active"] == "True" for d in late)
    assert all(d["links_active"] == "3" for d in late)
    # the BSMs are the recorded GNSS samples (ZalaZONE, not the simulated straight road), sent through the channel
    bsm = [m for _, _, m in read_messages(run, ["/v2x/bsm"])]
    ids = {m.temporary_id for m in bsm}
    assert ids == {1, 2, 3, 4}
    lat = np.array([m.latitude for m in bsm])
    assert np.all(np.abs(lat - 46.896) < 0.01)
    assert (out / EXCERPT.stem / "speeds.png").stat().st_size > 10_000


def test_replay_vehicles_are_checked():
    src = {"path": str(EXCERPT), "vehicle": 1}
    ok = {"vehicles": [{"kind": "replay", "source": src}, {"kind": "replay", "source": {**src, "vehicle": 2}},
                       {"kind": "truck", "links": [{"from": 1, "alpha": 0.4, "beta": 0.5, "delay": 0.3}]}]}
    net = parse_network(ok)
    assert [v.kind for v in net.vehicles] == ["replay", "replay", "truck"]
    assert net.vehicles[1].replay.vehicle == 2 and net.vehicles[1].links == ()
    bad = [({"kind": "replay"}, "source: missing"),
           ({"kind": "replay", "source": {**src, "vehicle": 0}}, "vehicle"),
           ({"kind": "replay", "source": {"path": "/nonexistent.csv", "vehicle": 2}}, "does not exist"),
           ({"kind": "replay", "source": {**src, "vehicle": 2}, "links": []}, "takes no links"),
           ({"kind": "human", "links": [{"from": 0, "alpha": 0.4, "beta": 0.5, "delay": 0.3}]}, "only a truck")]
    for second, message in bad:
        data = {"vehicles": [ok["vehicles"][0], second, ok["vehicles"][2]]}
        with pytest.raises(NetworkError, match=message):
            parse_network(data)


def test_replayed_world_positions_bsms_and_truck_start():
    from sim_node.world import World
    net = parse_network({"vehicles": [{"kind": "replay", "broadcasts": True, "source": {"path": str(EXCERPT),
                                                                                         "vehicle": k}}
                                      for k in (1, 2, 3, 4)] +
                         [{"kind": "truck", "links": [{"from": 3, "alpha": 0.4, "beta": 0.5, "delay": 0.3}]}],
                         "duration": 40.0})
    w = World(net)
    from ccc_ros.io.openacc import read_openacc
    f = read_openacc(EXCERPT)
    # the truck starts behind the last car at the uniform-flow gap of its speed
    gap0 = w.chain.s[3] - w.lengths[3] - w.chain.s[4]
    assert gap0 == pytest.approx(net.vehicles[4].range_policy.gap(f.vehicle(4).speed[0]), abs=1e-6)
    out = w.sense_initial()
    for _ in range(500):        # 10 s
        w.advance()
    # replayed speeds are the recording's; GNSS along-road gaps agree with IVS + length to GNSS accuracy
    row = 100
    assert w.chain.v[:4] == pytest.approx([f.vehicle(k).speed[row] for k in (1, 2, 3, 4)], abs=1e-6)
    for k in (1, 2, 3):
        chord_minus_ivs = np.hypot(f.vehicle(k).E[row] - f.vehicle(k + 1).E[row],
                                   f.vehicle(k).N[row] - f.vehicle(k + 1).N[row]) - f.vehicle(k).ivs[row]
        along = w.chain.s[k - 1] - w.chain.s[k]
        assert along - chord_minus_ivs == pytest.approx(f.vehicle(k).ivs[row], abs=1.0)
    assert out.bsm_deliveries and {d.payload.temporary_id for d in out.bsm_deliveries} == {1, 2, 3, 4}
    b = out.bsm_deliveries[0].payload
    assert b.latitude == pytest.approx(f.vehicle(b.temporary_id).lat[0]) and b.heading != 90.0
    assert w.chain.collision is None
