"""A stalled reliable reader hears its writer again within execution's stale-plan time after it resumes.

A reader process stopped (SIGSTOP) while its writer publishes more samples than the 512 descriptors of a
Fast DDS shared-memory port loses some; a reliable reader then holds every newer sample back until they are
repaired, which starts at the writer's next periodic heartbeat. With Fast DDS's default period (3 s) the
reader heard nothing for 0.5-2.7 s after SIGCONT (25-131 states at 50 Hz); the profile a run gives its
processes (launch.dds.fastdds_profile_env) bounds that by its heartbeat period.

The two sides are separate processes with the QoS of the sim's state writer and the planning node's reader
(tests/reliable_peer.py); they are driven through their pipes, the writer paced at the control step.
"""
from __future__ import annotations

import os
import select
import signal
import subprocess
import sys
import time

import pytest

from ccc_ros.launch import dds
from ccc_ros.launch.graph import CONTROL_STEP_S

from .conftest import REPO, unique_domain_id

pytestmark = pytest.mark.graph

BURST = 600          # states published while the reader is stopped: more than a shared-memory port holds
STALE_AFTER_S = 0.3  # execution's stale_after_s: a plan older than this sends the truck to the fallback
GIVE_UP = 400        # paced states after which the reader counts as deaf (8 s at 50 Hz)


def _peer(role: str, env: dict) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tests.reliable_peer", role, "stalled_reader/state"],
                            cwd=REPO, env=env, text=True, stdin=subprocess.PIPE, stdout=subprocess.PIPE)


def _heard(reader: subprocess.Popen) -> list[int]:
    """Sequence numbers the reader printed so far (without blocking)."""
    out = []
    while select.select([reader.stdout], [], [], 0)[0]:
        line = reader.stdout.readline()
        if not line:
            break
        out.append(int(line.split()[1]))
    return out


def test_a_stalled_state_reader_hears_the_sim_again_before_execution_falls_back(tmp_path):
    env = {**os.environ, "ROS_DOMAIN_ID": str(unique_domain_id()), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           **dds.fastdds_profile_env(tmp_path, environ={})}
    reader, writer = _peer("reader", env), _peer("writer", env)

    def send(what) -> int:
        writer.stdin.write(f"{what}\n")
        writer.stdin.flush()
        return int(writer.stdout.readline().split()[1])

    try:
        # matched: the reader hears a paced state
        for _ in range(GIVE_UP):
            send("pace")
            time.sleep(CONTROL_STEP_S)
            if _heard(reader):
                break
        else:
            pytest.fail("the reader never heard the writer")
        os.kill(reader.pid, signal.SIGSTOP)
        try:
            last = send(BURST)
        finally:
            os.kill(reader.pid, signal.SIGCONT)
        # the writer goes on at the control step; count the states until the reader hears one newer than the burst
        for k in range(1, GIVE_UP + 1):
            send("pace")
            time.sleep(CONTROL_STEP_S)
            if any(s > last for s in _heard(reader)):
                break
        assert k <= STALE_AFTER_S / CONTROL_STEP_S, \
            f"the reader heard a new state only after {k} states ({k * CONTROL_STEP_S:.2f} s) at 50 Hz"
    finally:
        for p in (reader, writer):
            p.kill()
            p.communicate()
