"""The sweep runner of the studies: every point of a sweep as one task of a Dask ``distributed`` cluster.

One code path for one machine and many: without a scheduler address the cluster is a
``distributed.LocalCluster`` of ``jobs`` worker processes (one thread each) on this machine; with
``scheduler="tcp://HOST:PORT"`` the points go to an existing cluster (``dask scheduler`` and ``dask worker``
processes started in the built environment, see docs/scale_dask.md).

What a sweep guarantees:

* results in the order of the points, whatever order they finish in; a point is a pure function of its
  arguments (its seeds are in them), so the numbers equal those of any other run of the same points;
* a point whose worker dies is run again on another worker (the scheduler reschedules the tasks of a lost
  worker, up to ``distributed.scheduler.allowed-failures`` deaths per task); a point that raises is retried
  ``retries`` times;
* a point that still failed is returned in :attr:`SweepOutcome.failed` with its parameters and the error, for
  the study's table and results.json: no point is silently lost.
"""
from __future__ import annotations

import logging
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Sequence

WORKER_WAIT_S = 60.0      # how long a sweep on a given cluster waits for its first worker
CONNECT_TIMEOUT_S = 20.0  # how long it tries to reach the scheduler


class SweepError(RuntimeError):
    """The sweep could not run at all (no scheduler at the address, no worker): nothing was computed."""


@dataclass(frozen=True)
class Point:
    """One point of a sweep: ``fn(*args)`` on a worker; ``params`` names it in tables and results.json.

    ``fn`` must be importable on the workers by its module and name (a module-level function of ccc_studies,
    ccc_ros or sim_node), ``args`` picklable; file paths among them must exist at the same paths on the workers.
    """

    fn: Callable[..., Any]
    args: tuple
    params: dict


@dataclass
class SweepOutcome:
    """``results[i]`` is point i's return value (``None`` where it failed); ``failed`` lists the failed points
    as ``{"index", "params", "error"}`` in the order of the points."""

    results: list
    failed: list[dict] = field(default_factory=list)

    @property
    def completed(self) -> list:
        """The return values of the points that completed, in the order of the points."""
        failed = {f["index"] for f in self.failed}
        return [r for i, r in enumerate(self.results) if i not in failed]


def check_scheduler_address(address: str | None) -> str | None:
    """``None`` or a ``tcp://HOST:PORT`` (also ``tls://``, ``inproc://``) address; else ValueError naming it."""
    if address is None:
        return None
    from distributed.comm import parse_address
    try:
        proto, loc = parse_address(address, strict=True)
    except ValueError as exc:
        raise ValueError(f"--scheduler: {address!r} is not an address like tcp://HOST:PORT ({exc})") from None
    if proto in ("tcp", "tls") and not loc.rpartition(":")[2].isdigit():
        raise ValueError(f"--scheduler: {address!r} has no port (tcp://HOST:PORT)")
    return address


def sweep_arguments(p, when: str = "") -> None:
    """``--jobs`` and ``--scheduler`` on a study's parser: where its points run (``when``: a help prefix)."""
    p.add_argument("--jobs", type=int, default=2,
                   help=f"{when}worker processes of the local cluster (without --scheduler)")
    p.add_argument("--scheduler", default=None, metavar="tcp://HOST:PORT",
                   help=f"{when}run the points on this Dask distributed cluster (docs/scale_dask.md), not locally")


def check_sweep_arguments(args) -> None:
    """ValueError naming ``--jobs`` or ``--scheduler`` when they cannot be used (before any point runs)."""
    if args.jobs < 1:
        raise ValueError(f"--jobs: {args.jobs} must be >= 1")
    check_scheduler_address(args.scheduler)


def run_study_sweep(points: Sequence[Point], args, desc: str, quiet: bool = False) -> SweepOutcome | None:
    """:func:`run_sweep` on the cluster a study's ``--scheduler``/``--jobs`` name; ``None`` (and the reason on
    stderr) when that cluster cannot be reached or has no worker."""
    import sys
    try:
        return run_sweep(points, scheduler=args.scheduler, jobs=args.jobs, desc=desc, quiet=quiet)
    except SweepError as exc:
        print(f"ccc study: {exc}", file=sys.stderr)
        return None


def run_sweep(points: Sequence[Point], *, scheduler: str | None = None, jobs: int = 2, retries: int = 1,
              desc: str = "sweep", quiet: bool = False) -> SweepOutcome:
    """Run every point on the cluster at ``scheduler`` (else on a local cluster of ``jobs`` processes) with a
    progress bar over the points; see the module docstring for what it guarantees."""
    if jobs < 1:
        raise ValueError(f"--jobs: {jobs} must be >= 1")
    if retries < 0:
        raise ValueError(f"retries: {retries} must be >= 0")
    check_scheduler_address(scheduler)
    if not points:
        return SweepOutcome([])
    import distributed
    cluster = None
    try:
        if scheduler is None:
            # One thread per worker process: the points are CPU-bound Python (the GIL) and each has its own
            # process state, as in a process pool. The scheduler's HTTP server (health, and the dashboard where
            # bokeh is installed) on a free port: two sweeps on one machine must not compete for 8787.
            cluster = distributed.LocalCluster(n_workers=jobs, threads_per_worker=1, processes=True,
                                               dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR)
            address = cluster.scheduler_address
        else:
            address = scheduler
        try:
            client = distributed.Client(address, timeout=f"{CONNECT_TIMEOUT_S}s")
        except (OSError, TimeoutError) as exc:
            raise SweepError(f"--scheduler: no scheduler reachable at {address} ({exc})") from None
        with client:
            try:
                client.wait_for_workers(1, timeout=WORKER_WAIT_S)
            except TimeoutError:
                raise SweepError(f"--scheduler: the cluster at {address} has no worker "
                                 f"(waited {WORKER_WAIT_S:.0f} s; start one with `dask worker {address}`)") from None
            return _run_on(client, points, retries, desc, quiet)
    finally:
        if cluster is not None:
            cluster.close()


def _run_on(client, points: Sequence[Point], retries: int, desc: str, quiet: bool) -> SweepOutcome:
    """Submit every point, collect results by point index as they finish, name the ones that failed."""
    import distributed

    from ccc_ros.cli.progress import Progress
    sweep_id = uuid.uuid4().hex[:8]     # keys unique on a cluster shared with other sweeps
    futures = [client.submit(p.fn, *p.args, key=f"{desc}-{sweep_id}-point-{i}", retries=retries, pure=False)
               for i, p in enumerate(points)]
    index = {f.key: i for i, f in enumerate(futures)}
    results: list = [None] * len(points)
    errors: dict[int, str] = {}
    progress = Progress(desc, len(points), "points", quiet=quiet, decimals=0)
    try:
        for done, fut in enumerate(distributed.as_completed(futures), 1):
            i = index[fut.key]
            if fut.status == "finished":
                results[i] = fut.result()
            else:
                errors[i] = _describe_failure(fut)
            fut.release()               # the result is here: the cluster need not keep it
            progress.update(done, f"{len(errors)} failed" if errors else "")
    finally:
        progress.close()
    failed = [{"index": i, "params": points[i].params, "error": errors[i]} for i in sorted(errors)]
    return SweepOutcome(results, failed)


def _describe_failure(fut) -> str:
    """The error of a failed point in one line (a KilledWorker says how many workers died running it)."""
    if fut.status == "cancelled":
        return "cancelled (the scheduler lost it or was shut down)"
    import traceback
    exc = fut.exception()
    frames = traceback.extract_tb(fut.traceback()) if fut.traceback() is not None else []
    # the innermost frame of the project's code says more than one inside numpy
    own = [f for f in frames if "site-packages" not in f.filename] or frames
    where = f" (at {Path(own[-1].filename).name}:{own[-1].lineno})" if own else ""
    return f"{type(exc).__name__}: {exc}{where}"


def failed_points_markdown(failed: Sequence[dict]) -> str:
    """The failed points as a markdown section for a study's table.md ('' when every point completed)."""
    if not failed:
        return ""
    lines = [f"**{len(failed)} point(s) failed** (not in the table above):", "",
             "| point | parameters | error |", "|---|---|---|"]
    for f in failed:
        params = ", ".join(f"{k}={v}" for k, v in f["params"].items())
        lines.append(f"| {f['index']} | {params} | {f['error'].replace('|', '/')} |")
    return "\n".join(lines) + "\n"
