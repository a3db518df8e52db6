"""Designed gains through the node graph: the planning node runs the gain schedule TruckStack runs in
process, publishes the certificate on planning/certificate and /diagnostics (once a second and at each change of
its state), and summary.json's certificate comes from the recorded certificates. One lockstep run of the
chapter-4 default scenario (40 s, ``ccc run --gains designed``) checked for all of it against the in-process
loop; the cut-in scenario (Fig. 5.6) in process, where perception re-sizes the head's link 3 -> 4."""
from __future__ import annotations

import json
import math

import pytest

from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.bag.summary import bag_certificates
from ccc_ros.network import load_network
from ccc_ros.stack import CERTIFICATE_PERIOD_S

from ccc_studies.designed_gains import bag_report, loop_report
from ccc_studies.inprocess import run_in_process

from .conftest import REPO, ccc, unique_domain_id

DURATION = 40.0
DEFAULT = REPO / "scenarios" / "default.yaml"
CUT_IN = REPO / "scenarios" / "perception_5_6_cut_in.yaml"
MAX_U_D_STEP = 0.5      # [m/s^2] the largest change of u_d between two planner outputs a gain or link change may add
REDESIGN_WITHIN_S = 2.0


@pytest.fixture(scope="module")
def graph_run(tmp_path_factory):
    bag = tmp_path_factory.mktemp("designed") / "run"
    proc = ccc("run", str(DEFAULT), "--gains", "designed", "--duration", str(DURATION), "--bag", str(bag),
               "--domain-id", str(unique_domain_id()), "--json", "--quiet", timeout=400.0)
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-2000:]
    return bag, json.loads(proc.stdout)


@pytest.fixture(scope="module")
def loop():
    return run_in_process(load_network(DEFAULT), duration=DURATION, gains="designed")


def test_the_graph_certificate_is_the_in_process_one(graph_run, loop):
    bag, summary = graph_run
    # a designing planning step takes seconds of wall time; execution waited for its plans (exact lockstep)
    assert summary["lockstep"]["exact"], summary["lockstep"]
    # one certificate a second from t = 0, the same as in process, sample by sample
    recorded, expected = bag_certificates(bag), loop.extra["certificates"]
    assert len(recorded) == len(expected) == int(DURATION / CERTIFICATE_PERIOD_S) + 1
    for got, want in zip(recorded, expected):
        assert (got.time, got.state, got.plant_stable, got.string_stable) == \
            (pytest.approx(want["time"], abs=1e-9), want["state"], want["plant_stable"], want["string_stable"])
        for key in ("peak_gain", "peak_omega", "delay_margin_s", "margin", "age_s"):
            assert (math.isnan(getattr(got, key)) and math.isnan(want[key])) or \
                getattr(got, key) == pytest.approx(want[key], rel=1e-9), key
        assert got.gains == want["gains"] and got.reasons == want["reasons"]
    # summary.json's figures: the in-process certificate_summary of the same samples
    assert summary["certificate"] == loop.extra["certificate"]
    assert summary["trucks"]["3"]["certificate"] == summary["certificate"]
    # without perception no identifier validates the human prior: designed gains are at best unverified
    assert summary["certificate"]["time_certified_s"] == 0.0
    assert summary["certificate"]["time_unverified_s"] > 0 and summary["certificate"]["min_margin"] > 0


def test_redesign_no_step_in_u_d_and_the_transitions_on_diagnostics(graph_run, loop):
    bag, _ = graph_run
    got, want = bag_report(bag), loop_report(loop)
    # the V2V links (lengths 2 and 3) come into use at the second step; their design is adopted 1 s later (the
    # link set's settling time), designed and certified over the prior
    assert got["redesigns"] == want["redesigns"]
    first = got["redesigns"][0]
    assert first["link_lengths"] == [2, 3] and first["designed"]
    assert 0 < first["latency_s"] <= REDESIGN_WITHIN_S
    # the gains blend over 1 s: no step in u_d (the largest change between two outputs is the traffic's)
    assert got["u_d"]["max_step_mps2"] < MAX_U_D_STEP
    assert got["u_d"]["max_step_mps2"] == pytest.approx(want["u_d"]["max_step_mps2"], abs=1e-6)
    # every change of state went out on /diagnostics, as the in-process loop saw them
    assert got["transitions"] == [{**tr, "time": pytest.approx(tr["time"], abs=1e-6)} for tr in want["transitions"]]
    # the gains blend from the configured ones (uncertified) to the design: the certificate is the blended
    # gains', unverified from the first step where they certify over the prior, before the blend (1 s) ends
    tr0 = got["transitions"][0]
    assert (tr0["from"], tr0["to"]) == ("uncertified", "unverified")
    assert first["adopted"] < tr0["time"] <= first["adopted"] + 1.0 + 1e-6, (tr0, first)
    # one status a second besides, its level the state's: OK certified, WARN unverified, ERROR uncertified
    assert got["diagnostics"]["periodic_statuses"] == len(loop.extra["certificates"])
    assert set(map(tuple, got["diagnostics"]["levels"])) <= {("certified", 0), ("unverified", 1),
                                                             ("uncertified", 2)}
    # the planning node's own diagnostics status (its links) is still there next to the certificate's
    names = {st.name for _, _, m in read_messages(bag, ["/diagnostics"]) for st in m.status}
    assert {"/planning_node", "/planning_node/certificate"} <= names


@pytest.fixture(scope="module")
def cut_in():
    res = run_in_process(load_network(CUT_IN), duration=130.0, gains="designed")
    return res, loop_report(res)


def test_the_cut_in_redesigns_within_2_s_of_each_link_length_in_process(cut_in):
    """Fig. 5.6: perception fills the slot n = 3 with the head, empties it after the cut-in and fills n = 4; each
    new link set is adopted within 2 s, the certificate goes uncertified -> certified (the identifier validated
    the model) and back, and no gain change steps u_d."""
    res, rep = cut_in
    by_lengths = {tuple(r["link_lengths"]): r for r in rep["redesigns"]}
    assert {(3,), (), (4,)} <= set(by_lengths), rep["redesigns"]
    for r in rep["redesigns"]:
        assert r["latency_s"] is not None and r["latency_s"] <= REDESIGN_WITHIN_S, r
    assert by_lengths[(3,)]["designed"] and by_lengths[(3,)]["time"] > 40.0
    assert by_lengths[(4,)]["time"] > by_lengths[()]["time"] > 70.0       # after the cut-in at 70 s
    # within the blend (and a second after it) of every adopted link set u_d moves as the traffic does
    assert rep["u_d"]["max_step_near_switch_mps2"] < MAX_U_D_STEP
    states = [(tr["from"], tr["to"]) for tr in rep["transitions"]]
    assert ("uncertified", "certified") in states and states[-1][1] == "uncertified"
    assert res.extra["certificate"]["time_certified_s"] > 0


def test_no_step_in_u_d_when_perception_empties_a_slot(cut_in):
    """A slot perception empties fades its last term out over the blend time instead of leaving the law at once."""
    _, rep = cut_in
    assert rep["u_d"]["max_step_mps2"] < MAX_U_D_STEP, rep["u_d"]
