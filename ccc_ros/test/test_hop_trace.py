"""HopTrace: the lockstep marks bench_graph reads are written only when asked for, keyed by stamp, in order."""
import json

from builtin_interfaces.msg import Time

from ccc_ros.nodes.common import HopTrace, stamp_ns


def test_no_trace_file_without_the_environment_switch(tmp_path, monkeypatch):
    monkeypatch.delenv("CCC_HOP_TRACE", raising=False)
    trace = HopTrace(str(tmp_path / "sim_node.json"))
    trace.mark("state_published", Time(sec=1, nanosec=20_000_000))
    trace.write()
    assert trace.marks == {} and list(tmp_path.iterdir()) == []


def test_marks_are_written_next_to_the_stats_file_keyed_by_stamp(tmp_path, monkeypatch):
    monkeypatch.setenv("CCC_HOP_TRACE", "1")
    trace = HopTrace(str(tmp_path / "planning_node.json"))
    for k in range(3):                       # three 20 ms steps
        trace.mark("state_received", Time(sec=0, nanosec=20_000_000 * k))
    trace.mark_ns("plan_published", 40_000_000)
    trace.write()
    data = json.loads((tmp_path / "planning_node.hops.json").read_text())
    stamps = [s for s, _ in data["state_received"]]
    walls = [w for _, w in data["state_received"]]
    assert stamps == [0, 20_000_000, 40_000_000]
    assert walls == sorted(walls)             # CLOCK_MONOTONIC never goes back
    assert data["plan_published"][0][0] == 40_000_000
    first, newest = data["cpu_s"]              # process CPU time at the first and the newest mark
    assert 0 <= first <= newest


def test_stamp_ns_is_exact_at_a_late_epoch():
    assert stamp_ns(Time(sec=1_700_000_000, nanosec=20_000_000)) == 1_700_000_000_020_000_000
