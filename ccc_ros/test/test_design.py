"""Online gain design (planning.design) and the gain schedule: numbers from the dissertation's chapters 2 and 4."""
import math

import numpy as np
import pytest

from ccc_ros.analysis.critical_delay import critical_delay
from ccc_ros.analysis.linear_network import LinearNetwork
from ccc_ros.analysis.string_stability import string_stability
from ccc_ros.network import NetworkError, parse_network
from ccc_ros.analysis.string_stability import gain
from ccc_ros.planning.design import (DesignError, DesignLink, DesignProblem, FittedModel, HumanPrior,
                                     TruckResponse, certification_chains, certify, delay_margin, design_gains,
                                     fitted_peak, model_error_limit, network_for, omega_grid, prior_envelope,
                                     truck_rightmost_root, validate_model, vprime_at_speed)
from ccc_ros.planning.gain_schedule import GainSchedule, certificate_summary
from ccc_ros.planning.planner import PlannerLink
from ccc_ros.planning.supervision import LinkDelayMonitor

VP = math.pi / 2        # V'(h*) at h* = 20 m for v_max 30, h_st 5, h_go 35 (the chapter-2 equilibrium)


def test_chapter2_motif_designed_gains_are_plant_and_string_stable():
    # the chapter-2 humans (alpha1 0.6, beta1 0.7, tau 0.5 s; they amplify, peak near 1.45 rad/s), a prior box
    # around them, the truck's radar at 0.2 s and BSMs from 2 and 3 ahead at sigma = 0.2 s
    prior = HumanPrior(alpha=(0.5, 0.6), beta=(0.6, 0.7), tau=(0.45, 0.5))
    problem = DesignProblem((DesignLink(1, 0.2, True), DesignLink(2, 0.2), DesignLink(3, 0.2)), VP, exec_lag=0.0,
                            prior=prior)
    d = design_gains(problem)
    assert d.certified and d.plant_stable and d.string_stable, d.reasons
    assert d.delay_margin_s >= problem.delay_margin
    # the independent exhaustive verdict (Theorems 3-4) at the paper's parameters
    g = d.gains.gains
    lin = LinearNetwork.from_links([(1, 0, 0.6, 0.7, 0.5), (2, 1, 0.6, 0.7, 0.5), (3, 2, *g[1], 0.2),
                                    (3, 1, *g[2], 0.2), (3, 0, *g[3], 0.2)], VP, 4)
    verdict = string_stability(lin)
    assert verdict.plant_stable and verdict.string_stable
    # the same truck with the humans' own gains on radar only (a fourth human-like follower) amplifies
    human = certify(problem, np.array([0.6, 0.7, 0.0, 0.0, 0.0, 0.0]))
    assert not human.string_stable and human.peak_gain > 1.0


def test_radar_only_beyond_the_critical_delay_is_rejected():
    # M1 (2.64): no string-stable (alpha, beta) exists once xi > xi_cr = 1 / (2 V'); 0.45 s > 0.318 s
    assert critical_delay(VP) < 0.45
    problem = DesignProblem((DesignLink(1, 0.45, True),), VP, exec_lag=0.0)
    d = design_gains(problem)
    assert not d.string_stable and not d.certified
    assert d.peak_gain > 1.0


def test_plant_unstable_gains_are_rejected():
    # d(s) = s^2 + (kappa s + phi) e^{-s xi} with kappa = 1.0, phi = 1.0 V', xi = 1.2 s has roots in Re s > 0
    problem = DesignProblem((DesignLink(1, 1.2, True), DesignLink(2, 0.2)), VP, exec_lag=0.0)
    c = certify(problem, np.array([1.0, 0.0, 0.0, 0.0]))
    assert not c.plant_stable and not c.certified and c.delay_margin_s == 0.0


def test_design_errors_name_the_field():
    with pytest.raises(DesignError, match="radar"):
        DesignProblem((DesignLink(2, 0.2),), VP)
    with pytest.raises(DesignError, match="vprime"):
        DesignProblem((DesignLink(1, 0.2, True),), 0.0)
    with pytest.raises(DesignError, match="delay"):
        DesignLink(1, -0.1, True)


def test_vprime_at_speed_matches_the_range_policy():
    # V(20 m) = 15 m/s for (30, 5, 35) and V'(20) = pi/2 (the chapter-2 equilibrium)
    assert vprime_at_speed(15.0, 30.0, 5.0, 35.0) == pytest.approx(VP, rel=1e-9)


def _links(sources):
    return [PlannerLink(-1, 0.4, 0.2, 0.3, 1, 0.0)] + [PlannerLink(s, 0.0, 0.4, 0.2, n, 10.0)
                                                       for s, n in zip(sources, (2, 3))]


def _arx_of_human(alpha, beta, tau, vprime, order=8, dt=0.1, seconds=300.0, seed=3):
    """An ARX model (5.27) of one human vehicle (2.8) from its simulated response to a random speed input
    (equation-error least squares on noise-free data: the model a perfect identifier would find)."""
    rng = np.random.default_rng(seed)
    h = 0.01
    k = int(seconds / h)
    lag = int(round(tau / h))
    # the sender's speed perturbation: sines with periods of 4-150 s, random phases
    tt = np.arange(k) * h
    u = sum(0.5 * np.sin(2 * np.pi * tt / p + rng.uniform(0, 2 * np.pi)) for p in (4, 7, 12, 20, 35, 60, 150))
    su = np.cumsum(u) * h
    s = np.zeros(k)
    v = np.zeros(k)
    for t in range(lag, k - 1):
        acc = alpha * (vprime * (su[t - lag] - s[t - lag]) - v[t - lag]) + beta * (u[t - lag] - v[t - lag])
        v[t + 1] = v[t] + h * acc
        s[t + 1] = s[t] + h * v[t]
    step = int(round(dt / h))
    U, Y = u[::step][200:], v[::step][200:]
    rows = [np.r_[-Y[j - order:j][::-1], U[j - order:j][::-1]] for j in range(order, len(Y))]
    theta = np.linalg.lstsq(np.array(rows), Y[order:], rcond=None)[0]
    return tuple(theta[:order]), tuple(theta[order:])


def test_truck_response_is_the_chapter2_httf():
    # the linear-in-gains truck row over a heterogeneous chain equals the recursion (2.21) of the whole network
    problem = DesignProblem((DesignLink(1, 0.2, True), DesignLink(2, 0.15), DesignLink(3, 0.25)), VP)
    chains, _ = certification_chains(problem)
    chain = [c for c in chains if c[0] != c[1]][5]
    x = np.array([0.3, 0.4, 0.0, 0.5, 0.0, 0.2])
    omega = omega_grid(problem, 50)
    fast = np.sqrt(TruckResponse.build(problem, [chain], omega).gain2(x)[0, 0])
    exact = gain(network_for(problem, chain, x), omega)[0]
    assert np.max(np.abs(fast - exact)) < 1e-10


def test_delay_margin_is_the_m1_crossing_delay():
    # radar only, d(s) = s^2 + (kappa s + phi) e^{-s xi}: the root crosses at w^4 = kappa^2 w^2 + phi^2, at the
    # delay atan2(kappa w, phi) / w; the margin is that minus xi
    a, b, xi = 0.4, 0.5, 0.3
    problem = DesignProblem((DesignLink(1, xi, True),), VP, exec_lag=0.0)
    kappa, phi = a + b, a * VP
    w = math.sqrt((kappa ** 2 + math.sqrt(kappa ** 4 + 4 * phi ** 2)) / 2)
    expected = math.atan2(kappa * w, phi) / w - xi
    assert delay_margin(problem, np.array([a, b])) == pytest.approx(expected, abs=1e-6)
    # and the rightmost root sits on the imaginary axis there (the spectral method, independently)
    root = truck_rightmost_root(problem, np.array([a, b]), expected)
    assert abs(root.real) < 1e-6 and abs(abs(root.imag) - w) < 1e-5


def test_certificate_covers_heterogeneous_chains():
    # the certified peak bounds |G| of a chain whose two vehicles differ (the chapter-2 function on it)
    problem = DesignProblem((DesignLink(1, 0.2, True), DesignLink(2, 0.2), DesignLink(3, 0.2)), VP)
    x = np.array([0.4, 0.3, 0.0, 0.4, 0.0, 0.3])
    c = certify(problem, x)
    chain = [(0.3, 0.9, 0.6), (0.6, 0.5, 0.4)]
    assert c.samples >= 27 + 72 - c.samples_dropped
    assert c.peak_gain >= gain(network_for(problem, chain, x), omega_grid(problem, 400))[0].max() - 1e-12


def test_validated_model_inside_the_prior_and_rejected_outside():
    vp = vprime_at_speed(20.0, 30.0, 5.0, 35.0)
    prior = HumanPrior()
    # the prior's physics bound: delay half-width 0.1 s x 2 m/s^2 + 0.1 m/s noise
    assert model_error_limit(prior) == pytest.approx(0.3)
    a, b = _arx_of_human(0.45, 0.7, 0.5, vp)
    inside = validate_model(FittedModel(7, 2, a, b, 0.1, 0.12), prior, vp)
    assert inside.validated, inside.reasons
    # the same vehicle predicting badly is not validated
    assert not validate_model(FittedModel(7, 2, a, b, 0.1, 0.5), prior, vp).validated
    # a vehicle that amplifies far beyond the prior (a slow, late driver: tau 1.0 s) is outside its envelope
    a2, b2 = _arx_of_human(0.2, 0.3, 1.0, vp)
    omega = np.geomspace(0.05, 1.0, 60)
    lo, hi = prior_envelope(prior, vp, 1, omega)
    outside = validate_model(FittedModel(8, 2, a2, b2, 0.1, 0.12), prior, vp)
    assert not outside.validated and outside.worst_ratio > 1.0
    # with the vehicle in between replaced by its fitted model, the truck's peak is close to the prior's
    problem = DesignProblem((DesignLink(1, 0.2, True), DesignLink(2, 0.2)), vp)
    d = design_gains(problem)
    fp, _ = fitted_peak(problem, d.gains.vector(problem), FittedModel(7, 2, a, b, 0.1, 0.12))
    assert d.certified and fp <= d.peak_gain + 0.02


def test_schedule_blends_without_a_step_and_holds_a_flipping_set():
    sch = GainSchedule({0: (0.4, 0.2), 1: (0.0, 0.4), 2: (0.0, 0.4)}, (0.4, 0.5), (30.0, 5.0, 35.0))
    dt = 0.02
    empty = _links([-2, -2])
    full = _links([7, 8])
    t = 0.0
    prev = sch.update(t, empty, {}, 20.0)
    assert prev[0] == (0.4, 0.5)                         # no V2V: predecessor-only gains
    biggest = 0.0
    for k in range(1, 400):
        t = k * dt
        links = full if k < 20 or k > 60 else empty      # a link set that flips back after 0.8 s, then fills
        g = sch.update(t, links, {}, 20.0)
        biggest = max(biggest, max(abs(g[i][j] - prev[i][j]) for i in g for j in (0, 1)))
        prev = g
    assert sch.switches == 1                             # the 0.4 s flicker was never adopted
    # linear blend over 1 s: per step at most the largest gain difference (<= 1/s) times dt / blend_s
    assert biggest <= 1.0 * dt / 1.0 + 1e-12
    cert = sch.certificate(t)
    assert cert.state == "unverified"                    # designed and certified over the prior, no model yet
    vp = vprime_at_speed(20.0, 30.0, 5.0, 35.0)
    sch.observe_model_error(7, 0.1)                      # an error without a model validates nothing
    sch.observe_model_error(8, 0.1)
    assert sch.certificate(t).state == "unverified"
    a1, b1 = _arx_of_human(0.45, 0.7, 0.5, vp)
    sch.observe_model_error(7, 0.1, a1, b1)
    sch.observe_model_error(8, 0.1, *_arx_of_human(0.2, 0.3, 1.0, vp))
    # sender 8 behaves like no chain of the prior (a late, slow driver): the certificate stays unverified
    cert8 = sch.certificate(t)
    assert cert8.state == "unverified" and "not validated" in cert8.model
    assert any("outside the prior" in r for r in cert8.reasons)
    s = certificate_summary([cert, cert], 1.0)
    assert s["time_unverified_s"] == 2.0


def test_schedule_certifies_with_a_validated_model():
    sch = GainSchedule({0: (0.4, 0.2), 1: (0.0, 0.4)}, (0.4, 0.5), (30.0, 5.0, 35.0))
    links = [PlannerLink(-1, 0.4, 0.2, 0.3, 1, 0.0), PlannerLink(7, 0.0, 0.4, 0.2, 2, 10.0)]
    vp = vprime_at_speed(20.0, 30.0, 5.0, 35.0)
    for k in range(100):
        sch.update(k * 0.02, links, {}, 20.0)
    assert sch.certificate(2.0).state == "unverified"
    sch.observe_model_error(7, 0.12, *_arx_of_human(0.45, 0.7, 0.5, vp))
    cert = sch.certificate(2.0)
    assert cert.state == "certified" and cert.string_stable and cert.peak_gain < 1.0, cert.reasons
    assert "validated" in cert.model and "fitted chain" in cert.model


def test_scenario_planning_gains_is_checked():
    base = {"range_policy": {"v_max": 30.0, "h_st": 5.0, "h_go": 35.0},
            "vehicles": [{"profile": {"kind": "constant", "speed": 15.0}, "broadcasts": True},
                         {"kind": "truck", "links": [{"from": 0, "alpha": 0.4, "beta": 0.5, "delay": 0.3}]}]}
    parse_network({**base, "planning": {"gains": "designed"}})
    with pytest.raises(NetworkError, match="planning.gains"):
        parse_network({**base, "planning": {"gains": "optimal"}})


def test_design_stays_at_a_reference_that_meets_the_target_margin():
    problem = DesignProblem((DesignLink(1, 0.2, True), DesignLink(2, 0.2)), VP)
    free = design_gains(problem)                      # the margin alone
    assert free.certified and free.string_field < problem.target_field
    near = design_gains(DesignProblem(problem.links, VP, reference=tuple(free.gains.vector(problem))))
    assert near.certified
    assert np.max(np.abs(near.gains.vector(problem) - free.gains.vector(problem))) < 0.05
    # a reference that amplifies (the configured gains of the virtual-truck study) is left for a certified design
    cfg = DesignProblem(problem.links, VP, reference=(0.4, 0.2, 0.0, 0.4))
    assert not certify(cfg, np.array(cfg.reference)).string_stable
    moved = design_gains(cfg)
    assert moved.certified and moved.string_field < 0
    with pytest.raises(DesignError, match="reference"):
        design_gains(DesignProblem(problem.links, VP, reference=(0.4, 0.2)))


def test_schedule_does_not_redesign_for_a_speed_at_a_rounding_edge():
    sch = GainSchedule({0: (0.4, 0.2), 1: (0.0, 0.4)}, (0.4, 0.5), (30.0, 5.0, 35.0))
    links = [PlannerLink(-1, 0.4, 0.2, 0.3, 1, 0.0), PlannerLink(7, 0.0, 0.4, 0.2, 2, 10.0)]
    # the speed where V'(h*) = 1.35 (the edge between 1.3 and 1.4), then +-0.2 m/s around it every 1.5 s
    speeds = np.linspace(2.0, 28.0, 2601)
    edge = speeds[np.argmin([abs(vprime_at_speed(v, 30.0, 5.0, 35.0) - 1.35) for v in speeds])]
    for k in range(600):
        t = k * 0.02
        sch.update(t, links, {}, edge + (0.2 if (k // 75) % 2 else -0.2))
    assert sch.designs == 1 and sch.switches == 0
    # a real change of speed (V' by more than one step) is redesigned
    for k in range(600, 700):
        sch.update(k * 0.02, links, {}, 15.0)
    assert sch.designs == 2


def test_the_measured_delay_is_the_windows_largest_age_of_the_saw_tooth():
    mon = LinkDelayMonitor(window_s=1.0)
    # 10 Hz BSMs that arrive 0.05 s after generation, planner steps at 50 Hz: the age saw-tooths 0.05..0.15 s
    for k in range(200):
        t = k * 0.02
        newest = math.floor(round((t - 0.05) / 0.1, 9)) * 0.1
        mon.observe(t, 7, t - newest)
    assert mon.delay(7) == pytest.approx(0.15 - 0.01, abs=0.011)
    # the latency grows to 0.4 s: the delay follows at once; once it is back, the window forgets it in 1 s
    for k in range(200, 260):
        t = k * 0.02
        mon.observe(t, 7, t - (math.floor(round((t - 0.4) / 0.1, 9)) * 0.1))
    assert mon.delay(7) == pytest.approx(0.5 - 0.01, abs=0.011)
    for k in range(260, 320):
        t = k * 0.02
        mon.observe(t, 7, t - (math.floor(round((t - 0.05) / 0.1, 9)) * 0.1))
    assert mon.delay(7) == pytest.approx(0.15 - 0.01, abs=0.011)
    mon.observe(10.0, 7, math.inf)              # no data is not an age
    assert mon.delay(7) < 0.2 and mon.delay(3) == 0.0
    with pytest.raises(ValueError, match="window_s"):
        LinkDelayMonitor(window_s=0.0)


def test_a_measured_delay_beyond_the_configured_one_is_designed_for():
    sch = GainSchedule({0: (0.4, 0.2), 1: (0.0, 0.4)}, (0.4, 0.5), (30.0, 5.0, 35.0), settle_s=0.5)
    links = [PlannerLink(-1, 0.4, 0.2, 0.3, 1, 0.0), PlannerLink(7, 0.0, 0.4, 0.2, 2, 10.0)]
    mon = LinkDelayMonitor()
    for k in range(100):                       # BSMs younger than the link's 0.2 s: the configured delay
        t = k * 0.02
        mon.observe(t, -1, 0.05)
        mon.observe(t, 7, 0.1)
        sch.update(t, links, {}, 15.0, mon)
    assert [lk.delay for lk in sch._design.problem.ordered] == [0.3, 0.2]
    for k in range(100, 200):                  # the radio's latency grows: the law runs on 0.42 s old data
        t = k * 0.02
        mon.observe(t, -1, 0.05)
        mon.observe(t, 7, 0.42)
        sch.update(t, links, {}, 15.0, mon)
    # a new link set (delay drifted by more than 0.05 s), redesigned once it held for settle_s
    assert sch.designs == 2
    assert [lk.delay for lk in sch._design.problem.ordered] == [0.3, 0.4]
    assert sch._design.delay_margin_s > 0 and sch.certificate(4.0).delay_margin_s == sch._design.delay_margin_s


class HeldDesigner:
    """An executor whose designs finish when the test says so (no thread, no timing)."""

    def __init__(self) -> None:
        self.jobs = []

    def submit(self, fn, *args, **kwargs):
        from concurrent.futures import Future
        future = Future()
        self.jobs.append((future, fn, args, kwargs))
        return future

    def finish(self) -> None:
        for future, fn, args, kwargs in self.jobs:
            if not future.done():
                future.set_result(fn(*args, **kwargs))


def test_a_design_in_the_background_keeps_the_gains_in_use_then_blends_to_the_same_design():
    """Real time: the steps go on with the configured gains while the first design runs, then blend over 1 s
    to the design the in-step schedule adopted at once."""
    configured = {0: (0.4, 0.2), 1: (0.0, 0.4)}
    links = [PlannerLink(-1, 0.4, 0.2, 0.3, 1, 0.0), PlannerLink(7, 0.0, 0.4, 0.2, 2, 10.0)]
    inline = GainSchedule(configured, (0.4, 0.5), (30.0, 5.0, 35.0))
    designer = HeldDesigner()
    background = GainSchedule(configured, (0.4, 0.5), (30.0, 5.0, 35.0), designer=designer)
    dt = 0.02
    want = inline.update(0.0, links, {}, 20.0)
    assert inline.certificate(0.0).state == "unverified"
    for k in range(25):                                  # 0.5 s while the design runs
        assert background.update(k * dt, links, {}, 20.0) == configured
    cert = background.certificate(24 * dt)
    assert cert.state == "uncertified" and cert.reasons == ["the first design is running: configured gains"]
    assert len(designer.jobs) == 1 and background.designs == 0
    designer.finish()
    prev, biggest = configured, 0.0
    for k in range(25, 100):
        g = background.update(k * dt, links, {}, 20.0)
        biggest = max(biggest, max(abs(g[i][j] - prev[i][j]) for i in g for j in (0, 1)))
        prev = g
    # adopted at the step after the design was done, blended over 1 s: no step (gains within [0, 1])
    assert background.events[0]["time"] == pytest.approx(25 * dt) and background.events[0]["designed"]
    assert 0 < biggest <= 1.0 * dt / 1.0 + 1e-12
    assert {k: pytest.approx(g) for k, g in prev.items()} == want
    assert background.designs == inline.designs == 1
    assert background.certificate(99 * dt).state == "unverified"


def test_the_certificate_during_a_blend_is_that_of_the_gains_in_use():
    """Fig. 5.6's cut-in link set (radar, 0.1 s; the head over n = 3, 0.3 s; V' 1.3): perception fills the slot,
    and the gains blend over 1 s from the predecessor-only ones (radar alpha 0.5, beta 0.6, which amplify over
    the prior) to the design. On the way the gains are neither set: the certificate is the blended gains'."""
    configured = {0: (0.5, 0.6), 1: (0.1, 0.2)}
    rp = (30.0, 5.0, 40.0)
    sch = GainSchedule(configured, configured[0], rp)
    speeds = np.linspace(2.0, 28.0, 2601)
    speed = speeds[np.argmin([abs(vprime_at_speed(v, *rp) - 1.3) for v in speeds])]
    empty = [PlannerLink(-1, 0.5, 0.6, 0.1, 1, 0.0), PlannerLink(-2, 0.1, 0.2, 0.3, 3, 13.7)]
    full = [PlannerLink(-1, 0.5, 0.6, 0.1, 1, 0.0), PlannerLink(1, 0.1, 0.2, 0.3, 3, 13.7)]
    dt = 0.02
    certs = {}
    for k in range(200):
        t = k * dt
        sch.update(t, empty if k < 10 else full, {}, speed)
        certs[k] = sch.certificate(t)
    design = sch._design
    assert design is not None and design.certified
    adopted = sch.events[-1]["time"]
    assert adopted == pytest.approx(1.2)                 # filled at 0.2 s, held 1 s
    x_design = design.gains.vector(design.problem)
    x_po = np.array([0.5, 0.6, 0.0, 0.0])               # the slot's term enters only with the design
    assert not certify(design.problem, x_po).string_stable
    # half way through the blend the gains amplify over the prior: uncertified, with their own peak
    mid = certs[round((adopted + 0.5) / dt)]
    half = certify(design.problem, 0.5 * (x_po + x_design))
    assert not half.certified and half.peak_gain > 1.0
    assert mid.state == "uncertified" and not mid.string_stable
    assert mid.peak_gain == pytest.approx(half.peak_gain) and mid.margin == pytest.approx(-half.string_field)
    assert mid.gains == {"1": pytest.approx([0.5 * (0.5 + x_design[0]), 0.5 * (0.6 + x_design[1])]),
                         "3": pytest.approx([0.5 * x_design[2], 0.5 * (0.0 + x_design[3])])}
    # once the blend is done the design's own certificate (unverified: no identified model)
    end = certs[round((adopted + 1.0) / dt) + 1]
    assert end.state == "unverified" and end.peak_gain == pytest.approx(design.peak_gain)
    assert end.margin == pytest.approx(-design.string_field) and end.margin > 0
    # the state turns unverified within the blend, at the first step whose gains certify
    first = min(k for k, c in certs.items() if c.state == "unverified")
    assert adopted < first * dt <= adopted + 1.0 + 1e-9
    assert certs[first].plant_stable and certs[first].string_stable and certs[first].peak_gain <= 1.0 + 1e-9
