"""The CLI's contract with its user: exit codes (README, Commands), ``bag info --json``, progress on stderr, and a
``--help`` that does not load the numerical stack."""
import io
import json
import os
import subprocess
import sys
from pathlib import Path

import yaml

from ccc_ros.bag.importers import PROGRESS_EVERY, import_spmd
from ccc_ros.cli.main import main
from ccc_ros.cli.progress import Progress

DATA = Path(__file__).resolve().parent / "data"
RP = {"v_max": 30, "h_st": 5, "h_go": 35}


def network(tmp_path, alpha, beta, name):
    """A human driver behind the head and a CCC vehicle behind it with a link to each (the gains given are those
    of its link to the head), at h* = 20 m."""
    path = tmp_path / name
    path.write_text(yaml.safe_dump({"range_policy": RP, "h_star": 20, "vehicles": [
        {"kind": "head"},
        {"kind": "human", "links": [{"from": 0, "alpha": 0.6, "beta": 0.7, "delay": 0.5}]},
        {"kind": "ccc", "links": [{"from": 1, "alpha": 0.6, "beta": 0.7, "delay": 0.5},
                                  {"from": 0, "alpha": alpha, "beta": beta, "delay": 0.2}]}]}))
    return str(path)


def test_design_check_exits_0_on_a_stable_verdict_and_1_on_an_unstable_one(tmp_path, capsys):
    # beta = 0.8 on the head link makes the chain string stable; without it the human link's amplification
    # stays; beta = -2 puts a root at 0.633 in the right half plane
    cases = {"stable": (0.0, 0.8, 0), "string_unstable": (0.0, 0.0, 1), "plant_unstable": (0.0, -2.0, 1)}
    verdicts = {}
    for name, (alpha, beta, code) in cases.items():
        assert main(["design", "check", network(tmp_path, alpha, beta, f"{name}.yaml")]) == code, name
        verdicts[name] = json.loads(capsys.readouterr().out)
    assert verdicts["stable"]["plant_stable"] is True and verdicts["stable"]["string_stable"] is True
    assert verdicts["stable"]["sup_gain"] == 1.0
    assert verdicts["string_unstable"]["plant_stable"] is True
    assert verdicts["string_unstable"]["string_stable"] is False
    assert abs(verdicts["string_unstable"]["sup_gain"] - 3.0009) < 1e-3      # |G| peaks at 3.0 near 1.45 rad/s
    assert verdicts["plant_unstable"]["plant_stable"] is False
    assert abs(verdicts["plant_unstable"]["rightmost_root_real"] - 0.6333) < 1e-3
    # bad input stays 2, whatever the verdict would have been
    assert main(["design", "check", str(tmp_path / "missing.yaml")]) == 2


def test_bag_info_json_describes_an_imported_bag(tmp_path, capsys):
    out = tmp_path / "bag"
    assert main(["bag", "import-spmd", str(DATA / "spmd" / "bsm_header.csv"), "--out", str(out)]) == 0
    imported = json.loads(capsys.readouterr().out)
    assert main(["bag", "info", "--json", str(out)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["files"] == ["bag_0.mcap"] and info["storage_identifier"] == "mcap"
    assert info["size_bytes"] == (out / "bag_0.mcap").stat().st_size
    assert info["message_count"] == sum(imported["messages"].values()) == 20      # the file's 20 rows
    assert info["topics"] == [{"topic": "/v2x/bsm", "type": "ccc_msgs/msg/BasicSafetyMessage", "count": 20,
                               "serialization_format": "cdr"}]
    # the file's Gentimes are 277387259500000 ... 277387359820000 us after 2004-01-01 UTC (1072915200 s)
    assert info["start_time_ns"] == (1072915200 + 277387259.5) * 10**9
    assert abs(info["duration_s"] - 100.32) < 1e-6
    assert abs(info["start_time_ns"] / 1e9 - imported["start_s"]) < 1e-6
    # the text form is printed from the same dict
    assert main(["bag", "info", str(out)]) == 0
    text = capsys.readouterr().out
    assert "Messages:          20" in text and "Duration:          100.320 s" in text
    assert main(["bag", "info", "--json", str(tmp_path / "nothing")]) == 2


def test_plain_progress_prints_a_line_per_10_percent():
    stream = io.StringIO()
    bar = Progress("ccc run", 300.0, "sim s", stream=stream, tty=False)
    for t in [0.5, 29.9, 30.0, 31.0, 95.0, 94.0, 299.0, 300.0]:      # a step back (94) is ignored
        bar.update(t, f"min gap {t / 10:.1f} m")
    bar.close()
    assert stream.getvalue().splitlines() == [
        "ccc run:  10 % (30.0/300.0 sim s), min gap 3.0 m",
        "ccc run:  31 % (95.0/300.0 sim s), min gap 9.5 m",       # one line though 20 % and 30 % were crossed
        "ccc run:  99 % (299.0/300.0 sim s), min gap 29.9 m",     # the 90 % line, floored: never 100 % too early
        "ccc run: 100 % (300.0/300.0 sim s), min gap 30.0 m"]


def test_tty_progress_is_a_bar_and_quiet_is_silent():
    stream = io.StringIO()
    bar = Progress("ccc bag import-spmd", 5000, "messages", stream=stream, tty=True, decimals=0)
    bar.update(5000, "done")
    bar.close()
    assert "\r" in stream.getvalue() and "5000/5000 messages" in stream.getvalue()
    quiet = io.StringIO()
    for tty in (True, False):
        bar = Progress("x", 10.0, "s", quiet=True, stream=quiet, tty=tty)
        bar.update(10.0)
        bar.close()
    assert quiet.getvalue() == ""


def test_an_importer_reports_the_messages_it_has_written(tmp_path):
    calls = []
    res = import_spmd([DATA / "spmd" / "bsm_header.csv"], tmp_path / "bag", progress=lambda k, n: calls.append((k, n)))
    n = sum(res.counts.values())
    assert n == 20 and PROGRESS_EVERY > n
    assert calls == [(0, 20), (20, 20)]


def test_help_does_not_import_numpy_or_scipy():
    code = ("import sys; from ccc_ros.cli.main import build_parser; build_parser(); "
            "print(sorted(m for m in ('numpy', 'scipy', 'rclpy', 'mcap', 'yaml') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
