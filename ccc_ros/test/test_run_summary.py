"""The run summary's lockstep verdict, from the nodes' stats files."""
import json

from ccc_ros.bag.summary import lockstep_exactness


def write_stats(path, late_bsm=0, unmatched=0, late_radar=0, late_perception=None):
    path.mkdir(parents=True, exist_ok=True)
    late = {"radar": 0, "bsm": late_bsm, **({} if late_perception is None else {"perception": late_perception})}
    (path / "planning_node.json").write_text(json.dumps(
        {"node": "planning_node", "published": {}, "received": {}, "late_inputs": late}))
    (path / "execution_node.json").write_text(json.dumps(
        {"node": "execution_node", "published": {}, "received": {}, "lockstep_unmatched": unmatched,
         "late_radar": late_radar}))
    return path


def test_a_run_is_exact_only_when_every_counter_is_zero(tmp_path):
    ok = write_stats(tmp_path / "ok")
    assert lockstep_exactness(ok)["exact"] is True and lockstep_exactness(ok)["resent_states"] is None
    (ok / "sim_node.json").write_text(json.dumps({"node": "sim_node", "resent_states": 4}))
    assert lockstep_exactness(ok) == {"late_inputs": {"radar": 0, "bsm": 0}, "unmatched_states": 0,
                                      "late_guard_radar": 0, "resent_states": 4, "exact": True}
    late = lockstep_exactness(write_stats(tmp_path / "late", late_bsm=3))
    assert late["exact"] is False and late["late_inputs"] == {"radar": 0, "bsm": 3}
    assert lockstep_exactness(write_stats(tmp_path / "wait", unmatched=1))["exact"] is False
    assert lockstep_exactness(write_stats(tmp_path / "guard", late_radar=2))["exact"] is False


def test_perception_links_are_exact_when_no_report_came_late(tmp_path):
    assert lockstep_exactness(write_stats(tmp_path / "p0", late_perception=0), perception_links=True)["exact"] is True
    late = lockstep_exactness(write_stats(tmp_path / "p3", late_perception=3), perception_links=True)
    assert late["exact"] is False and late["late_inputs"]["perception"] == 3


def test_perception_links_without_a_late_count_or_missing_stats_leave_exactness_unknown(tmp_path):
    out = lockstep_exactness(write_stats(tmp_path / "p"), perception_links=True)
    assert out["exact"] is None and "perception" in out["reason"]
    gone = lockstep_exactness(tmp_path / "nothing")
    assert gone["exact"] is None and "nothing" in gone["reason"]


def test_reports_are_exact_when_every_identifier_model_attached_at_its_tick(tmp_path):
    """A late fit changes only /perception/links's model fields: the truck's verdict stands, the reports' not."""
    def with_fits(name, late):
        path = write_stats(tmp_path / name)
        (path / "perception_node.json").write_text(json.dumps(
            {"node": "perception_node", "fits": {"attached": 3, "late": late}}))
        return lockstep_exactness(path)
    on_time, late = with_fits("f0", 0), with_fits("f2", 2)
    assert on_time["exact"] is True and on_time["late_fits"] == 0 and on_time["reports_exact"] is True
    assert late["exact"] is True and late["late_fits"] == 2 and late["reports_exact"] is False
    assert "reports_exact" not in lockstep_exactness(write_stats(tmp_path / "inline"))   # no worker: no count


def test_a_planning_step_that_stopped_waiting_for_perception_makes_the_run_inexact(tmp_path):
    def waited(name, timeouts):
        path = write_stats(tmp_path / name, late_perception=0)
        plan = json.loads((path / "planning_node.json").read_text())
        plan["perception_wait"] = {"steps": 12, "timeouts": timeouts, "max_ms": 300.0, "total_s": 0.4}
        (path / "planning_node.json").write_text(json.dumps(plan))
        return lockstep_exactness(path, perception_links=True)
    assert waited("w0", 0)["exact"] is True and waited("w0", 0)["perception_wait_timeouts"] == 0
    out = waited("w1", 1)
    assert out["exact"] is False and out["perception_wait_timeouts"] == 1
