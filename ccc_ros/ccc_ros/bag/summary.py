"""The run summary (summary.json of ``ccc run``) computed from a recorded bag and the nodes' counts."""
from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np

from .reader import open_bag, read_messages, stamp_s

SUMMARY_TOPICS = ["/sim/truth", "/vehicle/state", "/planning/desired", "/execution/command"]
TRUCK_TOPICS = ["/vehicle/state", "/planning/desired", "/execution/command"]
CERTIFICATE_TOPIC = "/planning/certificate"     # designed gains only (not every truck's bag has it)
_TRUCK_TOPIC = re.compile(r"^/truck_(\d+)(/.*)$")


def _rms(x: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(x)))) if len(x) else math.nan


def bag_truck_namespaces(bag: str | Path) -> dict[int, str]:
    """The trucks a bag holds, vehicle index -> namespace: ``/truck_<i>/...`` topics (a many-truck graph), else
    {} (a single truck's topics at the root)."""
    found = {}
    reader = open_bag(bag)
    try:
        topics = list(reader.topics)
    finally:
        reader.close()
    for topic in topics:
        m = _TRUCK_TOPIC.match(topic)
        if m and m.group(2) in TRUCK_TOPICS:
            found[int(m.group(1))] = f"truck_{m.group(1)}"
    return dict(sorted(found.items()))


def _truck_metrics(t: np.ndarray, spd: np.ndarray, gaps: np.ndarray, truck: int, state: dict, desired: dict,
                   cmd: list, transient_s: float) -> dict:
    out: dict = {"min_gap_m": float(gaps[:, truck - 1].min())}
    keys = sorted(set(state) & set(desired))
    err = np.array([[desired[k][0] - state[k][0], state[k][1] - desired[k][1]] for k in keys]).reshape(-1, 2)
    out["tracking_rms_gap_m"] = _rms(err[:, 0])
    out["tracking_rms_speed_mps"] = _rms(err[:, 1])
    out["tracking_max_gap_m"] = float(np.abs(err[:, 0]).max()) if len(err) else math.nan
    late = t >= min(transient_s, t[-1] / 2)
    v_star = float(spd[late, 0].mean())
    head_dev = float(np.abs(spd[late, 0] - v_star).max())
    truck_dev = float(np.abs(spd[late, truck] - v_star).max())
    out["speed_amplification"] = truck_dev / head_dev if head_dev > 1e-9 else math.nan
    out["v_star_mps"] = v_star
    if cmd:
        c = np.asarray([row[:4] for row in cmd])
        gears = c[:, 2].astype(int)
        out["torque_min_nm"] = float(c[:, 1].min())
        out["torque_max_nm"] = float(c[:, 1].max())
        out["brake_max_n"] = float(c[:, 3].max())
        out["gear_shifts"] = int(np.count_nonzero(np.diff(gears)))
        out["fallback_steps"] = int(sum(row[4] for row in cmd))
    return out


def certificate_from_msg(msg):
    """A recorded GainCertificate as the :class:`~ccc_ros.planning.gain_schedule.Certificate` it was made from."""
    from ..planning.gain_schedule import Certificate
    return Certificate(stamp_s(msg.header.stamp), msg.state, bool(msg.plant_stable), bool(msg.string_stable),
                       msg.peak_gain, msg.peak_omega, msg.delay_margin_s, msg.margin, msg.model, msg.model_error,
                       msg.age_s, gains={str(n): [a, b] for n, a, b in zip(msg.gain_link_length, msg.gain_alpha,
                                                                          msg.gain_beta)},
                       links=[[int(n), d, int(s)] for n, d, s in zip(msg.link_length, msg.link_delay_s,
                                                                    msg.link_sender)],
                       reasons=list(msg.reasons))


def bag_certificates(bag: str | Path, namespace: str = "") -> list:
    """The certificates a truck's planner published (its planning/certificate, ``namespace`` '' = the root)."""
    topic = f"/{namespace}{CERTIFICATE_TOPIC}" if namespace else CERTIFICATE_TOPIC
    return [certificate_from_msg(msg) for _, _, msg in read_messages(bag, [topic])]


def summarize_bag(bag: str | Path, transient_s: float = 30.0, trucks: dict[int, str] | None = None) -> dict:
    """Metrics of the trucks in a recorded run: the first truck's at the top level, every truck's in
    ``trucks`` (by vehicle index, as a string key).

    ``trucks``: vehicle index -> namespace ('' = the root); default what the bag holds
    (:func:`bag_truck_namespaces`, else the one truck /sim/truth names at the root).
    tracking_rms_gap_m: RMS of (truck gap - desired gap) = s_d - s, on matching stamps; tracking_rms_speed_mps
    likewise v - v_d. speed_amplification: max |v_truck - v*| / max |v_head - v*| for t >= transient_s,
    v* the head's mean speed there. min_gap_m: the truck's smallest bumper-to-bumper gap; collision: any
    vehicle reached the one ahead. certificate (a truck with designed gains): time certified / unverified /
    uncertified and the smallest margin, of its recorded planning/certificate messages (``certificate_summary``,
    as the in-process loop computes it from the same samples).
    """
    if trucks is None:
        trucks = bag_truck_namespaces(bag)
    truth_t, pos, spd, lengths, coll, first = [], [], [], None, False, -1
    by_topic = {}
    for ns in (trucks.values() if trucks else [""]):
        for topic in (*TRUCK_TOPICS, CERTIFICATE_TOPIC):
            by_topic[f"/{ns}{topic}" if ns else topic] = (ns, topic)
    state, desired, cmd, certs = {}, {}, {}, {}
    for ns in (trucks.values() if trucks else [""]):
        state[ns], desired[ns], cmd[ns], certs[ns] = {}, {}, [], []
    for topic, _, msg in read_messages(bag, ["/sim/truth", *by_topic]):
        if topic == "/sim/truth":
            truth_t.append(stamp_s(msg.header.stamp))
            pos.append(np.asarray(msg.position))
            spd.append(np.asarray(msg.speed))
            lengths = np.asarray(msg.length)
            coll |= bool(msg.collision)
            first = int(msg.truck_index)
            continue
        ns, kind = by_topic[topic]
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if kind == "/vehicle/state":
            state[ns][key] = (msg.position, msg.speed)
        elif kind == "/planning/desired":
            desired[ns][key] = (msg.position, msg.speed)
        elif kind == CERTIFICATE_TOPIC:
            certs[ns].append(certificate_from_msg(msg))
        else:
            cmd[ns].append((stamp_s(msg.header.stamp), msg.engine_torque, int(msg.gear), msg.brake_force,
                            bool(msg.fallback)))
    out: dict = {"duration_s": 0.0, "collision": coll}
    if not truth_t:
        return out
    t = np.asarray(truth_t)
    order = np.argsort(t, kind="stable")
    t, pos, spd = t[order], np.asarray(pos)[order], np.asarray(spd)[order]
    gaps = pos[:, :-1] - lengths[None, :-1] - pos[:, 1:]
    out["duration_s"] = float(t[-1] - t[0])
    out["collision"] = bool(coll or (gaps.size and gaps.min() < 0))
    out["min_gap_all_m"] = float(gaps.min()) if gaps.size else math.nan
    if not trucks and first > 0:
        trucks = {first: ""}
    per_truck = {i: _truck_metrics(t, spd, gaps, i, state[ns], desired[ns], cmd[ns], transient_s)
                 for i, ns in trucks.items() if i > 0}
    for i, ns in trucks.items():
        if i > 0 and certs[ns]:
            from ..planning.gain_schedule import certificate_summary
            from ..stack import CERTIFICATE_PERIOD_S
            per_truck[i]["certificate"] = certificate_summary(certs[ns], CERTIFICATE_PERIOD_S)
    if per_truck:
        out |= per_truck[min(per_truck)]
        out["trucks"] = {str(i): m for i, m in per_truck.items()}
    return out


def merge_topic_stats(stats_dir: str | Path) -> tuple[dict, dict]:
    """Per-topic {"published": n, "received": n} summed over the nodes' stats files, and the sim's extras.

    ``received`` counts deliveries to every subscribing node (a topic with two subscribers counts twice);
    ``subscribers`` says how many nodes counted it.
    """
    topics: dict = {}
    sim_extra: dict = {}
    for path in sorted(Path(stats_dir).glob("*.json")):
        data = json.loads(path.read_text())
        for topic, n in data.get("published", {}).items():
            topics.setdefault(topic, {"published": 0, "received": 0, "subscribers": 0})["published"] += n
        for topic, n in data.get("received", {}).items():
            entry = topics.setdefault(topic, {"published": 0, "received": 0, "subscribers": 0})
            entry["received"] += n
            entry["subscribers"] += 1
        if data.get("node") == "sim_node":
            sim_extra = {k: v for k, v in data.items() if k not in ("node", "published", "received")}
    return dict(sorted(topics.items())), sim_extra


def node_stats_file(stats_dir: str | Path, node: str) -> Path:
    """The stats file of ``node``'s newest instance: ``NODE.json``, or ``NODE_K.json`` of its K-th restart."""
    stats = Path(stats_dir)
    restarts = [p for p in stats.glob(f"{node}_*.json") if p.stem.rsplit("_", 1)[1].isdigit()]
    return max(restarts, key=lambda p: int(p.stem.rsplit("_", 1)[1])) if restarts else stats / f"{node}.json"


def lockstep_exactness(stats_dir: str | Path, perception_links: bool = False, namespace: str = "") -> dict:
    """Whether a lockstep run was exact, from the planning and execution nodes' stats files.

    Exact means no step depended on delivery timing: planning used every radar sample and BSM in the step
    its stamp belongs to (``late_inputs`` zero), execution answered every state with the plan of the same
    stamp (``unmatched_states``: answered after ``lockstep_wait_s`` without it — planning silent, restarted or
    starved) and its guard had every radar sample in time (``late_guard_radar``), and planning never stopped
    waiting for a perception report (``perception_wait_timeouts``, perception mode in lockstep).
    ``resent_states`` (the sim sent a state again after waiting ``lockstep_resend_s``) is reported but does
    not spoil exactness: both nodes
    answer a repeat with their previous plan or command without stepping again. Then a rerun gives the same
    truck to the bit. With ``perception_links`` (the planner's slots follow perception reports, which arrive
    at perception's own pace) the planner applies each report a fixed time after its stamp and counts those
    that came later (``late_inputs["perception"]``; a planner's stats without that counter give None). A
    missing stats file (a node that died) also gives None. ``reports_exact`` (when perception fitted in a
    worker) says whether /perception/links is exact too: every identifier model attached at its fixed tick
    (``late_fits`` zero).
    """
    from ..launch.graph import node_key
    stats = Path(stats_dir)
    try:
        plan = json.loads(node_stats_file(stats, node_key(namespace, "planning_node")).read_text())
        exe = json.loads(node_stats_file(stats, node_key(namespace, "execution_node")).read_text())
    except (OSError, ValueError):
        return {"exact": None, "reason": f"no planning/execution stats in {stats}"}
    late = plan.get("late_inputs", {})
    out = {"late_inputs": late, "unmatched_states": exe.get("lockstep_unmatched"),
           "late_guard_radar": exe.get("late_radar")}
    try:
        resent = json.loads((stats / "sim_node.json").read_text()).get("resent_states", 0)
    except (OSError, ValueError):
        resent = None
    # states the sim sent again after waiting lockstep_resend_s: answered again, never stepped twice
    out["resent_states"] = resent
    counts = [*late.values(), out["unmatched_states"], out["late_guard_radar"]]
    if "perception_wait" in plan:
        # a step that stopped waiting for perception went on without knowing what the reports would say
        out["perception_wait_timeouts"] = plan["perception_wait"].get("timeouts")
        counts.append(out["perception_wait_timeouts"])
    if perception_links and "perception" not in late:
        out["exact"], out["reason"] = None, "links assigned from perception reports, and no count of late ones"
    elif any(c is None for c in counts):
        out["exact"], out["reason"] = None, "stats files without the lockstep counters"
    else:
        out["exact"] = not any(counts)
    try:
        fits = json.loads(node_stats_file(stats, node_key(namespace, "perception_node")).read_text()).get("fits")
    except (OSError, ValueError):
        fits = None
    if fits is not None:
        # perception's identifier models come from a worker: attached at a fixed tick unless a fit was late
        # there (the truck never uses the model; /perception/links's model fields then depend on timing)
        out["late_fits"] = fits.get("late")
        out["reports_exact"] = None if out["exact"] is None else out["exact"] and fits.get("late") == 0
    return out


def format_table(summary: dict) -> str:
    """The summary as an aligned two-column table (topics as their own block)."""
    lines = []
    width = max(len(k) for k in summary)
    for key, value in summary.items():
        if key == "topics":
            continue
        if isinstance(value, float):
            value = f"{value:.4g}"
        elif isinstance(value, dict):
            value = json.dumps(value)
        lines.append(f"{key:<{width}}  {value}")
    if "topics" in summary:
        lines.append("")
        lines.append(f"{'topic':<22} {'published':>10} {'received':>10} {'subscribers':>11}")
        for topic, c in summary["topics"].items():
            lines.append(f"{topic:<22} {c['published']:>10} {c['received']:>10} {c['subscribers']:>11}")
    return "\n".join(lines)


def realtime_deadlines(stats_dir: str | Path, namespace: str = "") -> dict:
    """The realtime run's deadline accounting from the nodes' stats files: execution's plan age at use
    (p50 / p99 / max), commands from a plan older than one step, states answered more than one step after they
    arrived, states that went by unanswered and wall-time pauses; the sim's longest wall-time gap between
    commands, the steps it advanced before the command for its current state had come, answers to older states
    it ignored, and the steps its plant braked on its own (no command for ``command_timeout_s``). A node whose
    stats file is missing (it died) gives None for its part."""
    from ..launch.graph import node_key
    stats = Path(stats_dir)

    def load(node: str) -> dict | None:
        try:
            return json.loads(node_stats_file(stats, node).read_text())
        except (OSError, ValueError):
            return None
    exe, sim = load(node_key(namespace, "execution_node")), load("sim_node")
    out: dict = {"execution": None, "plant": None}
    if exe is not None and "deadlines" in exe:
        d = exe["deadlines"]
        age = d.get("plan_age_ms", {})
        out["execution"] = {"plan_age_ms": {k: age.get(k) for k in ("p50", "p99", "max")},
                            **{k: d.get(k) for k in ("commands_from_old_plan", "answered_late", "dropped_states",
                                                     "n_pauses")},
                            "fallback_steps": exe.get("fallback_steps")}
    if sim is not None and "command_gaps" in sim:
        g = sim["command_gaps"]
        out["plant"] = {k: g.get(k) for k in ("max_wall_gap_s", "late_command_steps", "plant_fallback_steps",
                                              "n_episodes", "out_of_order_commands")}
    return out


def fault_metrics(bag: str | Path, stats_dir: str | Path | None = None, step_s: float = 0.02) -> dict:
    """What a fault did to the truck, from its bag (and the nodes' stats for what the bag lost).

    Outside the safety guard's steps: the hardest deceleration of the truck (/sim/truth's acceleration over the
    step after each command) and the largest brake force commanded; over the run: collision, the smallest gap to
    the vehicle ahead, the longest stretches of sim time without a plan and without a command (stamps on
    /planning/desired and /execution/command, from 0 to the end), the guard's steps, and per topic the messages
    the nodes published that the bag does not hold (``stats_dir``).
    """
    truth, cmd, plans = [], {}, []
    for topic, _, msg in read_messages(bag, ["/sim/truth", "/execution/command", "/planning/desired"]):
        t = round(stamp_s(msg.header.stamp) / step_s)
        if topic == "/sim/truth":
            i = int(msg.truck_index)
            truth.append((t, msg.acceleration[i], msg.position[i - 1] - msg.length[i - 1] - msg.position[i],
                          bool(msg.collision)))
        elif topic == "/execution/command":
            cmd[t] = (msg.brake_force, msg.controller)
        else:
            plans.append(t)
    truth.sort()
    end = truth[-1][0] if truth else 0
    guard = {k for k, (_, c) in cmd.items() if c == "guard"}
    # the acceleration at step k is the plant's over (k-1, k]: the command of step k-1 made it
    decel = [-a for k, a, _, _ in truth if k - 1 in cmd and k - 1 not in guard]
    brakes = [b for k, (b, c) in cmd.items() if k not in guard]

    def longest_gap(steps: list[int]) -> float:
        s = sorted(set(steps))
        edges = [0, *s, end] if s else [0, end]
        return float(max(np.diff(edges)) * step_s) if len(edges) > 1 else 0.0
    out = {"collision": any(c for *_, c in truth) or bool(truth and min(g for _, _, g, _ in truth) < 0),
           "max_decel_mps2": float(max(decel)) if decel else math.nan,
           "max_brake_n": float(max(brakes)) if brakes else math.nan,
           "min_gap_m": float(min(g for _, _, g, _ in truth)) if truth else math.nan,
           "no_plan_s": longest_gap(plans), "no_command_s": longest_gap(list(cmd)), "guard_steps": len(guard)}
    if stats_dir is not None:
        topics, _ = merge_topic_stats(stats_dir)
        recorded: dict[str, int] = {}
        for topic, _, _ in read_messages(bag, list(topics)):
            recorded[topic] = recorded.get(topic, 0) + 1
        out["lost_in_bag"] = {t: c["published"] - recorded.get(t, 0) for t, c in topics.items()
                              if c["published"] - recorded.get(t, 0) > 0}
    return out
