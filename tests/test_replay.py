"""``ccc replay``: imported OpenACC and road-experiment bags through perception and planning, open loop."""
import importlib.util
import json
from pathlib import Path

import yaml
from ccc_ros.bag.reader import read_messages, stamp_s
from ccc_ros.cli.main import build_parser
from ccc_ros.launch.replay import replay_parameters

from .conftest import REPO, ccc, unique_domain_id


def test_openacc_excerpt_replays_through_perception_and_planning(tmp_path):
    src = REPO / "ccc_ros" / "test" / "data" / "openacc" / "short4_v1-4_45s.csv"
    imported = tmp_path / "imported"
    assert ccc("bag", "import-openacc", str(src), "--ego", "4", "--out", str(imported)).returncode == 0
    out = tmp_path / "replayed"
    proc = ccc("replay", str(imported), "--out", str(out), "--rate", "4", "--report", str(tmp_path / "r.json"),
               "--domain-id", str(unique_domain_id()))
    assert proc.returncode == 0, proc.stderr[-2000:]
    # progress on stderr (not a terminal: a line per 10 % of the bag's state span, the last at 100 %)
    lines = [line for line in proc.stderr.splitlines() if line.startswith("ccc replay: ") and " % (" in line]
    percents = [int(line.split(" % (")[0].split()[-1]) for line in lines]
    assert 1 <= len(lines) <= 11 and percents == sorted(set(percents)) and percents[-1] == 100, lines
    done, total = lines[-1].split(" % (")[1].split(" bag s")[0].split("/")
    assert done == total and 44.0 < float(total) < 45.0, lines[-1]
    report = json.loads((tmp_path / "r.json").read_text())
    # a recorded car: its radar gap is a sample of the traffic's spacing (the default), and the node got it
    assert report["method"] == "posterior" and report["own_gap_is_traffic"] is True
    params = yaml.safe_load((out / "params" / "perception_node.yaml").read_text())
    assert params["perception_node"]["ros__parameters"]["own_gap_is_traffic"] is True
    assert set(report["senders"]) == {"1", "2", "3"}          # the three vehicles ahead of observer 4
    for rec in report["senders"].values():
        assert set(rec) == {"causal_first_s", "link_length", "final_causal", "link_converged_s", "prediction_rms_mps",
                            "link_events"}
    links = [stamp_s(m.header.stamp) for _, _, m in read_messages(out, ["/perception/links"])]
    desired = [m for _, _, m in read_messages(out, ["/planning/desired"])]
    # 45 s of bag at 10 Hz (perception) and at the ego-state rate (planning), allowing the first second
    assert len(links) > 0.8 * 45 / 0.1 and max(links) - min(links) > 40.0
    assert len(desired) > 0.8 * 450 and all(m.links[0].radar for m in desired)


def test_an_imported_road_experiment_replays_with_every_broadcaster_tracked(tmp_path):
    """A road-experiment bag has no GNSS (latitude, longitude and heading NaN, the along-road position given):
    its BSMs pass the input gate and every broadcaster reaches perception. Until stop 18 every one of them was
    rejected as non_finite_heading and the replay report had no sender at all."""
    spec = importlib.util.spec_from_file_location("road_mat", REPO / "ccc_ros" / "test" / "road_mat.py")
    road_mat = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(road_mat)
    mat, _ = road_mat.platoon_mat(tmp_path)                  # 3 vehicles, 10 s
    imported = tmp_path / "imported"
    assert ccc("bag", "import-road-experiment", mat, "--ego", "3", "--out", str(imported)).returncode == 0
    out = tmp_path / "replayed"
    proc = ccc("replay", str(imported), "--out", str(out), "--rate", "2", "--report", str(tmp_path / "r.json"),
               "--domain-id", str(unique_domain_id()))
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert set(json.loads((tmp_path / "r.json").read_text())["senders"]) == {"1", "2"}
    rejected = {kv.key for _, _, m in read_messages(out, ["/diagnostics"]) for st in m.status
                if st.name == "/perception_node" for kv in st.values if kv.key.startswith("rejected.")}
    assert rejected == set()


def test_the_replay_report_keeps_the_last_link_length_when_the_link_drops(tmp_path):
    """Per sender: the link length is the last one reported while the link had one (a link dropped at the
    end keeps it, as the offline report's final n̂), final_causal says it was dropped."""
    from builtin_interfaces.msg import Time
    from ccc_msgs.msg import PerceptionReport, SenderLink
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Header
    from ccc_ros.bag.writer import BagWriter
    from ccc_ros.launch.replay import perception_report
    bag = tmp_path / "links"
    w = BagWriter(bag)
    w.add_topic("/perception/links", "ccc_msgs/msg/PerceptionReport")
    for k, (causal, length) in enumerate([(False, 0), (True, 4), (True, 4), (False, 0)]):
        msg = PerceptionReport(header=Header(stamp=Time(sec=10 + k)),
                               senders=[SenderLink(temporary_id=7, causal=causal, link_length=length)])
        w.write("/perception/links", (10 + k) * 1_000_000_000, serialize_message(msg))
    w.close()
    rec = perception_report(bag)["senders"]["7"]
    assert rec["causal_first_s"] == 1.0 and rec["link_length"] == 3 and rec["final_causal"] is False


def test_replay_of_a_missing_bag_is_a_clear_error(tmp_path):
    proc = ccc("replay", str(tmp_path / "nothing"), "--out", str(tmp_path / "o"))
    assert proc.returncode == 2 and "not a bag folder" in proc.stderr


def test_a_recorded_truck_is_replayed_without_its_own_gap_as_a_traffic_sample():
    """--no-own-gap-is-traffic (a recorded CCC truck: its gap follows its own range policy) reaches the
    perception node's parameters; the default keeps it on."""
    parser = build_parser()
    on = parser.parse_args(["replay", "some_bag"])
    off = parser.parse_args(["replay", "some_bag", "--no-own-gap-is-traffic"])
    assert on.own_gap_is_traffic is True and off.own_gap_is_traffic is False
    for args, expected in ((on, True), (off, False)):
        params = replay_parameters(Path("out"), args.calibrate_h_av, args.method, args.own_gap_is_traffic)
        assert params["perception_node"]["own_gap_is_traffic"] is expected
