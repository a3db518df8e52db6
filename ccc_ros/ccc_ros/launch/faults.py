"""Fault injection into a running ``ccc run``: SIGKILL or SIGSTOP/SIGCONT of one node at a given sim time.

Used by the fault tests and by the fault-matrix study (docs/faults.md); the run is an ordinary ``ccc run``
process, the fault an ordinary signal to one node's process, found by its params file in the run folder. The run
is started with ``--hold-at`` the faults' times: the sim stops itself there (sim_node.node.SimHold), so each fault
lands at its sim time exactly, however fast the run goes.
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


def wait_for_hold(run_dir: Path, count: int, timeout: float = 90.0, proc: subprocess.Popen | None = None,
                  poll_s: float = 0.002) -> tuple[float, int]:
    """Wait until the sim (``ccc run --hold-at``) has stopped itself at its ``count``-th hold; (the hold's sim time,
    the sim's pid). TimeoutError after ``timeout`` s of wall time, RuntimeError when ``proc``, the run, ended
    first. The run is stopped while it waits, so polling often costs it nothing."""
    from .graph import HOLD_FILE
    path = Path(run_dir) / HOLD_FILE
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        try:
            k, t, pid = path.read_text().split()
            if int(k) >= count and _stopped(int(pid)):
                return float(t), int(pid)
        except (OSError, ValueError):
            pass                    # no hold yet
        if proc is not None and proc.poll() is not None:
            raise RuntimeError(f"the run ended (exit {proc.returncode}) before its hold {count}")
        time.sleep(poll_s)
    raise TimeoutError(f"the sim did not reach its hold {count} within {timeout} s")


def _stopped(pid: int) -> bool:
    """Whether process ``pid`` is stopped by a signal (state T in /proc/PID/stat)."""
    with open(f"/proc/{pid}/stat") as fh:
        return fh.read().rpartition(")")[2].split()[0] == "T"


@dataclass(frozen=True)
class Fault:
    """One fault: ``kind`` "kill" (SIGKILL) or "stop" (SIGSTOP, SIGCONT ``pause_s`` of wall time later) of
    ``node`` at the sim's first step at or after ``at_s``, before the sim publishes it."""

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

    def inject(self, run_dir: Path, hold: int, proc: subprocess.Popen | None = None, timeout: float = 120.0) -> None:
        """Wait for the sim's ``hold``-th hold (the run started with ``--hold-at`` this fault's ``at_s`` among its
        times), deliver the fault, continue the sim; returns after the SIGCONT of a stop. The node is frozen or
        dead before the sim publishes the step of ``at_s``, at any run speed."""
        from .graph import CONTROL_STEP_S
        t, sim = wait_for_hold(run_dir, hold, timeout, proc)
        if not self.at_s - 1e-9 <= t < self.at_s + CONTROL_STEP_S:      # the first step at or after at_s
            os.kill(sim, signal.SIGCONT)
            raise RuntimeError(f"fault at {self.at_s} s: the sim's hold {hold} is at {t} s (was --hold-at given?)")
        pid = node_pid(run_dir, self.node)
        if self.kind == "kill":
            os.kill(pid, signal.SIGKILL)
            if pid != sim:
                os.kill(sim, signal.SIGCONT)
            return
        # the sim is held already; a node that shares its process is frozen with it
        if pid != sim:
            os.kill(pid, signal.SIGSTOP)
            os.kill(sim, signal.SIGCONT)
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
    from .graph import HOLD_FILE
    faults = sorted([fault] if isinstance(fault, Fault) else (fault or []), key=lambda f: f.at_s)
    (Path(run_dir) / HOLD_FILE).unlink(missing_ok=True)      # a hold file is this run's only
    hold = ["--hold-at", ",".join(repr(f.at_s) for f in faults)] if faults else []
    proc = subprocess.Popen([sys.executable, str(exe), "run", str(scenario), "--bag", str(run_dir), "--json", *hold,
                             *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        for k, f in enumerate(faults, start=1):
            f.inject(run_dir, k, proc)
        out, err = proc.communicate(timeout=timeout)
    except BaseException as exc:
        proc.kill()
        _, err = proc.communicate()
        if isinstance(exc, RuntimeError) and proc.returncode is not None:
            # a run that ended before its fault: what it said is why
            raise RuntimeError(f"{exc}; its stderr ends: {err[-2000:]}") from exc
        raise
    try:
        summary = json.loads(out)
    except ValueError:
        # stdout carries whatever else the run's process or its libraries print: the summary the run wrote beside
        # its bag is the same one
        try:
            summary = json.loads((Path(run_dir) / "summary.json").read_text())
        except (OSError, ValueError):
            summary = {}
    return proc.returncode, summary, err
