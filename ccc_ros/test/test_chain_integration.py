"""The delayed-chain integrator against an independent method-of-steps integration with scipy solve_ivp."""
import numpy as np
from scipy.integrate import solve_ivp

from ccc_ros.models.chain import ChainSimulator
from ccc_ros.models.range_policy import RangePolicy
from ccc_ros.network import parse_network

TAU = 0.5        # one delay for every link, so the method of steps works interval by interval
ALPHA, BETA = 0.6, 0.7
RP = RangePolicy(30.0, 5.0, 35.0)


def head_speed(t):
    return 15.0 + 3.0 * np.sin(0.8 * np.asarray(t))


def method_of_steps(n_followers, s0, v0, t_end):
    """Integrate the human chain (2.8) interval by interval: on [k tau, (k+1) tau] the delayed states are known."""
    lengths = 4.5
    pieces = []          # dense solutions of previous intervals

    def past(t):
        """(s, v) of the followers at t <= current interval start."""
        if t <= 0:
            return s0 + v0 * t, v0.copy()
        for t0, t1, sol in pieces:
            if t0 - 1e-12 <= t <= t1 + 1e-12:
                y = sol(t)
                return y[:n_followers], y[n_followers:]
        raise AssertionError(t)

    def s_head(t):
        # head position: integral of head_speed, s_head(0) = 0
        return 15.0 * t - 3.0 / 0.8 * (np.cos(0.8 * t) - 1.0) if t > 0 else 15.0 * t

    def rhs(t, y):
        sd, vd = past(t - TAU)
        s_ahead = np.concatenate([[s_head(t - TAU)], sd[:-1]])
        v_ahead = np.concatenate([[head_speed(t - TAU) if t - TAU > 0 else 15.0], vd[:-1]])
        h = s_ahead - lengths - sd
        acc = ALPHA * (RP.speed(h) - vd) + BETA * (v_ahead - vd)
        return np.concatenate([y[n_followers:], acc])

    y = np.concatenate([s0, v0])
    t = 0.0
    while t < t_end - 1e-12:
        t1 = min(t + TAU, t_end)
        sol = solve_ivp(rhs, (t, t1), y, rtol=1e-10, atol=1e-10, dense_output=True, method="DOP853")
        pieces.append((t, t1, sol.sol))
        y = sol.y[:, -1]
        t = t1
    return y[:n_followers], y[n_followers:]


def test_heun_history_buffer_matches_method_of_steps():
    n = 3
    vehicles = [{"length": 4.5, "profile": {"kind": "sinusoid", "mean": 15.0, "amplitude": 3.0, "omega": 0.8}}]
    vehicles += [{"length": 4.5, "links": [{"from": i, "alpha": ALPHA, "beta": BETA, "delay": TAU}]}
                 for i in range(n)]
    net = parse_network({"range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0}, "vehicles": vehicles})
    s0, v0 = ChainSimulator.initial_state(net, 15.0)
    sim = ChainSimulator(net, head_speed, dt=0.005, s0=s0, v0=v0)
    sim.run(20.0)
    s_ref, v_ref = method_of_steps(n, s0[1:], v0[1:], 20.0)
    # the perturbation is several metres; second-order integration at dt = 5 ms agrees to millimetres
    assert np.max(np.abs(sim.s[1:] - s_ref)) < 5e-3
    assert np.max(np.abs(sim.v[1:] - v_ref)) < 2e-3
    assert np.ptp(sim.v[1:]) > 0.5     # the comparison is not between two resting chains


def test_non_grid_delay_is_interpolated_not_rounded():
    """A delay of 0.503 s must not behave like 0.50 s or 0.51 s: compare with dt halved."""
    def run(dt):
        vehicles = [{"length": 4.5, "profile": {"kind": "sinusoid", "mean": 15.0, "amplitude": 3.0,
                                                "omega": 1.2}},
                    {"length": 4.5, "links": [{"from": 0, "alpha": ALPHA, "beta": BETA, "delay": 0.503}]}]
        net = parse_network({"range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0}, "vehicles": vehicles})
        sim = ChainSimulator(net, lambda t: 15.0 + 3.0 * np.sin(1.2 * t), dt=dt)
        sim.run(15.0)
        return sim.v[1]
    assert abs(run(0.01) - run(0.005)) < 2e-4


def _stop_and_go_chain(dt, n_vehicles=21, duration=80.0):
    """The peer benchmark's workload (benchmarks/bench_peers.py) shortened: OVM drivers (0.3, 0.5, 0.5 s),
    head 22.5 + 6 cos(0.18 t); string unstable, so the tail reaches stop-and-go."""
    from ccc_ros.analysis.nonlinear_diagram import section34_network_dict
    net = parse_network(section34_network_dict(None, n_vehicles=n_vehicles, length=5.0, initial_gap=25.0,
                                               initial_speed=22.5))
    head = lambda t: 22.5 + 6.0 * np.cos(0.18 * t)  # noqa: E731
    s0, v0 = ChainSimulator.initial_state(net, head(0.0))
    sim = ChainSimulator(net, head, dt=dt, s0=s0, v0=v0, stop_on_collision=False)
    return sim.run(duration, record_every=int(round(0.1 / dt)))["v"]


def test_delayed_history_convention_converges_to_the_fine_step_solution():
    """The ring-buffer convention (stored steps, linear interpolation, the predictor at the corrector stage,
    constant-speed history) is second order: at dt = 0.01 every speed of a stop-and-go chain is within 2e-3 m/s
    of dt = 0.0025 (whose own error is 16x smaller). Reading the step-k delayed state at both Heun stages
    (first order in the delayed terms) misses by about 1 m/s here."""
    coarse, fine = _stop_and_go_chain(0.01), _stop_and_go_chain(0.0025)
    assert np.ptp(coarse[:, -1]) > 25.0          # the tail goes from near 0 to near v_max: a hard case
    assert np.max(np.abs(coarse - fine)) < 2e-3


def _mixed_delay_chain(n_vehicles):
    """A stop-and-go chain whose drivers react with different delays, all on the grid of dt = 0.01 and longer
    than dt (the case the simulator evaluates the law once per step), a few with a second link two ahead."""
    vehicles = [{"length": 5.0, "profile": {"kind": "sinusoid", "mean": 20.0, "amplitude": 6.0, "omega": 0.5}}]
    for i in range(1, n_vehicles):
        links = [{"from": i - 1, "alpha": 0.3, "beta": 0.5, "delay": 0.3 + 0.1 * (i % 3)}]
        if i % 4 == 0:
            links.append({"from": i - 2, "alpha": 0.1, "beta": 0.2, "delay": 0.6})
        vehicles.append({"length": 5.0, "links": links})
    return parse_network({"range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0}, "vehicles": vehicles})


def _run(net, duration=40.0, two_stage=False, per_link_max=None, monkeypatch=None):
    import ccc_ros.models.chain as chain
    if per_link_max is not None:
        monkeypatch.setattr(chain, "PER_LINK_MAX", per_link_max)
    sim = ChainSimulator(net, lambda t: 20.0 + 6.0 * np.cos(0.5 * t), dt=0.01, stop_on_collision=False)
    if two_stage:
        # the general scheme: the law at both Heun stages, the predictor state stored at slot k + 1
        sim._corrector_is_next_predictor = False
    return sim.run(duration, record_every=10)["v"]


def test_law_once_per_step_equals_the_law_at_both_stages():
    """With every delay >= dt the corrector of step k reads only accepted steps, the same ones as the
    predictor of step k + 1: evaluating the law once per step gives the two-stage scheme's speeds exactly."""
    net = _mixed_delay_chain(12)
    once, both = _run(net), _run(net, two_stage=True)
    assert np.ptp(once[:, -1]) > 10.0            # the chain is far from equilibrium
    assert np.array_equal(once, both)


def test_link_at_a_time_and_vectorised_laws_agree(monkeypatch):
    """The three ways the law runs (floats link by link; vectorised with a gather for mixed delays and
    repeated followers; vectorised on buffer slices for one delay and consecutive vehicles) give the same
    speeds to round-off."""
    net = _mixed_delay_chain(7)                  # 7 links of mixed delay, one follower with two
    floats = _run(net, per_link_max=100, monkeypatch=monkeypatch)
    vector = _run(net, per_link_max=0, monkeypatch=monkeypatch)
    assert np.max(np.abs(floats - vector)) < 1e-9
    from ccc_ros.analysis.nonlinear_diagram import section34_network_dict
    ovm = parse_network(section34_network_dict(None, n_vehicles=8, length=5.0, initial_gap=25.0,
                                               initial_speed=22.5))
    floats = _run(ovm, per_link_max=100, monkeypatch=monkeypatch)
    slices = _run(ovm, per_link_max=0, monkeypatch=monkeypatch)
    assert np.ptp(slices[:, -1]) > 1.0
    assert np.max(np.abs(floats - slices)) < 1e-9


def test_short_chain_on_floats_equals_the_array_step(monkeypatch):
    """A chain of a few vehicles steps on Python floats: the same Heun arithmetic as the array step, so the
    speeds are bit-identical, with an external vehicle (called at both stages with the predictor state) and
    without one (the law once per step)."""
    import ccc_ros.models.chain as chain
    net = _mixed_delay_chain(5)

    def external(t, s, v):
        # a follower driven from outside on its own predicted speed (as the truck plant is)
        return 0.4 * (float(s[3]) - float(s[4]) - 5.0 - 20.0) + 0.6 * (float(v[3]) - float(v[4]))

    def run(floats, ext):
        monkeypatch.setattr(chain, "FLOAT_CHAIN_MAX", 8 if floats else 0)
        sim = ChainSimulator(net, lambda t: 20.0 + 6.0 * np.cos(0.5 * t), dt=0.01, stop_on_collision=False,
                             external={4: external} if ext else None)
        assert sim._floats is floats
        return sim.run(40.0, record_every=10)
    for ext in (False, True):
        f, a = run(True, ext), run(False, ext)
        assert np.ptp(a["v"][:, 3]) > 5.0
        assert np.array_equal(f["v"], a["v"]) and np.array_equal(f["s"], a["s"])
