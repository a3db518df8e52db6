"""The sim's hold for fault injection (ccc run --hold-at): it stops its own process before publishing a hold
time's step, and the injector's wait finds it stopped there, hold after hold."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

from ccc_ros.cli.run import parse_hold_at
from ccc_ros.launch.faults import wait_for_hold
from ccc_ros.launch.graph import HOLD_FILE
from ccc_ros.network import NetworkError
from sim_node.node import SimHold

# a sim's step loop in a child process: steps of 20 ms, holds at 0.05 s (not on the grid) and at 0.1 s
CHILD = """
import sys
from sim_node.node import SimHold
hold = SimHold([0.1, 0.05], sys.argv[1])
for k in range(8):
    hold.at(0.02 * k)
    print(round(0.02 * k, 2), flush=True)
"""


def test_the_sim_stops_itself_at_each_hold_and_the_injector_finds_it_there(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", CHILD, str(tmp_path / HOLD_FILE)], stdout=subprocess.PIPE,
                            text=True)
    try:
        t, pid = wait_for_hold(tmp_path, 1, timeout=60, proc=proc)
        assert pid == proc.pid and t == pytest.approx(0.06)       # the first step at or after 0.05 s
        os.kill(pid, signal.SIGCONT)
        t, pid = wait_for_hold(tmp_path, 2, timeout=60, proc=proc)
        assert t == pytest.approx(0.1)
        os.kill(pid, signal.SIGCONT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGCONT)
            proc.kill()
    # every step was published once, the held ones after the hold
    assert out.split() == ["0.0", "0.02", "0.04", "0.06", "0.08", "0.1", "0.12", "0.14"]


def test_a_run_that_ends_before_its_hold_is_an_error(tmp_path):
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    with pytest.raises(RuntimeError, match="before its hold 1"):
        wait_for_hold(tmp_path, 1, timeout=60, proc=proc)


def test_hold_times_are_checked():
    assert parse_hold_at("5, 3.5") == (3.5, 5.0) and parse_hold_at("") == ()
    with pytest.raises(NetworkError, match="--hold-at: 'soon' is not a sim time"):
        parse_hold_at("3,soon")
    with pytest.raises(NetworkError, match="--hold-at: '-1' is not a sim time"):
        parse_hold_at("-1")
    with pytest.raises(ValueError, match="parameter hold_at_s: nan"):
        SimHold([float("nan")], "/tmp/x")
    with pytest.raises(ValueError, match="parameter hold_file: ''"):
        SimHold([1.0], "")
