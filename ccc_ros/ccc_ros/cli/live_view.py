"""``--foxglove [PORT]`` of ``ccc run`` and ``ccc bag play``: the live Foxglove view (ccc_ros/nodes/foxglove_node.py).

Kept free of heavy imports: ``ccc --help`` builds every parser.
"""
from __future__ import annotations

import argparse
import os
import signal
import subprocess
from pathlib import Path

DEFAULT_PORT = 8765          # Foxglove's own default for a WebSocket connection
DEFAULT_HOST = "127.0.0.1"   # local only unless asked: the view carries every topic of the run


def add_foxglove_args(p: argparse.ArgumentParser) -> None:
    """Add ``--foxglove [PORT]`` and ``--foxglove-host HOST``."""
    p.add_argument("--foxglove", nargs="?", type=int, const=DEFAULT_PORT, default=None, metavar="PORT",
                   help=f"serve every topic live over the Foxglove WebSocket protocol on PORT (default "
                        f"{DEFAULT_PORT}; 0 = any free port, named in logs/foxglove_node.log), with each "
                        "vehicle's position as a foxglove.LocationFix on /map/vehicle_<i>")
    p.add_argument("--foxglove-host", default=DEFAULT_HOST, metavar="HOST",
                   help=f"address the Foxglove server binds to (default {DEFAULT_HOST}; 0.0.0.0 for every "
                        "interface)")


def check_foxglove_args(args: argparse.Namespace, error=ValueError) -> None:
    """Raise ``error`` naming the option and value when the port is out of range or the host is empty."""
    if args.foxglove is not None and not 0 <= args.foxglove <= 65535:
        raise error(f"--foxglove: {args.foxglove} must be a port in 0..65535")
    if not args.foxglove_host:
        raise error(f"--foxglove-host: {args.foxglove_host!r} must name an address")


def foxglove_banner(host: str, port: int, log: Path) -> str:
    """The line that tells the user where to point Foxglove."""
    where = f"ws://{host}:{port}" if port else f"ws://{host}:<free port, see {log}>"
    return f"Foxglove live view on {where} (Foxglove: Open connection → Foxglove WebSocket; log {log})"


def start_foxglove_node(host: str, port: int, log: Path, use_sim_time: bool) -> subprocess.Popen:
    """Start foxglove_node beside this process (same environment, hence the same ROS_DOMAIN_ID)."""
    from ..launch.graph import find_executable
    exe = find_executable("ccc_ros", "foxglove_node")
    log.parent.mkdir(parents=True, exist_ok=True)
    with open(log, "w") as fh:
        return subprocess.Popen([str(exe), "--ros-args", "-p", f"host:={host}", "-p", f"port:={port}",
                                 "-p", f"use_sim_time:={'true' if use_sim_time else 'false'}",
                                 "--log-level", "warn"],
                                stdout=fh, stderr=subprocess.STDOUT, env=dict(os.environ, PYTHONUNBUFFERED="1"),
                                start_new_session=True)


def stop_process(proc: subprocess.Popen, timeout_s: float = 10.0) -> None:
    """SIGINT (the node closes its server), then SIGKILL after ``timeout_s``."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
