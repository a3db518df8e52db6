"""Shared helpers of the cross-package tests: unique DDS domains and running ``ccc`` as a process."""
from __future__ import annotations

import itertools
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
_domains = itertools.count()


def unique_domain_id() -> int:
    """A ROS_DOMAIN_ID in 1..101 unique within this test session (and unlikely to clash across sessions).

    Under pytest-xdist each worker draws from its own slice of 1..101 (gw0 the first, gw1 the next, ...), so two
    graphs started at the same time by two workers never share a domain.
    """
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1"))
    worker = int(os.environ.get("PYTEST_XDIST_WORKER", "gw0").removeprefix("gw"))
    size = 101 // workers
    return 1 + worker * size + (os.getpid() * 7 + next(_domains)) % size


def ccc(*args: str, timeout: float = 240.0, env: dict | None = None) -> subprocess.CompletedProcess:
    """Run the installed ``ccc`` command (as ./ccc would) and capture its output."""
    from ccc_ros.launch.graph import find_executable
    exe = find_executable("ccc_ros", "ccc")
    return subprocess.run([sys.executable, str(exe), *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, **(env or {})})


def ccc_parallel(runs: dict, jobs: int | None = None, timeout: float = 240.0) -> dict:
    """Several independent ``ccc`` commands ({key: argv}), ``jobs`` at a time; {key: CompletedProcess}.

    ``jobs`` defaults to 2 in a one-process pytest run and to 1 under pytest-xdist (tools/test.sh runs two
    workers): the other worker's file runs a graph of its own, and two graphs at a time is what 2 cores hold.

    A lockstep graph keeps about 1.4 of our 2 cores busy (its nodes hand each step to one another), so two
    graphs side by side finish in less wall time than one after the other; each must have its own
    ``--domain-id``. Only for tests that assert bounds: under overload (three graphs on 2 cores) a lockstep run
    was seen to differ from its twin by 5 cm of truck position, so bit-equality tests run one graph at a time.
    """
    from concurrent.futures import ThreadPoolExecutor
    if jobs is None:
        jobs = 1 if int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1")) > 1 else 2
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = {key: pool.submit(ccc, *argv, timeout=timeout) for key, argv in runs.items()}
        return {key: f.result() for key, f in futures.items()}


@pytest.fixture
def domain_id() -> int:
    return unique_domain_id()
