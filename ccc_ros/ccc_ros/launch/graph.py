"""Run the node graph (sim, planning, execution, recorder) as separate processes on a private DDS domain.

The executables are found through the ament index exactly as ``ros2 run`` finds them, and each gets a
standard ``--ros-args --params-file`` YAML generated from the scenario, kept in the run folder.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import yaml

from ..network import Network, NetworkError, bsm_temporary_id, perception_penetration
from . import dds
from ..planning.planner import RADAR

# lockstep, perception mode: a report applies one perception period after its stamp (on a truck it arrives a few ms
# after it and is used from the next step on), and each planning step waits (up to PERCEPTION_WAIT_S of wall time)
# until the reports it needs are there, so the run does not depend on perception's pace beside the lockstep chain
# (on 2 cores its reports had trailed the state by up to 0.48 s of sim time, 2.7 s while it started up)
PERCEPTION_REPORT_DELAY_S = 0.1
PERCEPTION_WAIT_S = 0.3    # below execution's 0.5 s wait for the plan
# A node's lockstep waits (execution for the plan, planning for perception) detect a peer process that stalled
# or died, and then go on without it. A peer composed into the same process and executor cannot stall on its
# own; it is only queued behind a long callback of another node there (perception's tick takes 0.1-0.4 s), so
# there the waits last up to this, below the sim's 30 s lockstep timeout, and the results stay those of one
# process per node.
COMPOSED_WAIT_S = 20.0
# With designed gains a planning step that (re)designs runs the design search inside the step (seconds of wall
# time on a loaded machine): execution waits for that plan as long as for a composed peer, so a lockstep run
# stays the in-process loop's and not the fallback's while the truck designs.
# lockstep: perception attaches an identifier model this long after the tick that asked for the fit (the fit runs
# in a worker at low priority; 0.5-1 s of CPU), so its reports do not depend on the worker's pace either
FIT_ATTACH_AFTER_S = 10.0
# ``ccc run --hold-at``: the sim writes "<holds so far> <sim time> <pid>" to this file in the run folder, then
# stops its own process (SIGSTOP) before it publishes the step of a hold time; the injector (faults.py) delivers
# its fault and continues it, so a fault lands at exactly its sim time however fast the run goes
HOLD_FILE = "sim_hold"
PROGRESS_POLL_S = 0.5  # [s] wall time between two looks at the sim's stats file (flushed every 1 s) for progress
CONTROL_STEP_S = 0.02  # lockstep control period: /vehicle/state, /planning/desired, /execution/command at 50 Hz
# Nodes the truck's control path does not need: planning runs on its configured or radar-only links without
# perception (its reports time out), and the Foxglove live view only listens, so the graph goes on when one of
# them dies and the run says so at the end.
OFF_CONTROL_PATH = ("perception_node", "foxglove_node")
NODES = (("recorder", "ccc_ros", "recorder_node"), ("foxglove", "ccc_ros", "foxglove_node"),
         ("perception", "ccc_ros", "perception_node"),
         ("planning", "ccc_ros", "planning_node"),
         ("execution", "ccc_ros", "execution_node"), ("sim", "sim_node", "sim_node"))
TRUCK_NODES = ("perception_node", "planning_node", "execution_node")   # one trio per truck
PROCESSES = ("node", "truck", "one")   # one OS process per node (as on a truck), per truck, or the whole graph


def truck_namespaces(network: Network) -> dict[int, str]:
    """Each CCC truck's ROS namespace by vehicle index: ``truck_<index>`` when the scenario has several trucks;
    a single truck keeps the root namespace, so its topics (and bags, and the tools that read them) are the
    single-truck contract's."""
    trucks = [v.index for v in network.trucks]
    return {i: (f"truck_{i}" if len(trucks) > 1 else "") for i in trucks}


def node_key(namespace: str, node: str) -> str:
    """The name a node of a truck goes by in the run folder (params, stats, logs): ``truck_4.planning_node``."""
    return f"{namespace}.{node}" if namespace else node


def find_executable(package: str, executable: str) -> Path:
    """``<prefix>/lib/<package>/<executable>`` from the ament index (the lookup ``ros2 run`` does)."""
    from ament_index_python.packages import PackageNotFoundError, get_package_prefix
    try:
        prefix = get_package_prefix(package)
    except PackageNotFoundError:
        raise FileNotFoundError(f"package {package!r} is not on AMENT_PREFIX_PATH: run 'make' first") from None
    path = Path(prefix) / "lib" / package / executable
    if not os.access(path, os.X_OK):
        raise FileNotFoundError(f"{path}: executable {executable!r} of {package!r} is missing")
    return path


def planner_parameters(network: Network, slots: bool = False, truck: int | None = None) -> dict:
    """The planning node's link parameters from the scenario's truck ``truck`` (vehicle index; default the
    first truck), topology from the scenario.

    ``slots`` (planning in perception mode): a V2V link only gives the link length i - j of a slot that
    perception fills with whichever broadcaster it finds causal at that length, so vehicle j need not
    broadcast itself (in a cut-in scenario the vehicle j of the slot is not even there at first)."""
    truck = network.truck_at(truck, "to plan for")
    i = truck.index
    src, alpha, beta, delay, n, lsum = [], [], [], [], [], []
    for k, lk in enumerate(truck.links):
        if lk.via == "radar":
            src.append(RADAR)
            lsum.append(0.0)
        else:
            if not slots and not network.vehicles[lk.source].broadcasts:
                raise NetworkError(f"vehicles[{i}].links[{k}].from: vehicle {lk.source} does not broadcast "
                                   "(set broadcasts: true), so the truck cannot hear it")
            src.append(bsm_temporary_id(lk.source))
            lsum.append(float(sum(network.vehicles[m].length for m in range(lk.source, i))))
        alpha.append(float(lk.alpha))
        beta.append(float(lk.beta))
        delay.append(float(lk.delay))
        n.append(i - lk.source)
    rp = truck.range_policy
    return {"link_source": src, "link_alpha": alpha, "link_beta": beta, "link_delay_s": delay,
            "link_length": n, "link_length_sum_m": lsum,
            "v_max_mps": float(rp.v_max), "h_st_m": float(rp.h_st), "h_go_m": float(rp.h_go)}


def gain_parameters(network: Network, gains: str | None = None) -> dict:
    """The planning node's gain parameters: ``gains`` (``configured`` | ``designed``: ``ccc run --gains``, else the
    scenario's planning.gains) and ``predecessor_only_alpha`` / ``_beta`` (the radar link's gains without V2V under
    designed gains, the scenario's planning.predecessor_only; -1 = the radar link's configured gains)."""
    from ..planning.gain_schedule import gains_mode
    planning = network.extra.get("planning") or {}
    try:
        mode = gains_mode(planning, gains)
    except ValueError as exc:
        raise NetworkError(f"--gains / {exc}") from None
    po = planning.get("predecessor_only")      # checked by parse_network
    return {"gains": mode, "predecessor_only_alpha": float(po["alpha"]) if po else -1.0,
            "predecessor_only_beta": float(po["beta"]) if po else -1.0}


def execution_options(network: Network, gains: str | None = None, engine_braking: bool | None = None) -> dict:
    """The execution level's ``gains`` and ``engine_braking``: the given ones, else the scenario's
    ``execution: {gains: tuned|paper, engine_braking: true|false}``, else tuned gains with engine braking."""
    from ..execution.asmc import GAIN_SETS
    ex = network.extra.get("execution") or {}
    if not isinstance(ex, dict) or set(ex) - {"gains", "engine_braking"}:
        raise NetworkError(f"execution: {ex!r} may only hold gains and engine_braking")
    gains = gains if gains is not None else ex.get("gains", "tuned")
    braking = engine_braking if engine_braking is not None else ex.get("engine_braking", True)
    if gains not in GAIN_SETS:
        raise NetworkError(f"execution.gains: {gains!r} must be one of {', '.join(GAIN_SETS)}")
    if not isinstance(braking, bool):
        raise NetworkError(f"execution.engine_braking: {braking!r} must be true or false")
    return {"gains": gains, "engine_braking": braking}


def planning_mode(network: Network, links: str | None = None) -> str:
    """How the truck's V2V links are filled: ``links`` (``ccc run --links``) or the scenario's planning.mode."""
    mode = links or (network.extra.get("planning") or {}).get("mode", "configured")
    if mode not in ("configured", "perception"):
        raise NetworkError(f"planning.mode: {mode!r} must be 'configured' or 'perception'")
    return mode


@dataclass
class RunOptions:
    """What ``ccc run`` was asked for."""

    scenario: Path
    run_dir: Path
    realtime: bool = False
    duration: float | None = None
    seed: int | None = None
    controller: str = "asmc"
    asmc_gains: str | None = None       # ASMC gain set (default: the scenario's execution.gains, else tuned)
    engine_braking: bool | None = None  # False: engine torque >= 0 (default: the scenario's, else True)
    domain_id: int | None = None
    record: bool = True
    guard: bool = True
    respawn: bool = False
    links: str | None = None      # "configured" | "perception" (default: the scenario's planning.mode)
    gains: str | None = None      # "configured" | "designed" (default: the scenario's planning.gains)
    allow_unstable: bool = False  # run a truck whose links the design check finds plant unstable
    foxglove_port: int | None = None   # serve the live Foxglove view on this port (None: no view)
    foxglove_host: str = "127.0.0.1"
    processes: str = "node"       # node | truck | one: how the graph's nodes are placed in OS processes
    discovery: dds.Discovery = field(default_factory=dds.Discovery)   # how the participants find one another
    roles: frozenset | None = None  # the parts of the graph this launcher starts (dds.parse_roles); None: all
    hold_at: tuple[float, ...] = ()  # sim times [s] at which the sim stops itself for a fault injector (faults.py)


def design_check(network: Network, scenario: Path, links: str | None = None, allow_unstable: bool = False):
    """The chapter-2 design check before any node starts (:mod:`ccc_ros.analysis.scenario_check`), of every
    truck: one whose links are not plant stable is refused (UnstableDesignError, a NetworkError) unless
    ``allow_unstable``; what is only reported (head-to-tail string stability) is printed to stderr as a warning.

    Returns:
        the first truck's :class:`~ccc_ros.analysis.scenario_check.DesignCheck` (summary.json's
        ``design_check``), with every truck's in its ``per_truck`` ({vehicle index: DesignCheck}); None for a
        chain without a truck (nothing is designed: the sim runs alone).
    """
    from ..analysis.scenario_check import UnstableDesignError, scenario_design_check
    if not network.trucks:
        return None
    checks = {}
    for truck in network.trucks:
        try:
            check = scenario_design_check(network, slots=planning_mode(network, links) == "perception",
                                          truck=None if truck is None else truck.index)
        except NetworkError as exc:
            raise NetworkError(f"{scenario}: {exc}") from None
        if not check.plant_stable and not allow_unstable:
            raise UnstableDesignError(f"{scenario}: {check.refusal()} (--allow-unstable runs it anyway)")
        # string stability is the whole network's: said once
        notes = (check.warnings() if not checks else []) + \
            ([f"running anyway (--allow-unstable): {check.refusal()}"] if not check.plant_stable else [])
        for note in notes:
            print(f"design check: warning: {scenario}: {note}", file=sys.stderr)
        checks[check.vehicle] = check
    first = next(iter(checks.values()))
    first.per_truck = checks
    return first


@dataclass
class NodeProcess:
    """One started node."""

    name: str
    proc: subprocess.Popen
    log: Path
    cmd: list[str] = field(default_factory=list)
    expected_exit: bool = False
    restarts: int = 0
    nodes: list[str] = field(default_factory=list)     # the node keys it runs (one, or a composed group)

    def runs(self, node: str) -> bool:
        """Whether ``node`` (a key such as ``sim_node`` or ``truck_4.planning_node``) is in this process."""
        return node in self.nodes


@dataclass
class GraphResult:
    """How the run ended."""

    completed: bool
    interrupted: bool
    failed: list[str] = field(default_factory=list)
    messages: list[str] = field(default_factory=list)
    respawned: list[dict] = field(default_factory=list)
    dead: list[dict] = field(default_factory=list)     # nodes that died and were not restarted


def perception_method(network: Network) -> str:
    """The scenario's ``perception.method`` (checked by :func:`parse_network`; default the first of METHODS)."""
    from ..perception import METHODS
    return (network.extra.get("perception") or {}).get("method", METHODS[0])


def perception_parameters(network: Network) -> dict:
    """perception_node's pipeline parameters from the scenario (the keywords of
    :func:`ccc_ros.perception.observation.truck_pipeline_config`)."""
    extra = network.extra.get("perception") or {}
    return {"method": perception_method(network),
            # the observer is our CCC truck: its gap is its own range policy, not the traffic's
            "own_gap_is_traffic": bool(extra.get("own_gap_is_traffic", False)),
            **{k: v for k, v in zip(("penetration", "penetration_prior_mean"), perception_penetration(extra))
               if v is not None}}      # a prior mean not given: the node's config resolves it


def node_parameter_files(network: Network, opts: RunOptions) -> dict[str, Path]:
    """Write one ROS 2 params YAML per node into run_dir/params and return their paths."""
    pdir = opts.run_dir / "params"
    sdir = opts.run_dir / "stats"
    pdir.mkdir(parents=True, exist_ok=True)
    sdir.mkdir(parents=True, exist_ok=True)
    lockstep = not opts.realtime
    from ..security.signing import create_run_pki
    duration = opts.duration or network.duration
    anchor = create_run_pki(network, opts.run_dir / "pki", valid_until_s=duration + 3600.0)
    pki = str(opts.run_dir / "pki") if (opts.run_dir / "pki").exists() else ""
    mode = planning_mode(network, opts.links)
    spaces = truck_namespaces(network)
    # subscribers the sim waits for before its first step (so nothing of the run goes unheard), per truck
    per_truck = {"/vehicle/state": 3, "/v2x/bsm": 2, "/radar/lead": 3, "/planning/desired": 1,
                 "/execution/command": 1, "/perception/links": 1 if mode == "perception" else 0}
    subs = {"/sim/truth": 0}
    for ns in spaces.values():
        subs |= {(f"/{ns}{k}" if ns else k): v for k, v in per_truck.items()}
    if not spaces:       # a chain without a truck: the last vehicle's radio and radar, for the recorder alone
        subs |= {"/v2x/bsm": 0, "/radar/lead": 0}
    if opts.record:
        subs = {k: v + 1 for k, v in subs.items()}
    subs = {k: v for k, v in subs.items() if v > 0}

    composed = opts.processes in ("truck", "one")

    def truck_params(i: int, ns: str) -> dict:
        def at(topic: str) -> str:
            return f"/{ns}{topic}" if ns else topic
        waits = {"perception_wait_s": (COMPOSED_WAIT_S if composed else PERCEPTION_WAIT_S) if lockstep else 0.0}
        gains = gain_parameters(network, opts.gains)
        long_steps = composed or gains["gains"] == "designed"
        return {
            "planning_node": {**planner_parameters(network, slots=mode == "perception", truck=i),
                              **gains,
                              "stats_file": str(sdir / f"{node_key(ns, 'planning_node')}.json"),
                              "input_delay_s": CONTROL_STEP_S if lockstep else 0.0,
                              "perception_delay_s": PERCEPTION_REPORT_DELAY_S if lockstep else 0.0,
                              **waits,
                              # real time: a design must not hold the plan past its deadline
                              "design_in_background": not lockstep,
                              "trust_anchor": str(anchor) if anchor else "",
                              "use_perception": mode == "perception",
                              "min_subscribers": subs.get(at("/planning/desired"), 0),
                              "use_sim_time": True},
            "perception_node": {"trust_anchor": str(anchor) if anchor else "",
                                **perception_parameters(network),
                                "input_delay_s": CONTROL_STEP_S if lockstep else 0.0,
                                "fit_attach_after_s": FIT_ATTACH_AFTER_S if lockstep else 0.0,
                                "min_subscribers": subs.get(at("/perception/links"), 0),
                                "stats_file": str(sdir / f"{node_key(ns, 'perception_node')}.json"),
                                "use_sim_time": True},
            "execution_node": {"controller": opts.controller, "lockstep": lockstep, "guard": opts.guard,
                               **execution_options(network, opts.asmc_gains, opts.engine_braking),
                               "step_s": CONTROL_STEP_S,
                               **({"lockstep_wait_s": COMPOSED_WAIT_S} if long_steps and lockstep else {}),
                               "input_delay_s": CONTROL_STEP_S if lockstep else 0.0,
                               "min_subscribers": subs.get(at("/execution/command"), 0),
                               "stats_file": str(sdir / f"{node_key(ns, 'execution_node')}.json"),
                               "use_sim_time": True}}
    params = {
        "sim_node": {"scenario": str(opts.scenario.resolve()), "mode": "lockstep" if lockstep else "realtime",
                     "seed": -1 if opts.seed is None else int(opts.seed),
                     "duration_s": -1.0 if opts.duration is None else float(opts.duration),
                     "wait_subscribers": [f"{k}={v}" for k, v in subs.items()], "step_s": CONTROL_STEP_S,
                     "truck_namespaces": list(spaces.values()) or [""],
                     "stats_file": str(sdir / "sim_node.json"), "use_sim_time": False, "pki_dir": pki,
                     **({"hold_at_s": [float(t) for t in opts.hold_at], "hold_file": str(opts.run_dir / HOLD_FILE)}
                        if opts.hold_at else {})},
        **{node_key(ns, node): values for i, ns in spaces.items() for node, values in truck_params(i, ns).items()},
        "recorder_node": {"output": str(opts.run_dir), "stats_file": str(sdir / "recorder_node.json"),
                          "use_sim_time": True, "log_time_offset_ns": network.start_time_ns},
    }
    if opts.foxglove_port is not None:
        params["foxglove_node"] = {"host": opts.foxglove_host, "port": int(opts.foxglove_port),
                                   "use_sim_time": True}
    files = {}
    for key, values in params.items():
        path = pdir / f"{key}.yaml"
        ns, _, node = key.rpartition(".")
        # a truck's node is named by its fully qualified name, so one file per node also works when several
        # nodes share a process
        name = f"/{ns}/{node}" if ns else node
        path.write_text(yaml.safe_dump({name: {"ros__parameters": values}}, sort_keys=False))
        files[key] = path
    return files


class Graph:
    """Start, watch and stop the node processes of one run."""

    def __init__(self, network: Network, opts: RunOptions, design=None) -> None:
        self.network = network
        self.opts = opts
        self.design = design          # the design check's result; start() runs it unless given
        self.procs: list[NodeProcess] = []
        # --domain-id, else an exported ROS_DOMAIN_ID, else a free one picked in start() (dds.default_domain_id)
        self.domain_id = opts.domain_id
        if self.domain_id is None and os.environ.get("ROS_DOMAIN_ID", "").strip():
            self.domain_id = dds.default_domain_id(opts.discovery)
        self.discovery = opts.discovery
        self.server: dds.DiscoveryServer | None = None
        self.watch: dds.SimWatch | None = None
        self.timing: dict[str, float] = {}
        self._interrupted = False
        # the run's Fast DDS profile (dds.HEARTBEAT_PERIOD_S), written into the run folder as its processes start
        self._profile_env: dict[str, str] = {}

    @property
    def env(self) -> dict[str, str]:
        """The environment of the run's processes: its domain and discovery settings, its Fast DDS profile."""
        return dict(os.environ, ROS_DOMAIN_ID=str(self.domain_id), **self.discovery.env(),
                    RMW_IMPLEMENTATION=os.environ.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp"),
                    PYTHONUNBUFFERED="1", **self._profile_env)

    def process_env(self, nodes: list[str]) -> dict[str, str]:
        """A process's environment: the run's, and under a Discovery Server a super client for a process that
        uses the graph API beyond its own topics: the recorder and the live view discover topics by name, the
        sim counts the subscribers of topics it is not on (/planning/desired) before its first step. A plain
        client only learns of the endpoints that match its own."""
        listens = any(k.rpartition(".")[2] in ("recorder_node", "foxglove_node", "sim_node") for k in nodes)
        return dict(self.env, **self.discovery.env(super_client=listens))

    def roles(self) -> frozenset[str]:
        """The parts of the graph this launcher starts (:func:`dds.parse_roles`; all of them by default)."""
        trucks = list(truck_namespaces(self.network))
        return self.opts.roles if self.opts.roles is not None else dds.parse_roles("all", trucks)

    def split(self) -> bool:
        """Whether other launchers (on other hosts) run the rest of the graph."""
        return self.roles() != dds.parse_roles("all", list(truck_namespaces(self.network)))

    def own_node(self, name: str) -> bool:
        """Whether a node seen on the domain before the start may be there: in a split run the other parts'
        nodes of this graph and their launchers' probes and watchers. A probe only looks; of two launchers
        that probe one domain at the same time the one with the larger pid gives way (dds.probe_yields)."""
        if dds.probe_yields(name):
            return True
        if not self.split():
            return False
        if name.lstrip("/").startswith((dds.PROBE_NODE, dds.WATCH_NODE)):
            return True
        mine = {dds.fully_qualified(k) for _, nodes in self.part_groups() for k, *_ in nodes}
        graph = {dds.fully_qualified(k) for _, nodes in self.process_groups(every=True) for k, *_ in nodes}
        # a node's helper nodes are named after it (planning_node_bsm_reader: its BSMs in their own executor)
        return any(name == n or name.startswith(n + "_") for n in graph - mine)

    def claim(self) -> None:
        """Start the Discovery Server this launcher runs (if any), pick a free domain (none given) or check the
        given one, so that no node of another run is on it (dds.DomainBusyError names what is there)."""
        self.discovery, self.server = dds.start_discovery(self.discovery,
                                                          self.opts.run_dir / "logs" / "discovery_server.log")
        try:
            if self.domain_id is None:
                self.domain_id = dds.default_domain_id(self.discovery)
            else:
                dds.claim_domain(self.domain_id, self.discovery, self.own_node)
        except BaseException:
            self._stop_services()
            raise

    def _stop_services(self) -> None:
        if self.watch is not None:
            self.watch.close()
            self.watch = None
        if self.server is not None:
            self.server.stop()
            self.server = None

    def start(self) -> None:
        """Check the design (:func:`design_check`, may raise), claim the domain (:meth:`claim`, may raise
        dds.DomainBusyError), then start this part's nodes (the recorder first so it hears everything), each
        process in its own session."""
        if self.design is None and self.network.trucks:
            self.design = design_check(self.network, self.opts.scenario, self.opts.links, self.opts.allow_unstable)
        self.claim()
        try:
            self._start_processes()
        except BaseException:
            self._stop([n for n in self.procs])
            self._stop_services()
            raise

    def _start_processes(self) -> None:
        files = node_parameter_files(self.network, self.opts)
        self._profile_env = dds.fastdds_profile_env(self.opts.run_dir)
        logs = self.opts.run_dir / "logs"
        logs.mkdir(parents=True, exist_ok=True)
        if self.opts.processes not in PROCESSES:
            raise ValueError(f"--processes: {self.opts.processes!r} must be one of {', '.join(PROCESSES)}")
        if "sim" not in self.roles():
            self.watch = dds.SimWatch(self.domain_id, self.discovery)
        self.timing["started"], self.timing["started_at"] = time.monotonic(), time.time()
        for name, nodes in self.part_groups():
            if len(nodes) == 1 and self.opts.processes == "node":
                key, package, exe, ns = nodes[0]
                cmd = [str(find_executable(package, exe)), "--ros-args", "--params-file", str(files[key]),
                       "--log-level", "info" if exe == "sim_node" else "warn"] + \
                    (["-r", f"__ns:=/{ns}"] if ns else [])
            else:
                cmd = [str(find_executable("ccc_ros", "graph_process")),
                       *[f"{exe}@{ns}" if ns else exe for _, _, exe, ns in nodes], "--ros-args",
                       *[a for key, *_ in nodes for a in ("--params-file", str(files[key]))],
                       "--log-level", "info" if any(exe == "sim_node" for _, _, exe, _ in nodes) else "warn"]
            log = logs / f"{name}.log"
            keys = [key for key, *_ in nodes]
            self.procs.append(NodeProcess(name, self._spawn(cmd, log, "w", self.process_env(keys)), log, cmd,
                                          expected_exit="sim_node" in keys, nodes=keys))

    def part_groups(self) -> list[tuple[str, list[tuple[str, str, str, str]]]]:
        """:meth:`process_groups` of this launcher's roles only (a composed process keeps its nodes of them)."""
        spaces, roles = truck_namespaces(self.network), self.roles()
        groups = [(name, [n for n in nodes if dds.node_role(n[0], spaces) in roles])
                  for name, nodes in self.process_groups()]
        return [(name, nodes) for name, nodes in groups if nodes]

    def process_groups(self, every: bool = False) -> list[tuple[str, list[tuple[str, str, str, str]]]]:
        """The OS processes to start, in start order (the recorder first so it hears everything): (process
        name, [(node key, package, executable, namespace), ...]) per :attr:`RunOptions.processes`. ``every``:
        the live view too, whether this run serves it or not (the names a split graph may have)."""
        spaces = truck_namespaces(self.network)
        singles, trucks = [], {ns: [] for ns in spaces.values()}
        for name, package, exe in NODES:
            if (name == "recorder" and not self.opts.record) or (name == "foxglove" and not every and
                                                                  self.opts.foxglove_port is None):
                continue
            if exe in TRUCK_NODES:
                for ns in spaces.values():
                    trucks[ns].append((node_key(ns, exe), package, exe, ns))
            else:
                singles.append((exe, package, exe, ""))
        mode = self.opts.processes
        if mode == "one":
            nodes = [n for n in singles if n[2] != "sim_node"] + [n for g in trucks.values() for n in g] + \
                [n for n in singles if n[2] == "sim_node"]
            return [("graph", nodes)]
        sim = [n for n in singles if n[2] == "sim_node"]
        head = [(key, [n]) for n in singles if n[2] != "sim_node" for key in [n[0]]]
        if mode == "truck":
            body = [(ns or "truck", group) for ns, group in trucks.items()]
        else:
            body = [(n[0], [n]) for group in trucks.values() for n in group]
        return head + body + [(sim[0][0], sim)]

    def _spawn(self, cmd: list[str], log: Path, mode: str, env: dict[str, str]) -> subprocess.Popen:
        with open(log, mode) as fh:
            return subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env, start_new_session=True)

    def _respawn(self, n: NodeProcess) -> None:
        """Start a dead process again (a restarted recorder writes a new bag in run_dir/respawn_<k>)."""
        n.restarts += 1
        cmd = list(n.cmd)
        # each instance counts in its own stats file: the dead one's last flush stays, so the run's topic counts
        # add up across the restart. A params file given after the node's own overrides it, node by node (a
        # global -p would reach every node of a composed process).
        overlay = {}
        for key in n.nodes:
            ns, _, node = key.rpartition(".")
            values = {"stats_file": str(self.opts.run_dir / "stats" / f"{key}_{n.restarts}.json")}
            if node == "recorder_node":
                values["output"] = str(self.opts.run_dir / f"respawn_{n.restarts}")
            overlay[f"/{ns}/{node}" if ns else node] = {"ros__parameters": values}
        path = self.opts.run_dir / "params" / f"{n.name}.respawn_{n.restarts}.yaml"
        path.write_text(yaml.safe_dump(overlay, sort_keys=False))
        cmd += ["--params-file", str(path)]
        with open(n.log, "a") as fh:
            fh.write(f"\n==== ccc run: restart {n.restarts} after exit code {n.proc.returncode} ====\n")
        n.proc = self._spawn(cmd, n.log, "a", self.process_env(n.nodes))

    def _stop(self, nodes: list[NodeProcess], timeout: float = 15.0) -> None:
        for n in nodes:
            if n.proc.poll() is None:
                n.proc.send_signal(signal.SIGINT)
        deadline = time.monotonic() + timeout
        for n in nodes:
            try:
                n.proc.wait(max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                n.proc.kill()
                n.proc.wait()

    def progress(self) -> dict | None:
        """The sim's ``progress`` (sim_time_s, duration_s, wall_time_s, min_gap_m) from its latest stats flush
        (every STATS_FLUSH_S), so that watching a run costs the nodes nothing; None before the first flush."""
        try:
            return json.loads((self.opts.run_dir / "stats" / "sim_node.json").read_text()).get("progress")
        except (OSError, ValueError):
            return None

    def run(self, on_poll: Callable[[], None] | None = None) -> GraphResult:
        """Wait for the sim to finish (or a node to die, or Ctrl-C), then stop the rest in order. ``on_poll`` is
        called about every PROGRESS_POLL_S meanwhile (``ccc run`` shows :meth:`progress` with it)."""
        previous = signal.signal(signal.SIGINT, self._on_sigint)
        previous_term = signal.signal(signal.SIGTERM, self._on_sigint)
        result = GraphResult(completed=False, interrupted=False)
        polled = time.monotonic()
        try:
            while True:
                if on_poll is not None and time.monotonic() - polled >= PROGRESS_POLL_S:
                    polled = time.monotonic()
                    on_poll()
                if self._interrupted:
                    result.interrupted = True
                    break
                dead = [n for n in self.procs if n.proc.poll() is not None]
                sim = next((n for n in self.procs if n.runs("sim_node")), None)
                if self._sim_finished(sim, dead):
                    result.completed = True
                    self.timing["sim_exited"] = time.monotonic()
                    break
                if dead and self.opts.respawn and sim not in dead:
                    for n in dead:
                        result.respawned.append({"node": n.name, "exit_code": n.proc.returncode,
                                                 "wall_time": time.time()})
                        self._respawn(n)
                    continue
                fatal = [n for n in dead if any(k.rpartition(".")[2] not in OFF_CONTROL_PATH for k in n.nodes)]
                for n in dead:
                    if n.name in result.failed:
                        continue
                    result.failed.append(n.name)
                    result.dead.append({"node": n.name, "exit_code": n.proc.returncode, "wall_time": time.time(),
                                        "fatal": n in fatal})
                    result.messages.append(f"{n.name} exited with code {n.proc.returncode} "
                                           f"(log: {n.log}):\n{_tail(n.log)}")
                    if n not in fatal:
                        print(f"ccc run: {n.name} died (exit {n.proc.returncode}); the truck goes on without it, "
                              f"the run will exit 1 at its end", file=sys.stderr, flush=True)
                if fatal:
                    break
                time.sleep(0.05)
        finally:
            others = [n for n in self.procs if not n.runs("recorder_node")]
            self._stop([n for n in others if not n.runs("sim_node")] + [n for n in others if n.runs("sim_node")])
            time.sleep(1.0)        # let the recorder take what is still in flight before it closes the bag
            self._stop([n for n in self.procs if n.runs("recorder_node")])
            self._stop_services()
            signal.signal(signal.SIGINT, previous)
            signal.signal(signal.SIGTERM, previous_term)
        rec = next((n for n in self.procs if n.runs("recorder_node")), None)
        if rec is not None and rec.proc.returncode not in (0, None) and rec.name not in result.failed:
            result.failed.append(rec.name)
            result.messages.append(f"{rec.name} exited with code {rec.proc.returncode}:\n{_tail(rec.log)}")
        return result

    def _sim_finished(self, sim: NodeProcess | None, dead: list[NodeProcess]) -> bool:
        """The sim ran to its end: its process exited 0, or (a part without the sim) it left the graph."""
        if sim is None:
            return self.watch is not None and self.watch.finished()
        return sim in dead and sim.proc.returncode == 0

    def _on_sigint(self, signum, frame) -> None:
        self._interrupted = True


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return "<no log>"
