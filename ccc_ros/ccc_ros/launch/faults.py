"""Fault injection into a running ``ccc run``: SIGKILL or SIGSTOP/SIGCONT of one node at a given sim time.

Used by the fault tests and by the fault-matrix study (docs/faults.md); the run is an ordinary ``ccc run``
process, the fault an ordinary signal to one node's process, found by its params file in the run folder.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import struct
import sys
import time
from dataclasses import dataclass
from pathlib import Path

FAULT_KINDS = ("kill", "stop")


def node_pid(run_dir: Path, node: str) -> int:
    """The pid of ``node`` (e.g. "planning_node") of the run in ``run_dir``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            with open(f"/proc/{entry}/cmdline") as fh:
                cmd = fh.read().split("\0")
        except OSError:
            continue
        if str(Path(run_dir) / "params" / f"{node}.yaml") in cmd:
            found.append(int(entry))
    if len(found) != 1:
        raise LookupError(f"{node} of {run_dir}: {len(found)} processes ({found})")
    return found[0]


def recorded_sim_time(run_dir: Path) -> float:
    """The newest /clock the recorder has flushed to the run's bag (-1 before any); the recorder flushes at
    least every 0.5 s of bag time."""
    from ..bag.reindex import recover_messages
    mcaps = sorted(Path(run_dir).glob("*.mcap"))
    if not mcaps or mcaps[0].stat().st_size == 0:
        return -1.0
    _, channels, msgs, _ = recover_messages(mcaps[0])
    clock = [c.id for c in channels.values() if c.topic == "/clock"]
    # the Clock message itself (CDR: 4-byte header, int32 sec, uint32 nanosec), not the log time, which a sim
    # bag offsets by its scenario's start_time
    times = [struct.unpack_from("<iI", m.data, 4) for m in msgs if clock and m.channel_id == clock[0]]
    return max(sec + nsec * 1e-9 for sec, nsec in times) if times else -1.0


def wait_for_sim_time(run_dir: Path, t_sim: float, timeout: float = 90.0, proc: subprocess.Popen | None = None,
                      poll_s: float = 0.2) -> None:
    """Poll the run's bag until the sim has passed ``t_sim`` (TimeoutError after ``timeout`` s of wall time, or
    RuntimeError when ``proc``, the run, ended first)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if recorded_sim_time(run_dir) >= t_sim:
            return
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"the run ended (exit {proc.returncode}) before {t_sim} s of sim time")
        time.sleep(poll_s)
    raise TimeoutError(f"the sim did not reach {t_sim} s within {timeout} s")


@dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` "kill" (SIGKILL) or "stop" (SIGSTOP, SIGCONT ``pause_s`` of wall time later) of
    ``node`` once the sim has passed ``at_s``."""

    node: str
    kind: str
    at_s: float
    pause_s: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in FAULT_KINDS:
            raise ValueError(f"fault kind: {self.kind!r} must be one of {', '.join(FAULT_KINDS)}")
        if self.kind == "stop" and not self.pause_s > 0:
            raise ValueError(f"fault pause_s: {self.pause_s!r} must be > 0 s for a stop")

    def label(self) -> str:
        return f"{self.node} {'SIGKILL' if self.kind == 'kill' else f'SIGSTOP {self.pause_s:g} s'}"

    def inject(self, run_dir: Path, proc: subprocess.Popen | None = None, timeout: float = 120.0) -> None:
        """Wait for ``at_s``, then deliver the fault (returns after the SIGCONT of a stop)."""
        wait_for_sim_time(run_dir, self.at_s, timeout, proc)
        pid = node_pid(run_dir, self.node)
        if self.kind == "kill":
            os.kill(pid, signal.SIGKILL)
            return
        os.kill(pid, signal.SIGSTOP)
        try:
            time.sleep(self.pause_s)      # the fault itself: how long the process is frozen
        finally:
            os.kill(pid, signal.SIGCONT)


def run_with_fault(scenario: Path, run_dir: Path, fault: Fault | list[Fault] | None, *args: str,
                   timeout: float = 600.0) -> tuple[int, dict, str]:
    """``ccc run SCENARIO --bag RUN_DIR --json ARGS`` with ``fault`` (or each of a list, in the order of their
    ``at_s``, each after the one before has ended) injected; (exit code, summary, stderr)."""
    from .graph import find_executable
    exe = find_executable("ccc_ros", "ccc")
    proc = subprocess.Popen([sys.executable, str(exe), "run", str(scenario), "--bag", str(run_dir), "--json", *args],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for f in sorted([fault] if isinstance(fault, Fault) else (fault or []), key=lambda f: f.at_s):
            f.inject(run_dir, proc)
        out, err = proc.communicate(timeout=timeout)
    except BaseException:
        proc.kill()
        proc.communicate()
        raise
    try:
        summary = json.loads(out)
    except ValueError:
        summary = {}
    return proc.returncode, summary, err
