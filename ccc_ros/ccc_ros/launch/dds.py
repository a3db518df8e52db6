"""The DDS side of a run: which domain it owns, how its participants discover one another, and which part of
the graph a launcher starts when the graph is split across hosts.

A run owns its ROS domain: before anything starts, the launcher joins the domain with the run's own discovery
settings, listens for a bounded time and refuses the domain when ROS nodes that are not the run's are there
(two graphs on one domain would hear each other's /vehicle/state and the lockstep would step on foreign
messages without an error).
"""
from __future__ import annotations

import os
import shutil
import socket
import subprocess
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

# How long a launcher listens on a domain before it calls the domain free. Fast DDS's simple discovery sends a
# new participant's announcement 5 times 100 ms apart and every participant answers a new one at once, then the
# endpoints and the ROS node names (ros_discovery_info) follow within a few hundred ms; a Discovery Server
# client pings its server every 450 ms until it is matched. 1.5 s covers both with margin on a loaded machine;
# the listening ends early as soon as something foreign is seen.
PROBE_WAIT_S = 1.5
DOMAIN_IDS = range(1, 102)       # the ROS domains that map to valid UDP ports for any participant count
PROBE_NODE = "ccc_domain_probe"  # the probe's node name prefix (…_<pid>)
WATCH_NODE = "ccc_part_watch"    # a split part's watcher of the sim (…_<pid>)
DISCOVERY_MODES = ("localhost", "subnet", "server")
DEFAULT_SERVER_PORT = 11811      # the Discovery Server's conventional UDP port


class DiscoveryError(ValueError):
    """A bad --discovery / --role value (the message names the option and the value)."""


class DomainBusyError(RuntimeError):
    """The domain has ROS nodes that are not this run's."""


# ---- discovery -----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Discovery:
    """How the run's participants find one another.

    ``localhost``: simple discovery limited to this host (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST);
    ``subnet``: simple discovery by multicast on the subnet (SUBNET); ``server``: Fast DDS Discovery Server
    clients of ``servers`` (ROS_DISCOVERY_SERVER), no multicast. ``start_server``: the launcher starts the
    server of ``servers[0]`` itself (on a free port of 127.0.0.1 when no address was given)."""

    mode: str = "localhost"
    servers: tuple[tuple[str, int], ...] = ()
    start_server: bool = False

    def env(self, super_client: bool = False) -> dict[str, str]:
        """The environment variables a participant of this run gets. ``super_client`` (server mode): the
        participant learns every endpoint from the server, not only those matching its own, as the ROS graph
        API needs (the recorder discovers topics by name; the domain probe lists nodes)."""
        if self.mode == "localhost":
            return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
        if self.mode == "subnet":
            return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET"}
        if not self.servers:
            raise DiscoveryError("--discovery server: no server address yet (start_server() first)")
        # the server's position in the list is its id (fast-discovery-server -i K)
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET",
                "ROS_DISCOVERY_SERVER": ";".join(f"{h}:{p}" for h, p in self.servers),
                "ROS_SUPER_CLIENT": "TRUE" if super_client else "FALSE"}

    def describe(self) -> str:
        if self.mode != "server":
            return self.mode
        where = ",".join(f"{h}:{p}" for h, p in self.servers) or "127.0.0.1:<free port>"
        return f"server={where}" + (" (started here)" if self.start_server else "")


def parse_discovery(text: str | None, start_server: bool = False) -> Discovery:
    """``--discovery localhost|subnet|server|server=HOST:PORT[,HOST:PORT]`` (default localhost).

    ``server`` alone: the launcher starts a Discovery Server on a free port of 127.0.0.1 (one host);
    ``server=…``: the clients use these servers, and with ``start_server`` this launcher also starts the first."""
    text = (text or "localhost").strip()
    mode, _, rest = text.partition("=")
    if mode not in DISCOVERY_MODES:
        raise DiscoveryError(f"--discovery: {text!r} must be localhost, subnet, server or server=HOST:PORT[,...]")
    if mode != "server":
        if rest or start_server:
            raise DiscoveryError(f"--discovery: {text!r} takes no addresses and starts no server")
        return Discovery(mode)
    if not rest:
        return Discovery("server", (), True)
    servers = []
    for item in rest.split(","):
        host, sep, port = item.strip().rpartition(":")
        if not sep or not host:
            raise DiscoveryError(f"--discovery: server address {item!r} must be HOST:PORT")
        try:
            number = int(port)
        except ValueError:
            raise DiscoveryError(f"--discovery: server port {port!r} of {item!r} is not a number") from None
        if not 1 <= number <= 65535:
            raise DiscoveryError(f"--discovery: server port {number} of {item!r} must be in 1..65535")
        servers.append((host, number))
    return Discovery("server", tuple(servers), start_server)


def free_udp_port(host: str = "127.0.0.1") -> int:
    """A UDP port nobody is bound to on ``host`` now (the OS's pick)."""
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind((host, 0))
        return s.getsockname()[1]


def discovery_server_command(host: str, port: int, server_id: int = 0) -> list[str]:
    """``fast-discovery-server -i ID -l HOST -p PORT`` from the Fast DDS wheel (its bin/ next to python)."""
    exe = shutil.which("fast-discovery-server") or str(Path(os.sys.executable).parent / "fast-discovery-server")
    if not os.access(exe, os.X_OK):
        raise FileNotFoundError("fast-discovery-server (Fast DDS wheel) is not on PATH: run 'make' first")
    return [exe, "-i", str(server_id), "-l", host, "-p", str(port)]


def discovery_server_env() -> dict[str, str]:
    """The wheel's server executable is linked against the Fast DDS libraries the wheels keep in lib/ and in
    site-packages/ros_fastrtps.libs/ (auditwheel's vendored copies), which are not on the loader's path."""
    import sysconfig
    prefix = Path(sysconfig.get_paths()["purelib"])
    dirs = [str(Path(os.sys.prefix) / "lib"), str(prefix / "ros_fastrtps.libs")]
    old = os.environ.get("LD_LIBRARY_PATH", "")
    return dict(os.environ, LD_LIBRARY_PATH=":".join(dirs + ([old] if old else [])))


class DiscoveryServer:
    """A Fast DDS Discovery Server this launcher runs for the length of the run (log in ``log``)."""

    def __init__(self, host: str, port: int, log: Path, server_id: int = 0) -> None:
        self.host, self.port, self.log = host, port, log
        log.parent.mkdir(parents=True, exist_ok=True)
        with open(log, "w") as fh:
            self.proc = subprocess.Popen(discovery_server_command(host, port, server_id), stdout=fh,
                                         stderr=subprocess.STDOUT, env=discovery_server_env(),
                                         start_new_session=True)

    def alive(self) -> bool:
        return self.proc.poll() is None

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.send_signal(2)
            try:
                self.proc.wait(5.0)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait()


def start_discovery(discovery: Discovery, log: Path) -> tuple[Discovery, DiscoveryServer | None]:
    """Start the server ``discovery`` asks the launcher to run; returns the discovery with its address filled
    in, and the server (None when there is nothing to start)."""
    if discovery.mode != "server" or not discovery.start_server:
        return discovery, None
    if discovery.servers:
        host, port = discovery.servers[0]
    else:
        host, port = "127.0.0.1", free_udp_port("127.0.0.1")
        discovery = Discovery("server", ((host, port),), True)
    return discovery, DiscoveryServer(host, port, log)


# ---- the reliable protocol's timing -----------------------------------------------------------------------------
# A reliable reader that lost samples (a reader process stopped while its writer went on: more samples than the
# 512 descriptors of its Fast DDS shared-memory port) holds every newer sample back until the lost ones are
# repaired, and a repair starts only at the writer's next periodic heartbeat: 3 s by Fast DDS's default, so a
# planning node stalled for a second would hear no state and no radar for up to 3 s more (in lockstep the sim
# runs on the fallback meanwhile, possibly to the end of the run). Execution falls back on a plan older than
# stale_after_s (0.3 s); a stalled node must be heard again well within that, so the writers of a run send
# their periodic heartbeat every 0.05 s. A writer sends it only while a reader has samples unacknowledged, so
# a healthy graph pays nothing for it.
HEARTBEAT_PERIOD_S = 0.05
FASTDDS_PROFILE_FILE = "fastdds_profiles.xml"
# Fast DDS 2.x reads FASTRTPS_DEFAULT_PROFILES_FILE, 3.x FASTDDS_DEFAULT_PROFILES_FILE
PROFILE_ENV_VARS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")


def fastdds_profile_xml(heartbeat_period_s: float = HEARTBEAT_PERIOD_S) -> str:
    """A Fast DDS XML profile file whose default data writer sends its periodic heartbeat every
    ``heartbeat_period_s`` (the ROS QoS of each publisher still comes from the topic contract)."""
    if not (heartbeat_period_s > 0 and heartbeat_period_s < 3600):
        raise ValueError(f"heartbeat period: {heartbeat_period_s!r} must be > 0 s and < 3600 s")
    ns = int(round(heartbeat_period_s * 1e9))
    return ('<?xml version="1.0" encoding="UTF-8" ?>\n'
            '<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">\n'
            '  <data_writer profile_name="ccc_writer" is_default_profile="true">\n'
            '    <times>\n'
            f'      <heartbeatPeriod><sec>{ns // 1_000_000_000}</sec>'
            f'<nanosec>{ns % 1_000_000_000}</nanosec></heartbeatPeriod>\n'
            '    </times>\n'
            '  </data_writer>\n'
            '</profiles>\n')


def fastdds_profile_env(folder: Path, environ: dict[str, str] | None = None) -> dict[str, str]:
    """The environment that gives a run's processes the profile of :func:`fastdds_profile_xml`, written to
    ``folder``/fastdds_profiles.xml; nothing when the user's environment names a profile file of its own (theirs
    is used as it is, heartbeat included)."""
    environ = os.environ if environ is None else environ
    if any(environ.get(k, "").strip() for k in PROFILE_ENV_VARS):
        return {}
    path = Path(folder) / FASTDDS_PROFILE_FILE
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(fastdds_profile_xml())
    return {k: str(path) for k in PROFILE_ENV_VARS}


# ---- what is on a domain ---------------------------------------------------------------------------------------
@dataclass
class DomainView:
    """The ROS nodes and topics a probe saw on a domain (its own node left out)."""

    domain_id: int
    nodes: list[str] = field(default_factory=list)
    topics: list[str] = field(default_factory=list)

    def describe(self, limit: int = 8) -> str:
        def few(items):
            return ", ".join(items[:limit]) + (f" (+{len(items) - limit} more)" if len(items) > limit else "")
        return f"nodes {few(self.nodes) or '-'}; topics {few(self.topics) or '-'}"


@contextmanager
def ros_context(domain_id: int, env: dict[str, str], name: str):
    """An rclpy context and node on ``domain_id`` with ``env`` in force while it initialises (rcl reads the
    discovery range, Fast DDS the discovery server variables, when the participant is created)."""
    import rclpy
    from rclpy.node import Node
    saved = {k: os.environ.get(k) for k in env}
    os.environ.update(env)
    ctx = rclpy.Context()
    try:
        rclpy.init(context=ctx, domain_id=domain_id)
        node = Node(name, context=ctx)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)


def graph_view(node, domain_id: int) -> DomainView:
    """What ``node`` sees of the ROS graph now (fully qualified node names, topic names), itself left out."""
    own = node.get_fully_qualified_name()
    nodes = sorted({f"{ns.rstrip('/')}/{name}" for name, ns in node.get_node_names_and_namespaces()} - {own})
    topics = sorted(name for name, _ in node.get_topic_names_and_types()
                    if name not in ("/rosout", "/parameter_events"))
    return DomainView(domain_id, nodes, topics)


def probe_domain(domain_id: int, discovery: Discovery, allowed=lambda name: False,
                 wait_s: float = PROBE_WAIT_S) -> DomainView:
    """Listen on ``domain_id`` for ``wait_s`` (the run's discovery settings, a super client under a Discovery
    Server) and return the nodes ``allowed`` does not accept, and every topic seen; returns as soon as one such
    node is seen."""
    with ros_context(domain_id, discovery.env(super_client=True), f"{PROBE_NODE}_{os.getpid()}") as node:
        deadline = time.monotonic() + wait_s
        while True:
            view = graph_view(node, domain_id)
            view.nodes = [n for n in view.nodes if not allowed(n)]
            if view.nodes or time.monotonic() >= deadline:
                return view
            time.sleep(0.1)


def probe_yields(name: str) -> bool:
    """Whether ``name`` is another launcher's domain probe with a larger pid than ours: it will see our probe
    and give way, so ours need not (two runs started together on one domain: exactly one goes on)."""
    prefix = f"/{PROBE_NODE}_"
    pid = name[len(prefix):] if name.startswith(prefix) else ""
    return pid.isdigit() and int(pid) > os.getpid()


def claim_domain(domain_id: int, discovery: Discovery, allowed=lambda name: False,
                 wait_s: float = PROBE_WAIT_S) -> None:
    """Raise DomainBusyError naming what is there when ``domain_id`` holds ROS nodes ``allowed`` rejects."""
    view = probe_domain(domain_id, discovery, allowed, wait_s)
    if view.nodes:
        raise DomainBusyError(f"ROS_DOMAIN_ID={domain_id} is in use ({discovery.describe()} discovery): "
                              f"{view.describe()}; another run is there — choose another --domain-id, or leave "
                              "it out to get a free one")


def default_domain_id(discovery: Discovery, wait_s: float = PROBE_WAIT_S, start: int | None = None) -> int:
    """An exported ROS_DOMAIN_ID, else the first domain, from one derived from the pid on, where a probe sees
    no ROS node (:func:`probe_domain`)."""
    exported = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if exported:
        try:
            value = int(exported)
        except ValueError:
            raise DiscoveryError(f"ROS_DOMAIN_ID: {exported!r} is not a number") from None
        if value not in DOMAIN_IDS and value != 0:
            raise DiscoveryError(f"ROS_DOMAIN_ID: {value} must be in 0..101")
        return value
    ids = list(DOMAIN_IDS)
    first = (os.getpid() if start is None else start) % len(ids)
    for domain in ids[first:] + ids[:first]:
        if not probe_domain(domain, discovery, probe_yields, wait_s=wait_s).nodes:
            return domain
    raise DomainBusyError(f"every ROS domain {ids[0]}..{ids[-1]} has ROS nodes on it")


# ---- parts of a split graph ------------------------------------------------------------------------------------
ROLE_NAMES = ("all", "sim", "recorder", "truck:K")


def parse_roles(text: str | None, trucks: list[int]) -> frozenset[str]:
    """``--role all|sim|recorder|truck:K`` (comma-separated for several): the parts of the graph this launcher
    starts; ``trucks`` are the scenario's truck vehicle indices. Returns {"sim", "recorder", "truck:K", ...}."""
    every = {"sim", "recorder", *(f"truck:{i}" for i in trucks)}
    roles = set()
    for item in (text or "all").split(","):
        item = item.strip()
        if item == "all":
            roles |= every
        elif item in ("sim", "recorder"):
            roles.add(item)
        elif item.startswith("truck:"):
            k = item.partition(":")[2]
            if not k.isdigit() or int(k) not in trucks:
                raise DiscoveryError(f"--role: {item!r}: the scenario's trucks are vehicles "
                                     f"{', '.join(map(str, trucks)) or '(none)'}")
            roles.add(f"truck:{int(k)}")
        else:
            raise DiscoveryError(f"--role: {item!r} must be one of {', '.join(ROLE_NAMES)}")
    return frozenset(roles)


def node_role(key: str, namespaces: dict[int, str]) -> str:
    """The role a node key (``sim_node``, ``truck_4.planning_node``, ``planning_node``) belongs to; the live
    view goes with the recorder (both only listen)."""
    ns, _, node = key.rpartition(".")
    if node == "sim_node":
        return "sim"
    if node in ("recorder_node", "foxglove_node"):
        return "recorder"
    index = next(i for i, space in namespaces.items() if space == ns)
    return f"truck:{index}"


def fully_qualified(key: str) -> str:
    """``truck_4.planning_node`` -> ``/truck_4/planning_node``; ``sim_node`` -> ``/sim_node``."""
    ns, _, node = key.rpartition(".")
    return f"/{ns}/{node}" if ns else f"/{node}"


class SimWatch:
    """A split part without the sim ends when the sim leaves the graph: a node on the run's domain that
    reports whether the sim (``/sim_node``) has been seen and has gone again."""

    def __init__(self, domain_id: int, discovery: Discovery) -> None:
        self._cm = ros_context(domain_id, discovery.env(super_client=True), f"{WATCH_NODE}_{os.getpid()}")
        self.node = self._cm.__enter__()
        self.seen = False

    def finished(self) -> bool:
        here = "/sim_node" in {f"{ns.rstrip('/')}/{n}" for n, ns in self.node.get_node_names_and_namespaces()}
        if here:
            self.seen = True
        return self.seen and not here

    def close(self) -> None:
        self._cm.__exit__(None, None, None)
