"""Perception pipeline (Fig. 5.2) on a small ChainSimulator run with a known link length."""
import numpy as np
import pytest

from ccc_ros.models.chain import ChainSimulator
from ccc_ros.models.profiles import make_profile
from ccc_ros.network import parse_network
from ccc_ros.perception.causality import CausalityConfig
from ccc_ros.perception.identifier import IdentifierConfig
from ccc_ros.perception.pipeline import PerceptionPipeline, PipelineConfig


def chain_run(duration=100.0, dt=0.05):
    """Head on a sinusoid + 3 human drivers + observer (vehicle 4) in uniform flow: n_{3,0} = 3."""
    human = {"kind": "human", "length": 4.5, "links": None}
    vehicles = [{"kind": "head", "length": 4.5,
                 "profile": {"kind": "sinusoid", "mean": 15.0, "amplitude": 2.0, "omega": 0.35, "start": 5.0}}]
    for i in range(1, 5):
        vehicles.append({**human, "links": [{"from": i - 1, "alpha": 0.4, "beta": 0.5, "delay": 0.2}]})
    net = parse_network({"vehicles": vehicles, "dt": dt,
                         "range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 40.0}})
    sim = ChainSimulator(net, make_profile(net.vehicles[0].profile), dt=dt)
    return sim.run(duration, record_every=int(round(0.1 / dt)))


RUN = chain_run()
CFG = PipelineConfig(causality=CausalityConfig(window=200, n_lags=60, gamma=1.0),
                     identifier=IdentifierConfig(pool=1500, clusters=25, iterations=30), method="paper")


def feed(cfg, senders_fn):
    pipe = PerceptionPipeline(cfg)
    t, s, v = RUN["t"], RUN["s"], RUN["v"]
    log = []
    for k in range(len(t)):
        gap = s[k, 3] - 4.5 - s[k, 4]
        log.append(pipe.update(t[k], v[k, 4], v[k, 3], gap, senders_fn(k, s, v)))
    return log


def test_pipeline_finds_the_causal_sender_its_link_length_and_a_model():
    log = feed(CFG, lambda k, s, v: {"veh0": (s[k, 0] - s[k, 4], v[k, 0])})
    final = log[-1]["veh0"]
    assert final.causal and final.converged and final.link_length == 3
    assert final.first_causal_s is not None and final.first_causal_s <= final.converged_s
    assert len(final.model_a) == 6 and len(final.model_b) == 6           # N = 2 n̂
    assert 0.5 < final.lag_phase < 3.5
    assert final.prediction_rms_mps < 0.3
    # activation order (Fig. 5.2): no link length before causality, no model before convergence
    for reps in log:
        r = reps["veh0"]
        assert r.causal or r.link_length == 0
        assert r.converged or not r.model_a


def test_sender_in_another_lane_is_never_causal():
    rng = np.random.default_rng(4)
    other = 20 + np.cumsum(rng.normal(0, 0.03, len(RUN["t"])))
    log = feed(CFG, lambda k, s, v: {"veh0": (s[k, 0] - s[k, 4], v[k, 0]),
                                     "other": (150.0 + 5 * k * 0.1, other[k])})
    assert not any(reps["other"].causal for reps in log)
    assert log[-1]["veh0"].link_length == 3


def test_silent_sender_is_forgotten_after_timeout():
    cfg = CFG
    log = feed(cfg, lambda k, s, v: {"veh0": (s[k, 0] - s[k, 4], v[k, 0])} if k < 300 else {})
    assert "veh0" in log[300 + int(cfg.sender_timeout_s / 0.1) - 1]
    assert "veh0" not in log[-1]


def test_links_longer_than_identify_max_link_length_are_not_fitted():
    """n̂ = 3 here: with the limit at 2 the link converges without a model (a fit costs 1-4 s of CPU; the
    planner's slots need n̂ ≤ 4), with the limit at 3 it gets its model of order 2 n̂."""
    from dataclasses import replace
    for limit, order in ((2, 0), (3, 6)):
        final = feed(replace(CFG, identify_max_link_length=limit),
                     lambda k, s, v: {"veh0": (s[k, 0] - s[k, 4], v[k, 0])})[-1]["veh0"]
        assert final.converged and final.link_length == 3 and len(final.model_a) == order
    with pytest.raises(ValueError, match="identify_max_link_length"):
        replace(CFG, identify_max_link_length=0)


def test_lost_packets_are_held_for_the_model_fit():
    """Every fifth BSM lost: the fit holds the previous value and finds the model; a window that starts with
    a lost sample (no previous value in it) takes the first finite one backwards instead of failing."""
    pipe = PerceptionPipeline(CFG)
    t, s, v = RUN["t"], RUN["s"], RUN["v"]
    for k in range(len(t)):
        heard = {} if k % 5 == 0 else {"veh0": (s[k, 0] - s[k, 4], v[k, 0])}
        reps = pipe.update(t[k], v[k, 4], v[k, 3], s[k, 3] - 4.5 - s[k, 4], heard)
    final = reps["veh0"]
    assert final.causal and final.converged and final.link_length == 3
    assert len(final.model_a) == 6 and final.prediction_rms_mps < 0.3
    track = pipe.tracks["veh0"]
    for m in range(3):                                  # the window's first samples lost
        track.buf_vj[m] = track.buf_vi[m] = np.nan
    track.model = None
    track._fit(pipe.identifier, t[-1])
    assert track.model is not None and len(track.model.a) == 6
    for m in range(len(track.buf_vj)):                  # nothing heard in the whole window: no model, no error
        track.buf_vj[m] = np.nan
    track._fit(pipe.identifier, t[-1])
    assert track.model is None


class _LateExecutor:
    """An Executor whose futures run at once but say done only after ``polls`` looks (a fit that takes time)."""

    def __init__(self, polls):
        self.polls = polls
        self.submitted = 0

    def submit(self, fn, *args):
        from concurrent.futures import Future
        result, future, looks = fn(*args), Future(), [0]
        self.submitted += 1

        def done():
            looks[0] += 1
            if looks[0] > self.polls and not Future.done(future):
                future.set_result(result)
            return Future.done(future)
        future.done = done
        return future


def _decisions(log):
    return [{sid: (r.causal, r.link_length, r.converged, r.concentration) for sid, r in reps.items()} for reps in log]


def test_a_fit_in_an_executor_leaves_every_decision_unchanged_and_attaches_its_model_when_done():
    """perception_node fits in a worker process beside its ticks: the model comes some ticks after
    convergence, and causality, link length and convergence are those of the fit made inside the tick."""
    from concurrent.futures import ProcessPoolExecutor
    import multiprocessing

    t, s, v = RUN["t"], RUN["s"], RUN["v"]

    def tick(pipe, k):
        return pipe.update(t[k], v[k, 4], v[k, 3], s[k, 3] - 4.5 - s[k, 4], {"veh0": (s[k, 0] - s[k, 4], v[k, 0])})

    def run(executor):
        pipe = PerceptionPipeline(CFG, fit_executor=executor)
        return [tick(pipe, k) for k in range(len(t))]

    inline = run(None)
    late = _LateExecutor(polls=20)
    deferred = run(late)
    assert _decisions(deferred) == _decisions(inline) and late.submitted >= 1
    conv = next(k for k, reps in enumerate(inline) if reps["veh0"].converged)
    # looked at from the next tick on, done at the 21st look: the model is there 21 ticks after convergence
    assert inline[conv]["veh0"].model_a and not deferred[conv + 20]["veh0"].model_a
    assert deferred[conv + 21]["veh0"].model_a == inline[conv]["veh0"].model_a          # the same fit
    assert deferred[-1]["veh0"].prediction_rms_mps < 0.3
    with ProcessPoolExecutor(max_workers=1, mp_context=multiprocessing.get_context("spawn")) as pool:
        pipe = PerceptionPipeline(CFG, fit_executor=pool)    # the worker's own identifier (fit_in_process)
        worker = [tick(pipe, k) for k in range(conv + 1)]
        pipe.tracks["veh0"]._pending_fit.result()           # the fit submitted at convergence is done
        worker += [tick(pipe, k) for k in range(conv + 1, len(t))]
    assert _decisions(worker) == _decisions(inline)
    assert worker[conv + 1]["veh0"].model_a == inline[conv]["veh0"].model_a


class _TickExecutor:
    """An Executor whose futures say done ``ticks`` ticks of ``clock`` after their submission (a worker's pace)."""

    def __init__(self, ticks):
        self.ticks, self.clock = ticks, [0]

    def submit(self, fn, *args):
        from concurrent.futures import Future
        result, future, due = fn(*args), Future(), self.clock[0] + self.ticks
        future.done = lambda: self.clock[0] >= due
        future.result = lambda timeout=None: result
        return future


def test_a_fit_attached_a_fixed_time_after_it_was_asked_for_does_not_depend_on_the_workers_pace():
    """Lockstep (``fit_attach_after_s``): the model is attached at the first tick 2 s after the tick that asked
    for the fit, whether the worker finished it 3 or 15 ticks later, so two runs give the same reports; a fit
    still running at that tick is attached when done and counted late."""
    t, s, v = RUN["t"], RUN["s"], RUN["v"]

    def run(ticks, after=2.0):
        executor = _TickExecutor(ticks)
        pipe = PerceptionPipeline(CFG, fit_executor=executor, fit_attach_after_s=after)
        reps = []
        for k in range(len(t)):
            executor.clock[0] = k
            reps.append(pipe.update(t[k], v[k, 4], v[k, 3], s[k, 3] - 4.5 - s[k, 4],
                                    {"veh0": (s[k, 0] - s[k, 4], v[k, 0])}))
        return reps, pipe.fit_counts

    fast, fast_counts = run(ticks=3)
    slow, slow_counts = run(ticks=15)
    conv = next(k for k, reps in enumerate(fast) if reps["veh0"].converged)
    assert [[repr(r) for r in reps.values()] for reps in fast] == [[repr(r) for r in reps.values()] for reps in slow]
    assert not fast[conv + 19]["veh0"].model_a and fast[conv + 20]["veh0"].model_a     # 20 ticks = 2 s
    assert fast_counts["late"] == slow_counts["late"] == 0 and fast_counts["attached"] >= 1
    asap, _ = run(ticks=3, after=None)                      # realtime: attached at the first tick it is done
    assert not asap[conv + 2]["veh0"].model_a and asap[conv + 3]["veh0"].model_a
    late, late_counts = run(ticks=30)                       # not done at its tick: attached when it is
    assert not late[conv + 29]["veh0"].model_a and late[conv + 30]["veh0"].model_a
    assert late_counts["late"] >= 1
    assert _decisions(late) == _decisions(fast)
    with pytest.raises(ValueError, match="fit_attach_after_s: -1.0 must be >= 0 s"):
        PerceptionPipeline(CFG, fit_executor=_TickExecutor(1), fit_attach_after_s=-1.0)
