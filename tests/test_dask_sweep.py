"""Study sweeps on a Dask cluster of separate processes: a worker SIGKILLed mid-sweep loses no point, and the
numbers are those of running the same points here."""
import argparse
import json
import os
import queue
import re
import signal
import subprocess
import sys
import threading
import time

import pytest

from ccc_studies.degraded_v2v import sweep_points
from ccc_studies.sweep import Point, check_scheduler_address, failed_points_markdown, run_sweep
from ccc_studies.sweep_cluster import ProcessCluster

from .conftest import REPO

SCENARIO = REPO / "scenarios" / "default.yaml"
LOSS = ("0.0", "0.2", "0.4", "0.6", "0.8")
LATENCY = ("0.0", "0.2", "0.4", "0.6")
DURATION = "2"                        # sim seconds per point: short points, 40 of them
N_POINTS = 2 * len(LOSS) * len(LATENCY)
WAIT_S = 240.0                        # a bound for a loaded machine, not a timing assertion


def _progress_reader(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)


def _wait_for(predicate, what: str, proc: subprocess.Popen):
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        got = predicate()
        if got:
            return got
        assert proc.poll() is None, f"the sweep ended before {what}"
        time.sleep(0.05)
    pytest.fail(f"no {what} within {WAIT_S:.0f} s")


def test_a_worker_killed_mid_sweep_loses_no_point_and_changes_no_number(tmp_path):
    from distributed import Client

    from ccc_ros.launch.graph import find_executable
    out = tmp_path / "study"
    with ProcessCluster(workers=2, log_dir=tmp_path) as cluster, Client(cluster.address) as client:
        pid_of = client.run(os.getpid)             # {worker address: its process id}
        victim = cluster.workers[0]
        victim_addr = next(a for a, pid in pid_of.items() if pid == victim.pid)
        proc = subprocess.Popen([sys.executable, str(find_executable("ccc_ros", "ccc")), "study", "degraded-v2v",
                                 str(SCENARIO), "--loss", *LOSS, "--latency", *LATENCY, "--duration", DURATION,
                                 "--scheduler", cluster.address, "--out", str(out)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=os.environ.copy())
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=_progress_reader, args=(proc.stderr, lines), daemon=True).start()
        stderr: list[str] = []
        try:
            def done_points() -> int:
                while not lines.empty():
                    line = lines.get()
                    if line is not None:
                        stderr.append(line)
                found = [int(m.group(1)) for m in (re.search(r"\((\d+)/\d+ points\)", x) for x in stderr) if m]
                return max(found, default=0)

            # some points done (the plain progress lines come every 10 %), then the victim holding a point
            _wait_for(lambda: done_points() >= N_POINTS // 10, "first points done", proc)
            held = _wait_for(lambda: client.processing().get(victim_addr), "a point on the victim", proc)
            os.kill(victim.pid, signal.SIGKILL)
            killed_at = done_points()
            stdout, rest = proc.communicate(timeout=WAIT_S)
            stderr.append(rest)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
        assert victim.wait(timeout=30) == -signal.SIGKILL
        assert killed_at < N_POINTS, "the kill came after the sweep"
        assert list(client.scheduler_info()["workers"]) != [victim_addr]

    assert proc.returncode == 0, "".join(stderr)[-3000:]
    results = json.loads((out / "results.json").read_text())
    assert results["failed_points"] == []
    rows = results["results"]
    assert len(rows) == N_POINTS
    held_index = int(str(held[0]).rsplit("-", 1)[1])           # the point the killed worker was running
    assert 0 <= held_index < N_POINTS
    # the same points run one after the other in this process: the same numbers, in the same order
    args = argparse.Namespace(scenarios=[SCENARIO], loss=[float(x) for x in LOSS],
                              latency=[float(x) for x in LATENCY], duration=float(DURATION), burst_length=5.0,
                              links=None)
    local = [p.fn(*p.args) for p in sweep_points(args)]
    assert rows == local
    assert "failed" not in (out / "table.md").read_text()


def _half(x: float) -> float:
    if x == 3:
        raise ValueError(f"x: {x} is not allowed here")
    return x / 2


def test_a_point_that_fails_is_named_with_its_parameters_and_the_others_keep_their_order():
    points = [Point(_half, (float(i),), {"x": i}) for i in range(6)]
    out = run_sweep(points, jobs=1, retries=1, desc="halves", quiet=True)
    assert out.results == [0.0, 0.5, 1.0, None, 2.0, 2.5]
    assert out.completed == [0.0, 0.5, 1.0, 2.0, 2.5]
    assert out.failed == [{"index": 3, "params": {"x": 3}, "error": out.failed[0]["error"]}]
    assert out.failed[0]["error"].startswith("ValueError: x: 3.0 is not allowed here (at test_dask_sweep.py:")
    md = failed_points_markdown(out.failed)
    assert "| 3 | x=3 | ValueError" in md and md.startswith("**1 point(s) failed**")


def test_bad_scheduler_addresses_are_refused_by_name():
    assert check_scheduler_address("tcp://10.0.0.5:8786") == "tcp://10.0.0.5:8786"
    for bad in ("10.0.0.5:8786", "tcp://10.0.0.5"):
        with pytest.raises(ValueError, match="--scheduler"):
            check_scheduler_address(bad)
    with pytest.raises(ValueError, match="--jobs"):
        run_sweep([], jobs=0)
