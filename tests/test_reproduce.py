"""`ccc reproduce` on a small chapter-2 subset: the report's structure, two verdicts against the committed report,
and the regression gate; plus the commands and modules the report needs (vanishing delay, link events, shared
data, execution options)."""
import json
from pathlib import Path

import numpy as np
import pytest

from ccc_ros.cli.main import main

ROOT = Path(__file__).resolve().parents[1]
COMMITTED = ROOT / "docs" / "reproduce" / "report.json"


def test_quick_subset_matches_committed_report(tmp_path, capsys):
    rc = main(["reproduce", "--chapters", "2", "--quick", "--only", "ch2.xi_cr", "ch2.cases", "--out",
               str(tmp_path), "--quiet"])
    assert rc == 0
    rep = json.loads((tmp_path / "report.json").read_text())
    assert (tmp_path / "report.md").read_text().startswith("# Fidelity report")
    by_id = {r["id"]: r for r in rep["claims"]}
    assert set(by_id) == {"ch2.xi_cr", "ch2.case_H", "ch2.case_I"}
    for r in rep["claims"]:
        assert {"where", "paper", "ccc", "verdict", "reason", "figures"} <= set(r)
    # (2.64): 1/(2 V') = 1/pi, not the printed 0.325 -> explained; case I attenuates -> reproduced
    assert by_id["ch2.xi_cr"]["data"]["xi_cr_s"] == pytest.approx(1 / np.pi, abs=1e-9)
    committed = {r["id"]: r["verdict"] for r in json.loads(COMMITTED.read_text())["claims"]}
    for cid in ("ch2.xi_cr", "ch2.case_I"):
        assert by_id[cid]["verdict"] == committed[cid]
    assert committed["ch2.case_I"] == "reproduced" and committed["ch2.xi_cr"] == "differs, explained"


def test_gate_names_a_claim_no_longer_reproduced(tmp_path, capsys):
    fake = tmp_path / "committed.json"
    fake.write_text(json.dumps({"claims": [{"id": "ch2.xi_cr", "verdict": "reproduced"}]}))
    rc = main(["reproduce", "--chapters", "2", "--only", "ch2.xi_cr", "--out", str(tmp_path / "o"),
               "--against", str(fake), "--quiet"])
    assert rc == 1
    assert "ch2.xi_cr" in capsys.readouterr().err


def test_bad_chapters_are_refused(capsys):
    assert main(["reproduce", "--chapters", "7"]) == 2
    assert "--chapters" in capsys.readouterr().err


def test_vanishing_delay_of_m2(capsys):
    rc = main(["design", "vanishing-delay", str(ROOT / "docs/figures/analysis/networks/m2.yaml"), "--vary", "2",
               "--delay-range", "0.35", "0.45", "--points", "25", "--tol", "0.005"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert out["sigma_vanish_s"] == pytest.approx(0.416, abs=0.01)   # docs/analysis.md, Fig. 2.9 table


def test_link_events_drop_and_reconvergence():
    from ccc_ros.bag.link_events import link_events
    t = np.arange(0.0, 200.0, 0.1)
    causal = ((t >= 46.5) & (t < 81.2)) | (t >= 123.9)
    conv = causal
    n = np.where(t < 100, 3.0, 4.0)
    rep = np.column_stack([causal, np.zeros_like(t), np.zeros_like(t), n, conv, np.zeros_like(t), np.zeros_like(t)])
    ev = link_events(t, rep.astype(float), cut_in_s=70.0)
    assert ev["t1_causal_s"] == pytest.approx(46.5)
    assert ev["drop_after_cut_in_s"] == pytest.approx(81.2)
    assert ev["recover_after_cut_in_s"] == pytest.approx(123.9)
    assert ev["drops"] == [{"drop_s": pytest.approx(81.2), "recovered_s": pytest.approx(123.9),
                            "reconverged_s": pytest.approx(123.9), "link_length_before": 3, "link_length_after": 4}]


def test_shared_data_names_what_is_missing():
    from ccc_ros.paths import shared_data
    with pytest.raises(FileNotFoundError, match="no-such-file.csv|not found"):
        shared_data("openacc", ("no-such-file.csv",))


def test_execution_options_from_scenario():
    from ccc_ros.launch.graph import execution_options
    from ccc_ros.network import NetworkError, load_network
    net = load_network(ROOT / "scenarios" / "default.yaml")
    assert execution_options(net) == {"gains": "tuned", "engine_braking": True}
    assert execution_options(net, "paper", False) == {"gains": "paper", "engine_braking": False}
    with pytest.raises(NetworkError, match="execution.gains"):
        execution_options(net, "fast")


def test_gain_set_and_engine_braking_options():
    from ccc_ros.execution.asmc import GAIN_SETS
    from ccc_ros.execution.level import ExecutionLevel
    assert GAIN_SETS["paper"].gamma[0] == 100.0 and GAIN_SETS["tuned"].gamma[0] == 3.0e4   # §4.2 vs tuned
    assert ExecutionLevel("benchmark", engine_braking=False).params.min_engine_torque == 0.0
    assert ExecutionLevel("benchmark").params.min_engine_torque < 0
    with pytest.raises(ValueError, match="gains"):
        ExecutionLevel("asmc", gains="fast")


def test_replay_report_gives_each_senders_drop_and_reconvergence(tmp_path):
    """ccc replay --report: the link events of a sender whose link drops at 13 s and comes back converged, one
    vehicle longer, at 15 s (a cut-in, Fig. 5.6), on the bag's clock."""
    from builtin_interfaces.msg import Time
    from ccc_msgs.msg import PerceptionReport, SenderLink
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Header
    from ccc_ros.bag.writer import BagWriter
    from ccc_ros.launch.replay import perception_report
    bag = tmp_path / "links"
    w = BagWriter(bag)
    w.add_topic("/perception/links", "ccc_msgs/msg/PerceptionReport")
    rows = [(False, 0, False), (True, 4, True), (True, 4, True), (False, 0, False), (False, 0, False),
            (True, 5, True), (True, 5, True)]
    for k, (causal, length, conv) in enumerate(rows):
        msg = PerceptionReport(header=Header(stamp=Time(sec=10 + k)),
                               senders=[SenderLink(temporary_id=7, causal=causal, link_length=length, converged=conv)])
        w.write("/perception/links", (10 + k) * 1_000_000_000, serialize_message(msg))
    w.close()
    ev = perception_report(bag)["senders"]["7"]["link_events"]
    assert ev["t1_causal_s"] == 11.0 and ev["t2_converged_s"] == 11.0
    assert ev["drops"] == [{"drop_s": 13.0, "recovered_s": 15.0, "reconverged_s": 15.0, "link_length_before": 4,
                            "link_length_after": 5}]
