#!/usr/bin/env python3
"""Emulated hosts on one machine: N Linux network namespaces joined by a bridge, for tests and demos of a graph
split across hosts (root only).

Each host ``<name>-<k>`` (k = 1..N) has loopback up, one veth interface ``eth0`` with 10.A.B.k/24 on the
bridge ``<name>br``, and (unless ``--no-multicast``) a multicast route 224.0.0.0/4 on eth0 so DDS simple
discovery reaches the other hosts; without it the hosts can only reach one another by unicast (a network
without multicast: the Discovery Server's case). Names and the subnet derive from ``<name>`` (default
``ccc<pid>``), so parallel runs do not clash.

    tools/netns.py up 3 [--name ccc123] [--no-multicast]     # create, print the hosts' addresses
    tools/netns.py exec ccc123 2 -- CMD ...                  # run CMD in host 2
    tools/netns.py run 3 [--no-multicast] -- CMD ...         # create, run CMD (HOSTS/NETNS_NAME set), remove
    tools/netns.py down ccc123                               # remove one set of hosts
    tools/netns.py cleanup [--all]                           # remove every set this tool left (prefix ccc)

As a module: ``with Hosts(3) as hosts: hosts.popen(1, [...])``; everything is removed when the block ends,
also on Ctrl-C, SIGTERM or an exception.
"""
from __future__ import annotations

import argparse
import os
import re
import signal
import subprocess
import sys
import time
import zlib
from contextlib import contextmanager

PREFIX = "ccc"          # every namespace/link this tool creates starts with it (cleanup --all removes them)
MAX_HOSTS = 250


class NamespaceError(RuntimeError):
    """Network namespaces cannot be created here (not root, no ip, or the kernel refuses)."""


def _ip(*args: str, ns: str | None = None, check: bool = True) -> subprocess.CompletedProcess:
    cmd = (["ip", "netns", "exec", ns] if ns else []) + ["ip", *args]
    out = subprocess.run(cmd, capture_output=True, text=True)
    if check and out.returncode != 0:
        raise NamespaceError(f"{' '.join(cmd)}: {out.stderr.strip() or f'exit {out.returncode}'}")
    return out


def namespaces_unavailable() -> str | None:
    """Why network namespaces cannot be used here (None when they can): tests skip with this reason."""
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    probe = f"{PREFIX}probe{os.getpid()}"
    try:
        out = subprocess.run(["ip", "netns", "add", probe], capture_output=True, text=True)
    except FileNotFoundError:
        return "the ip command (iproute2) is not installed"
    if out.returncode != 0:
        return f"ip netns add is not permitted here: {out.stderr.strip()}"
    subprocess.run(["ip", "netns", "del", probe], capture_output=True)
    return None


def subnet_of(name: str) -> str:
    """10.A.B of the set ``name`` (A in 64..191, B in 0..255, from a hash of the name)."""
    h = zlib.crc32(name.encode())
    return f"10.{64 + h % 128}.{(h >> 8) % 256}"


class Hosts:
    """``n`` emulated hosts; :meth:`up` creates them, :meth:`down` removes everything (idempotent)."""

    def __init__(self, n: int, name: str | None = None, multicast: bool = True) -> None:
        if not 1 <= n <= MAX_HOSTS:
            raise ValueError(f"hosts: {n} must be in 1..{MAX_HOSTS}")
        self.n, self.multicast = n, multicast
        self.name = name or f"{PREFIX}{os.getpid()}"
        if not self.name.startswith(PREFIX) or len(self.name) > 10:
            raise ValueError(f"--name: {self.name!r} must start with {PREFIX!r} and have at most 10 characters "
                             "(interface names are at most 15)")
        self.subnet = subnet_of(self.name)
        self.bridge = f"{self.name}br"

    def ns(self, k: int) -> str:
        if not 1 <= k <= self.n:
            raise ValueError(f"host {k}: must be in 1..{self.n}")
        return f"{self.name}-{k}"

    def address(self, k: int) -> str:
        self.ns(k)
        return f"{self.subnet}.{k}"

    def up(self) -> "Hosts":
        try:
            _ip("link", "add", self.bridge, "type", "bridge")
            # flood multicast to every port: the bridge's IGMP snooping would drop DDS's 239.255.0.1 until a
            # querier shows up
            _ip("link", "set", self.bridge, "type", "bridge", "mcast_snooping", "0")
            _ip("link", "set", self.bridge, "up")
            for k in range(1, self.n + 1):
                ns, veth = self.ns(k), f"{self.name}v{k}"
                subprocess.run(["ip", "netns", "add", ns], check=True, capture_output=True)
                _ip("link", "add", veth, "type", "veth", "peer", "name", "eth0", "netns", ns)
                _ip("link", "set", veth, "master", self.bridge)
                _ip("link", "set", veth, "up")
                _ip("link", "set", "lo", "up", ns=ns)
                _ip("addr", "add", f"{self.address(k)}/24", "dev", "eth0", ns=ns)
                _ip("link", "set", "eth0", "up", "multicast", "on" if self.multicast else "off", ns=ns)
                if self.multicast:
                    _ip("route", "add", "224.0.0.0/4", "dev", "eth0", ns=ns)
        except (NamespaceError, subprocess.CalledProcessError) as exc:
            self.down()
            raise NamespaceError(str(exc)) from None
        except BaseException:          # Ctrl-C while creating: a with-block's __exit__ would not run
            self.down()
            raise
        return self

    def down(self) -> None:
        """Remove everything of this set; a second Ctrl-C meanwhile does not cut the removal short."""
        import threading
        main = threading.current_thread() is threading.main_thread()
        previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
        try:
            remove(self.name)
        finally:
            if main:
                signal.signal(signal.SIGINT, previous)

    def command(self, k: int, argv: list[str]) -> list[str]:
        return ["ip", "netns", "exec", self.ns(k), *argv]

    def popen(self, k: int, argv: list[str], **kwargs) -> subprocess.Popen:
        """Start ``argv`` in host ``k`` (kwargs as for Popen)."""
        return subprocess.Popen(self.command(k, argv), **kwargs)

    def run(self, k: int, argv: list[str], **kwargs) -> subprocess.CompletedProcess:
        return subprocess.run(self.command(k, argv), **kwargs)

    def __enter__(self) -> "Hosts":
        self._previous = signal.signal(signal.SIGTERM, _raise_interrupt) \
            if signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, None) else None
        return self.up()

    def __exit__(self, *exc) -> None:
        self.down()
        if self._previous is not None:
            signal.signal(signal.SIGTERM, self._previous)


def _raise_interrupt(signum, frame):
    raise KeyboardInterrupt(f"signal {signum}")


def remove(name: str) -> list[str]:
    """Remove the namespaces ``<name>-*`` (their processes are killed first: a namespace with a live process
    would stay mounted) and the bridge ``<name>br``; returns what was removed."""
    removed = []
    for ns in list_namespaces():
        if ns.rpartition("-")[0] == name:
            pids = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            subprocess.run(["ip", "netns", "del", ns], capture_output=True)
            removed.append(ns)
    for link in list_links():
        if link == f"{name}br" or (link.startswith(f"{name}v") and link[len(name) + 1:].isdigit()):
            subprocess.run(["ip", "link", "del", link], capture_output=True)
            removed.append(link)
    return removed


def list_namespaces() -> list[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return [line.split()[0] for line in out.splitlines() if line.split() and line.startswith(PREFIX)]


def list_links() -> list[str]:
    out = subprocess.run(["ip", "-o", "link", "show"], capture_output=True, text=True).stdout
    names = [line.split(":")[1].strip().split("@")[0] for line in out.splitlines() if ":" in line]
    return [n for n in names if n.startswith(PREFIX)]


@contextmanager
def hosts(n: int, name: str | None = None, multicast: bool = True):
    with Hosts(n, name, multicast) as h:
        yield h


def run_split_graph(ccc: list[str], scenario, parts: dict[int, str], mode: str, out_dir, domain: int,
                    extra: tuple[str, ...] = (), name: str | None = None, timeout: float = 600.0) -> dict[int, dict]:
    """``ccc run SCENARIO --role ROLE`` of each part in its own emulated host (``parts``: host -> role) on
    ``domain``; ``mode``: ``subnet`` (multicast route on every host) or ``server`` (a Discovery Server started
    by host 1's launcher on its address, no multicast route anywhere). Data goes over UDP only, as between
    computers (Fast DDS would otherwise use shared memory: the namespaces share /dev/shm). Returns
    {host: {"rc", "summary" (the --json summary, {} if none), "stderr"}}; the hosts are gone afterwards."""
    import json
    if mode not in ("subnet", "server"):
        raise ValueError(f"mode: {mode!r} must be subnet or server")
    with Hosts(len(parts), name=name, multicast=mode == "subnet") as hosts:
        common = ["--discovery", "subnet"] if mode == "subnet" else \
            ["--discovery", f"server={hosts.address(1)}:11811"]
        env = dict(os.environ, FASTDDS_BUILTIN_TRANSPORTS="UDPv4")
        procs = {}
        for k, role in parts.items():
            start = ["--start-discovery-server"] if mode == "server" and k == 1 else []
            procs[k] = hosts.popen(k, [*ccc, "run", str(scenario), "--bag", f"{out_dir}/host{k}",
                                       "--domain-id", str(domain), "--json", "--quiet", "--role", role,
                                       *common, *start, *extra],
                                   stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        # a part that fails (a refused domain, a node that died) leaves the others waiting for it until their
        # lockstep timeouts: stop them then, so the caller gets every part's output and the failing part's reason
        deadline = time.monotonic() + timeout
        while any(p.poll() is None for p in procs.values()):
            failed = [k for k, p in procs.items() if p.poll() not in (None, 0)]
            if failed or time.monotonic() > deadline:
                for p in procs.values():
                    if p.poll() is None:
                        p.terminate()
                break
            time.sleep(0.2)
        results = {}
        for k, proc in procs.items():
            try:
                out, err = proc.communicate(timeout=60)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, err = proc.communicate()
            results[k] = {"rc": proc.returncode, "summary": json.loads(out) if out.strip() else {}, "stderr": err}
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="tools/netns.py", description=__doc__.split("\n\n")[0])
    sub = ap.add_subparsers(dest="cmd", required=True)
    up = sub.add_parser("up", help="create N hosts and print their namespaces and addresses")
    run = sub.add_parser("run", help="create N hosts, run CMD on this machine, remove them at its end")
    for p in (up, run):
        p.add_argument("n", type=int)
        p.add_argument("--name", default=None, help=f"set name (default {PREFIX}<pid>)")
        p.add_argument("--no-multicast", action="store_true", help="no multicast route (unicast only)")
    ex = sub.add_parser("exec", help="run CMD in host K of set NAME")
    ex.add_argument("name")
    ex.add_argument("k", type=int)
    down = sub.add_parser("down", help="remove set NAME")
    down.add_argument("name")
    clean = sub.add_parser("cleanup", help="remove sets whose creating process is gone (--all: every set)")
    clean.add_argument("--all", action="store_true")
    argv = sys.argv[1:] if argv is None else list(argv)
    command = argv[argv.index("--") + 1:] if "--" in argv else []   # CMD of run / exec: after "--"
    args = ap.parse_args(argv[:argv.index("--")] if "--" in argv else argv)
    if args.cmd in ("run", "exec") and not command:
        ap.error(f"{args.cmd}: give the command after --")
    try:
        if args.cmd == "up":
            h = Hosts(args.n, args.name, not args.no_multicast).up()
            for k in range(1, h.n + 1):
                print(f"{h.ns(k)} {h.address(k)}")
            return 0
        if args.cmd == "run":
            with Hosts(args.n, args.name, not args.no_multicast) as h:
                env = dict(os.environ, NETNS_NAME=h.name,
                           HOSTS=" ".join(f"{h.ns(k)}={h.address(k)}" for k in range(1, h.n + 1)))
                return subprocess.run(command, env=env).returncode
        if args.cmd == "exec":
            return subprocess.run(["ip", "netns", "exec", f"{args.name}-{args.k}", *command]).returncode
        if args.cmd == "down":
            print("\n".join(remove(args.name)) or f"nothing named {args.name}")
            return 0
        sets = {ns.rpartition("-")[0] for ns in list_namespaces()} | \
            {link[:-2] for link in list_links() if link.endswith("br")}
        for name in sorted(sets):
            digits = name[len(PREFIX):]
            pid = re.match(r"\d*", digits).group()   # the creating process: ccc<pid>[suffix]
            if args.all or not (pid and os.path.exists(f"/proc/{pid}")):
                print("\n".join(remove(name)))
        return 0
    except (NamespaceError, ValueError) as exc:
        print(f"netns: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
