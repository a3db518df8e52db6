"""Designed gains in real time (what a truck runs): ``ccc run --gains designed --realtime`` of the chapter-4
default scenario. The design runs beside the planning steps (planning_node's worker), so the truck plans on with
the gains in use while it designs; the redesign, the blend, the certificate on planning/certificate and
/diagnostics and summary.json's certificate block are checked on what must hold even when steps run late on a
loaded machine: the blend and the settling time are in sim time, so a late step changes where the samples fall,
not the bounds."""
from __future__ import annotations

import json

import numpy as np
import pytest

from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.bag.summary import bag_certificates
from ccc_ros.launch.graph import CONTROL_STEP_S
from ccc_ros.planning.gain_schedule import certificate_summary
from ccc_ros.stack import CERTIFICATE_PERIOD_S

from ccc_studies.designed_gains import bag_report

from .conftest import REPO, ccc, unique_domain_id

pytestmark = pytest.mark.graph

DURATION = 30.0
DEFAULT = REPO / "scenarios" / "default.yaml"
STEP = 0.02             # [s] the control period: one planner output per vehicle state
MAX_U_D_STEP = 0.5      # [m/s^2] the largest change of u_d between two planner outputs a gain or link change may add
REDESIGN_WITHIN_S = 2.0
STALE_PLAN_S = 0.3      # [s] execution falls back on a plan older than this (execution_node stale_after_s)
BLEND_S = 1.0           # the gain schedule's blend: gains move linearly from old to new over this much sim time


@pytest.fixture(scope="module")
def realtime_run(tmp_path_factory):
    bag = tmp_path_factory.mktemp("designed_rt") / "run"
    proc = ccc("run", str(DEFAULT), "--gains", "designed", "--realtime", "--duration", str(DURATION),
               "--bag", str(bag), "--domain-id", str(unique_domain_id()), "--json", "--quiet", timeout=400.0)
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-2000:]
    return bag, json.loads(proc.stdout)


def _plans(bag):
    """(stamps, u_d, gains per link length) of the planner's outputs, in stamp order."""
    rows = sorted((stamp_s(m.header.stamp), m.acceleration, {lk.link_length: (lk.alpha, lk.beta) for lk in m.links})
                  for _, _, m in read_messages(bag, ["/planning/desired"]))
    return np.array([r[0] for r in rows]), np.array([r[1] for r in rows]), [r[2] for r in rows]


def test_realtime_redesign_within_2_s_and_gains_blend_in_sim_time(realtime_run):
    bag, summary = realtime_run
    assert summary["completed"] and not summary["collision"], summary
    rep = bag_report(bag)
    # the V2V links (lengths 2 and 3) are in use from the first steps; their design is adopted once it is done,
    # designed and certified over the prior, within 2 s of sim time however late the steps ran
    first = rep["redesigns"][0]
    assert first["link_lengths"] == [2, 3] and first["designed"], rep["redesigns"]
    for r in rep["redesigns"]:
        assert r["latency_s"] is not None and 0 <= r["latency_s"] <= REDESIGN_WITHIN_S, r
    # the gains in the plans move at most (their range) x dt / BLEND_S between two outputs dt apart: no gain
    # steps, also across states the planner dropped while late
    t, u_d, gains = _plans(bag)
    lengths = sorted(gains[0])
    g = np.array([[gains[k][n][j] for n in lengths for j in (0, 1)] for k in range(len(t))])
    span = g.max(axis=0) - g.min(axis=0)
    assert span.max() > 0.1, span                   # the design changed the gains (else the check says nothing)
    dg, dt = np.abs(np.diff(g, axis=0)), np.diff(t)
    assert np.all(dg <= span * dt[:, None] / BLEND_S + 1e-9), (dg / np.maximum(dt[:, None], 1e-9)).max(axis=0)
    # the planner went on while it designed: the longest gap between its plans (sim time, which follows the wall
    # clock) is below execution's stale-plan limit, unless the sim itself stalled as long (the machine's load,
    # not a design). A design inside the step stalled the plans for 3.5 s here (the first design's imports).
    plant_gap = summary["realtime"]["plant"]["max_wall_gap_s"]
    assert dt.max() < STALE_PLAN_S or dt.max() <= plant_gap + STEP, (dt.max(), summary["realtime"])
    # u_d: between outputs one control step apart (after the start from rest) the change is the traffic's and
    # the blend's, below 0.5 m/s^2; a late step compares states further apart, so those pairs are not counted
    one_step = (dt <= STEP + 1e-6) & (t[1:] >= t[0] + 1.0)
    assert one_step.sum() >= 0.5 * DURATION / STEP, one_step.sum()
    assert np.abs(np.diff(u_d))[one_step].max() < MAX_U_D_STEP


def test_realtime_certificate_on_its_topic_on_diagnostics_and_in_the_summary(realtime_run):
    bag, summary = realtime_run
    certs = bag_certificates(bag)
    times = np.array([c.time for c in certs])
    # one certificate a second of sim time from the first step: a sample is due once a step reaches the
    # previous one's time + 1 s, so late steps make the gaps longer by at most the longest gap between plans
    t, _, _ = _plans(bag)
    # the log starts at the planner's first step, a control step's time at or before the first plan the recorder
    # has (in real time on a loaded machine the recorder can match the plan's topic after the first plans)
    step = round(times[0] / CONTROL_STEP_S)
    assert times[0] == pytest.approx(step * CONTROL_STEP_S, abs=1e-9) and times[0] <= t[0] + 1e-9
    gaps = np.diff(times)
    assert np.all(gaps >= CERTIFICATE_PERIOD_S - 1e-9) and np.all(gaps <= CERTIFICATE_PERIOD_S + np.diff(t).max()
                                                                     + 1e-9), gaps
    assert len(certs) >= int((t[-1] - t[0]) / (CERTIFICATE_PERIOD_S + np.diff(t).max()))
    # the gains start as configured (uncertified) and turn unverified on the way to the adopted design: designed
    # and certified over the prior; without perception no identifier validates it, so never certified
    rep = bag_report(bag)
    adopted = rep["redesigns"][0]["adopted"]
    assert rep["transitions"], "no change of the certificate's state on /diagnostics"
    # the blend from the configured gains to the design is certified as the gains in use: unverified from the
    # first step where the blended gains certify over the prior, within the blend
    tr0 = rep["transitions"][0]
    assert (tr0["from"], tr0["to"]) == ("uncertified", "unverified")
    # (the state is sampled at planning steps: the first at or after the blend's end can come as late as the
    # longest gap between plans after it, when real-time steps run late)
    assert adopted - 1e-9 <= tr0["time"] <= adopted + BLEND_S + np.diff(t).max() + 1e-9, (tr0, adopted)
    stats = json.loads((bag / "stats" / "planning_node.json").read_text())
    assert rep["transitions"] == [{**tr, "time": pytest.approx(tr["time"], abs=1e-9)}
                                  for tr in stats.get("extra", stats)["certificate_transitions"]]
    # every periodic sample carries the state the transitions say was in force at its time
    for c in certs:
        state = "uncertified"
        for tr in rep["transitions"]:
            if tr["time"] <= c.time + 1e-9:
                state = tr["to"]
        assert c.state == state, (c.time, c.state, rep["transitions"])
        if c.state == "unverified":
            assert c.plant_stable and c.string_stable and c.peak_gain <= 1.0 + 1e-9 and c.margin > 0, c
    # /diagnostics: one status per sample besides the transitions, its level the state's
    assert rep["diagnostics"]["periodic_statuses"] == len(certs)
    assert set(map(tuple, rep["diagnostics"]["levels"])) <= {("certified", 0), ("unverified", 1),
                                                            ("uncertified", 2)}
    # summary.json: certificate_summary of the recorded samples
    assert summary["certificate"] == certificate_summary(certs, CERTIFICATE_PERIOD_S)
    assert summary["certificate"]["time_certified_s"] == 0.0
    assert summary["certificate"]["time_unverified_s"] > 0 and summary["certificate"]["min_margin"] > 0
