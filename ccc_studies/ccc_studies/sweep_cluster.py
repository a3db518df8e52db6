"""A Dask cluster of separate processes on this machine, as it runs across hosts: one ``dask scheduler`` and
``dask worker`` processes (``--no-nanny``: a worker is one process, so killing it is a worker's death, not a
restart by its nanny). For the tests and benchmarks of :mod:`ccc_studies.sweep`, and a quick cluster by hand::

    python -m ccc_studies.sweep_cluster --workers 2     # prints the address; Ctrl-C stops it

On several hosts the same commands run by hand (docs/scale_dask.md).
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

START_TIMEOUT_S = 120.0     # a scheduler or worker start on a loaded 2-core machine (imports) takes seconds


def dask_command() -> list[str]:
    """The ``dask`` command of this Python environment (the one the workers must import ccc_studies from)."""
    exe = Path(sys.executable).parent / "dask"
    if not exe.exists():
        raise FileNotFoundError(f"{exe}: no `dask` command next to {sys.executable} (pip install distributed)")
    return [str(exe)]


class ProcessCluster:
    """``with ProcessCluster(workers=2) as c:`` a scheduler at ``c.address`` and ``workers`` worker processes
    (``c.workers``: their ``Popen``), each ``--nthreads 1``; everything is stopped on exit."""

    def __init__(self, workers: int = 2, log_dir: Path | None = None) -> None:
        if workers < 0:
            raise ValueError(f"workers: {workers} must be >= 0")
        self._tmp = tempfile.TemporaryDirectory(prefix="ccc_dask_")
        self.dir = Path(self._tmp.name)
        self.log_dir = Path(log_dir) if log_dir else self.dir
        self.scheduler_file = self.dir / "scheduler.json"
        self.scheduler: subprocess.Popen | None = None
        self.workers: list[subprocess.Popen] = []
        self.address = ""
        self._n = workers

    def __enter__(self) -> "ProcessCluster":
        try:
            self.start()
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def _spawn(self, name: str, args: list[str]) -> subprocess.Popen:
        log = open(self.log_dir / f"{name}.log", "w")
        try:
            return subprocess.Popen([*dask_command(), *args], stdout=log, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL, env=os.environ.copy())
        finally:
            log.close()

    def start(self) -> None:
        """Start the scheduler (``--port 0``: a free port, read back from the scheduler file) and the workers,
        and wait until every worker has joined."""
        self.scheduler = self._spawn("scheduler", ["scheduler", "--host", "127.0.0.1", "--port", "0",
                                                   "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(self.scheduler_file)])
        deadline = time.monotonic() + START_TIMEOUT_S
        while not self._read_address():
            if self.scheduler.poll() is not None:
                raise RuntimeError(f"dask scheduler exited ({self.scheduler.returncode}): "
                                   f"{(self.log_dir / 'scheduler.log').read_text()[-2000:]}")
            if time.monotonic() > deadline:
                raise TimeoutError(f"dask scheduler: no {self.scheduler_file} after {START_TIMEOUT_S:.0f} s")
            time.sleep(0.1)
        for _ in range(self._n):
            self.add_worker()
        self.wait_for_workers(self._n)

    def _read_address(self) -> bool:
        try:
            self.address = json.loads(self.scheduler_file.read_text())["address"]
        except (OSError, ValueError, KeyError):
            return False
        return True

    def add_worker(self) -> subprocess.Popen:
        """One more worker process (one thread, no nanny)."""
        k = len(self.workers)
        w = self._spawn(f"worker{k}", ["worker", "--scheduler-file", str(self.scheduler_file), "--nworkers", "1",
                                       "--nthreads", "1", "--no-nanny", "--dashboard-address", "127.0.0.1:0",
                                       "--name", f"worker{k}"])
        self.workers.append(w)
        return w

    def wait_for_workers(self, n: int) -> None:
        """Until ``n`` workers are connected to the scheduler."""
        from distributed import Client
        with Client(self.address, timeout=f"{START_TIMEOUT_S}s") as client:
            client.wait_for_workers(n, timeout=START_TIMEOUT_S)

    def close(self) -> None:
        """Stop the workers and the scheduler (SIGTERM, then SIGKILL for one that does not stop)."""
        for p in [*self.workers, self.scheduler]:
            if p is not None and p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in [*self.workers, self.scheduler]:
            if p is None:
                continue
            try:
                p.wait(timeout=15)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        self._tmp.cleanup()


def main(argv: list[str] | None = None) -> int:
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    a = ap.parse_args(argv)
    with ProcessCluster(a.workers) as c:
        print(f"scheduler {c.address}, {a.workers} workers (logs in {c.log_dir}); Ctrl-C stops them", flush=True)
        try:
            while all(p.poll() is None for p in [c.scheduler, *c.workers]):
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
