"""The significance detector and the link-length posterior on synthetic data with known answers
(the real-traffic report's tests: ccc_studies/test/test_real_traffic.py)."""
import math
from dataclasses import replace

import numpy as np
import pytest

from ccc_ros.perception.link_posterior import (LinkPosteriorConfig, LinkPosteriorError, LinkPosteriorEstimator,
                                               PlatoonSpacing)
from ccc_ros.perception.pipeline import PerceptionPipeline, PipelineConfig
from ccc_ros.perception.significance import SignificanceConfig, SignificanceDetector, SignificanceError
from ccc_ros.testing import lagged_follower, stepped_leader

DT = 0.1
T = np.arange(0, 200, DT)


leader = stepped_leader


def follower(v, lag_s, tau=1.0):
    return lagged_follower(v, lag_s, DT, tau)


def run_detector(vi, vj, dist, cfg=None):
    det = SignificanceDetector(cfg)
    first = None
    for k in range(len(vi)):
        st = det.update(vi[k], vj[k], dist)
        if st.indicator and first is None:
            first = T[k]
    return first, det.state


def test_chain_link_is_found_within_20_s_of_the_first_speed_change_at_its_lag():
    vj = leader(T)
    vi = follower(vj, 4.0)              # n = 3 cars at ~1.3 s each, D = 90 m: lag band 3.2-11.7 s
    first, st = run_detector(vi, vj, 90.0)
    assert first is not None and 50 <= first <= 50 + 20
    assert st.indicator and 3.8 <= st.lag_s <= 4.0 + 1.0     # + up to the follower's 1 s time constant


def test_steady_leader_is_uninformative_and_never_flagged():
    vj = 20 + 0.02 * np.sin(T)          # cruise control: no speed change
    first, st = run_detector(follower(vj, 4.0), vj, 90.0)
    assert first is None and not st.informative and st.tests == 0


def test_unrelated_vehicle_with_its_own_speed_changes_is_not_flagged():
    vj = leader(T, events=((60, -3.0), (120, 4.0), (170, -2.0)))
    vi = follower(leader(T), 4.0)       # the chain ahead saw other events
    first, _ = run_detector(vi, vj, 90.0)
    assert first is None


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_nearly_steady_broadcaster_does_not_explain_a_vehicle_ahead_that_swings_five_times_as_much(seed):
    """Normalised accelerations carry no amplitude: v_j wanders by 0.3 m/s (sd) and the vehicle ahead repeats its
    timing 4 s later at 5 × the amplitude (the one OpenACC control pair flagged before max_relative_mismatch: v_j's
    spread 0.26-0.43 m/s, the vehicle ahead's 6-8 × that, mismatch 0.8-1.3 m/s). Every test's speed mismatch is
    below the absolute 1.5 m/s, but 2.9-5.7 × v_j's spread: never flagged. The same timing at 1.5 × (string-unstable
    growth over a few cars; real true links: ratio 0.53 median, 2.2 at the 99th percentile) is flagged."""
    rng = np.random.default_rng(seed)
    w = np.convolve(rng.standard_normal(len(T) + 200), np.hanning(60), "same")[100:-100]
    vj = 20 + 0.3 * w / w.std()
    swinging = follower(20 + 5.0 * (vj - 20), 4.0)
    det = SignificanceDetector()
    rel, mm = [], []
    for k in range(len(T)):
        st = det.update(swinging[k], vj[k], 90.0)
        if det._since_test == 0 and st.informative:
            rel.append(st.relative_mismatch)
            mm.append(st.speed_mismatch)
    assert st.tests > 100 and st.passes == 0 and not st.indicator
    assert max(mm) < 1.5 and min(rel) > 2.5
    first, _ = run_detector(swinging, vj, 90.0, SignificanceConfig(max_relative_mismatch=math.inf))
    assert first is not None and first <= 40.0           # the absolute limit alone lets it through
    first, st = run_detector(follower(20 + 1.5 * (vj - 20), 4.0), vj, 90.0)
    assert first is not None and first <= 40.0 and 3.8 <= st.lag_s <= 5.0
    with pytest.raises(SignificanceError, match="max_relative_mismatch"):
        SignificanceConfig(max_relative_mismatch=0.0)
    with pytest.raises(SignificanceError, match="max_relative_mismatch"):
        SignificanceConfig(max_relative_mismatch=math.nan)


def test_a_lag_the_distance_cannot_explain_is_rejected():
    vj = leader(T)
    vi = follower(vj, 12.0)             # 12 s lag over 30 m: > 0.13 s/m, no traffic wave is that slow
    first, _ = run_detector(vi, vj, 30.0)
    assert first is None
    first, _ = run_detector(vi, vj, 240.0)   # the same lag over 240 m is plausible (w = 240/12 − 20 = 0)
    assert first is not None


def test_a_lag_longer_than_the_road_lets_a_wave_take_is_rejected():
    """At 20 m/s a lag of 8 s over 90 m (0.089 s/m, inside the per-metre band) means the disturbance drifted
    downstream at 8.75 m/s (w = D/T − v): beyond min_wave_speed_mps = −2, the band ends at 90/18 = 5 s. At 8 m/s
    the same lag is a wave going upstream at 3.25 m/s, which traffic does."""
    from ccc_ros.perception.significance import lag_band
    cfg = SignificanceConfig()
    assert lag_band(90.0, cfg, 20.0) == pytest.approx((0.035 * 90, 90 / 18))
    assert lag_band(90.0, cfg, 8.0) == pytest.approx((0.035 * 90, 0.13 * 90))     # the per-metre bound binds
    assert lag_band(90.0, cfg) == lag_band(90.0, cfg, math.nan) == pytest.approx((0.035 * 90, 0.13 * 90))
    vj = leader(T)
    first, _ = run_detector(follower(vj, 8.0), vj, 90.0)
    assert first is None
    slow = 8.0 + (vj - 20.0)
    first, st = run_detector(follower(slow, 8.0), slow, 90.0)
    assert first is not None and 7.8 <= st.lag_s <= 9.0
    first, _ = run_detector(follower(vj, 8.0), vj, 90.0, SignificanceConfig(min_wave_speed_mps=-math.inf))
    assert first is not None                  # without the wave bound the 8 s lag passes at 20 m/s
    with pytest.raises(SignificanceError, match="min_wave_speed_mps"):
        SignificanceConfig(min_wave_speed_mps=math.nan)


def test_the_vehicle_ahead_itself_is_never_a_far_link():
    """The vehicle right ahead broadcasts too: its BSM distance from itself is ~0 (GNSS and antenna offsets make it
    a few metres either side). Its speed correlates with the radar's at any short lag, but no lag is plausible for a
    sender less than min_distance_m from the vehicle ahead (nor behind it); only an unknown distance (NaN) keeps
    the full band."""
    from ccc_ros.perception.significance import lag_band
    cfg = SignificanceConfig()
    for d in (-2.0, 0.0, 1.5, cfg.min_distance_m - 0.01):
        lo, hi = lag_band(d, cfg, 20.0)
        assert hi < lo, d
    assert lag_band(math.nan, cfg, 20.0) == (cfg.lag_min_s, cfg.lag_max_s)
    vj = leader(T)
    vi = follower(vj, 0.0, tau=0.3)              # the radar target's own speed, as the radar sees it
    for d in (-1.0, 0.5, 2.5):
        first, st = run_detector(vi, vj, d)
        assert first is None and st.passes == 0 and st.tests > 0, d
    with pytest.raises(SignificanceError, match="min_distance_m"):
        SignificanceConfig(min_distance_m=-1.0)


def test_lost_packets_are_held_and_do_not_prevent_detection():
    vj = leader(T)
    vi = follower(vj, 4.0)
    rng = np.random.default_rng(3)
    lost = rng.random(len(T)) < 0.15                            # 15 % packet loss
    vj_rx = np.where(lost, np.nan, vj)
    first, st = run_detector(vi, vj_rx, 90.0)
    assert first is not None and first <= 70
    # more loss than min_valid tolerates: no test is made at all
    vj_bad = np.where(rng.random(len(T)) < 0.5, np.nan, vj)
    _, st = run_detector(vi, vj_bad, 90.0)
    assert st.tests == 0


def test_cut_out_clears_the_flag_after_drop_after_failing_tests():
    vj = leader(T)
    vi = follower(vj, 4.0)
    # from t = 100 s the vehicle ahead follows someone else (other speed changes)
    other = follower(leader(T, events=((120, -3.0), (150, 3.5), (175, -3.0))), 2.0)
    vi2 = np.where(T < 100, vi, other + (vi[T < 100][-1] - other[T >= 100][0]))
    det = SignificanceDetector()
    flags = [det.update(a, b, 90.0).indicator for a, b in zip(vi2, vj)]
    assert any(flags[:1000]) and not flags[-1]


def test_a_flagged_link_is_kept_through_weaker_windows_of_the_same_lag():
    """Hysteresis (step 5): a human follower that from 100 s on also drifts with slow swings of its own (a gap
    opening and closing, ±2 m/s) weakens the test below alpha without breaking the link; the weaker keep test
    holds the flag, the confirm test alone drops it for a while."""
    vj = leader(T, events=((50, -4.0), (95, 3.0), (140, -3.0), (175, 2.0)))
    vi = follower(vj, 4.0) + 2.0 * np.where(T > 100, np.sin(2 * np.pi * (T - 100) / 37.0), 0.0)
    flagged = {}
    for name, kw in (("keep", {}), ("confirm only", {"keep_alpha": 0.001, "keep_max_speed_mismatch_mps": 1.5,
                                                     "keep_lag_tolerance_s": 0.0, "keep_min_correlation": 0.5})):
        det = SignificanceDetector(SignificanceConfig(**kw))
        flags = np.array([det.update(a, b, 90.0).indicator for a, b in zip(vi, vj)])
        flagged[name] = (flags[T > 100].mean(), det.state.kept)
    assert flagged["keep"][0] == 1.0 and flagged["keep"][1] > 10
    assert flagged["confirm only"][0] < 0.8 and flagged["confirm only"][1] == 0


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_a_flagged_link_whose_correlation_weakens_but_stays_significant_is_kept(seed):
    """keep_min_correlation: from 80 s on the vehicle ahead adds speed noise of its own (0.5 m/s sd, smooth over
    ~4 s): the peak correlation at the link's lag falls to 0.2-0.6 (median 0.42-0.50) while it stays significant
    against its surrogates. Kept at r >= 0.3 80-100 % of the time after 100 s; with the confirm threshold
    r >= 0.5 (the default: a cut-out is noticed sooner, docs/perception.md §6) it drops for a while (43-82 %)."""
    rng = np.random.default_rng(seed)
    w = np.convolve(rng.standard_normal(len(T) + 200), np.hanning(40), "same")[100:-100]
    vj = leader(T, events=((30, -4.0), (60, 3.0), (90, -3.0), (120, 2.0), (150, -3.0), (180, 3.0)))
    vi = follower(vj, 4.0) + 0.5 * np.where(T > 80, w / w.std(), 0.0)
    held = {}
    for keep_r in (0.3, 0.5):
        cfg = SignificanceConfig(keep_min_correlation=keep_r)
        det = SignificanceDetector(cfg)
        flags = np.array([det.update(a, b, 90.0).indicator for a, b in zip(vi, vj)])
        held[keep_r] = flags[T > 100].mean()
    assert SignificanceConfig().keep_min_correlation == 0.5
    assert held[0.3] >= 0.78 and held[0.5] <= 0.85 and held[0.3] - held[0.5] >= 0.15, held
    with pytest.raises(SignificanceError, match="keep_min_correlation"):
        SignificanceConfig(keep_min_correlation=0.6)      # keeping may not need more than confirming


def test_significance_config_errors_name_the_field():
    with pytest.raises(SignificanceError, match="alpha"):
        SignificanceConfig(alpha=1.5)
    with pytest.raises(SignificanceError, match="lag_max_s"):
        SignificanceConfig(window_s=20.0)
    with pytest.raises(SignificanceError, match="window_s"):
        SignificanceConfig(window_s=math.nan)
    with pytest.raises(SignificanceError, match="keep_alpha"):
        SignificanceConfig(keep_alpha=0.0001)          # keeping may not need more than confirming
    with pytest.raises(SignificanceError, match="keep_max_speed_mismatch_mps"):
        SignificanceConfig(keep_max_speed_mismatch_mps=1.0)
    with pytest.raises(SignificanceError, match="keep_lag_tolerance_s"):
        SignificanceConfig(keep_lag_tolerance_s=math.inf)


# ------------------------------------------------------------------------------------------ link posterior
def feed_posterior(spacing_factor, observer_factor, n, extra=None, steps=600, v=20.0, config=None):
    """Traffic keeping spacing_factor × (l_av + H_av(v)) per car, the observer observer_factor × that; every
    broadcaster's sample of a tick together, as the pipeline feeds them (the segments between them are
    averaged over the ticks both are heard)."""
    sp = PlatoonSpacing(config)
    base = sp.spacing(v)
    est = LinkPosteriorEstimator(sp, "j", observe=False)
    for _ in range(steps):
        sp.observe_own(observer_factor * spacing_factor * base - 4.5, 4.5, v, v)
        sp.observe_senders({"j": (n * spacing_factor * base, v)}
                           | {sid: (m * spacing_factor * base, v) for sid, m in (extra or {}).items()}, v)
        est.update(n * spacing_factor * base, v, v)
    return est, sp


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_posterior_finds_n_in_traffic_that_keeps_the_population_spacing(n):
    est, sp = feed_posterior(1.0, 1.0, n)
    p = sp.posterior("j")
    assert est.estimate == n and est.probability == p.max() > 2 * np.sort(p)[-3]
    assert sp.kappa == pytest.approx(1.0, abs=0.05)


def test_long_gap_traffic_is_learned_from_the_observer_radar():
    # ACC at 1.3 × H_av everywhere (long_setting_dynamic_part18's followers: 1.13-1.63 ×, mean 1.27): (5.26) with
    # H_av says 5 for n = 4 (Theorem 13); the posterior, learning κ from the observer's radar, says 4
    est, sp = feed_posterior(1.3, 1.0, 4)
    assert est.estimate == 4
    assert 1.1 < sp.kappa < 1.3                  # the κ prior (σ_between 0.2) keeps it a little towards H_av
    # at 1.5 × (2 σ_between) the prior wins over one radar sample: one too many, as (5.26) — the price of the
    # prior that keeps chains of broadcasters from halving κ (docs/perception.md §6)
    est, sp = feed_posterior(1.5, 1.0, 4)
    assert est.estimate == 5 and 1.2 < sp.kappa < 1.35


@pytest.mark.parametrize("prior_mean", [0.0, 0.1])
def test_atypical_observer_is_outvoted_by_broadcasters_one_car_apart(prior_mean):
    # the observer keeps 1.4 × the traffic's gap: alone it makes 5 cars look like 4 (5 / 1.4 = 3.6)
    cfg = LinkPosteriorConfig(penetration_prior_mean=prior_mean)
    alone, sp0 = feed_posterior(1.0, 1.4, 5, config=cfg)
    assert alone.estimate == 4
    # more broadcasters further ahead, one car apart: every segment is one more spacing sample
    p_alone = sp0.posterior("j")[4]
    fused, sp = feed_posterior(1.0, 1.4, 5, extra={"a": 6, "b": 7}, config=cfg)
    post = sp.posterior("j")
    assert post[4] > 2 * p_alone
    assert sp.kappa < 1.15                       # pulled from the observer's 1.4 towards the traffic's 1.0
    # and all of them are counted: 5, 6 and 7 (with the learnt penetration too: p(5) 0.52 against p(4) 0.44;
    # under σ_between 0.35 the two tied, 0.47 / 0.49)
    assert fused.estimate == 5 and LinkPosteriorEstimator(sp, "b").estimate == 7


def test_a_truck_whose_gap_is_its_own_policy_is_not_taken_for_a_traffic_sample():
    # the observer keeps 1.4 × the traffic's gap by its own range policy (a CCC truck): taken as a traffic
    # sample it makes 5 cars look like 4; left out, the broadcaster alone against §5.4's H_av counts 5
    biased, _ = feed_posterior(1.0, 1.4, 5)
    assert biased.estimate == 4
    cfg = LinkPosteriorConfig(own_gap_is_traffic=False)
    sp = PlatoonSpacing(cfg)
    est = LinkPosteriorEstimator(sp, "j")
    base = sp.spacing(20.0)
    for _ in range(600):
        sp.observe_own(1.4 * base - 4.5, 4.5, 20.0, 20.0)
        est.update(5 * base, 20.0, 20.0)
    assert est.estimate == 5 and sp.kappa == pytest.approx(1.0, abs=0.05)     # the prior: nothing learned from the gap
    # but in long-gap traffic (1.5 × H_av) the same truck has only the prior: 4 cars look like 6 (Theorem 13),
    # which is what the observer's sample fixes when the observer is a traffic car
    sp = PlatoonSpacing(cfg)
    est = LinkPosteriorEstimator(sp, "j")
    for _ in range(600):
        sp.observe_own(1.5 * base - 4.5, 4.5, 20.0, 20.0)
        est.update(4 * 1.5 * base, 20.0, 20.0)
    assert est.estimate == 6


def test_a_chain_of_broadcasters_one_car_apart_needs_the_penetration_prior():
    """A truck (own gap not a sample) behind 1.3 × H_av traffic, 9 broadcasters one car apart: the uniform
    segment prior lets every segment favour two cars at half the spacing (a sum of two spacings spreads less),
    the geometric prior of a 35 % penetration counts each one right, and so does a penetration learnt from a
    Beta prior of mean 0.1 (nine broadcasters in nine segments are evidence of a high p)."""
    counts, learnt = {}, {}
    for p in (0.0, 0.35, "learnt"):
        kw = {} if p == "learnt" else {"penetration": p, "penetration_prior_mean": 0.0}
        sp = PlatoonSpacing(LinkPosteriorConfig(own_gap_is_traffic=False, **kw))
        base = sp.spacing(20.0)
        rng = np.random.default_rng(5)
        for _ in range(300):
            d = np.cumsum(1.3 * base * np.exp(0.05 * rng.standard_normal(9)))   # n = 1..9 from the vehicle ahead
            for n, dist in enumerate(d, start=1):
                sp.observe_sender(n, float(dist), 20.0, 20.0)
        counts[p] = [LinkPosteriorEstimator(sp, n).estimate for n in range(1, 8)]
        learnt[p] = sp.penetration
    assert counts[0.35] == [1, 2, 3, 4, 5, 6, 7]
    assert counts["learnt"] == [1, 2, 3, 4, 5, 6, 7] and learnt["learnt"] > 0.3
    assert sum(c == n for n, c in enumerate(counts[0.0], start=1)) <= 2      # twice the cars, capped at n_max
    assert LinkPosteriorConfig(penetration_prior_mean=0).segment_prior[0] == pytest.approx(np.full(8, 1 / 8))
    assert LinkPosteriorConfig(penetration=0.5, penetration_prior_mean=0).segment_prior[0, :3] == pytest.approx(np.array([0.5, 0.25, 0.125]) / (1 - 0.5 ** 8))
    with pytest.raises(LinkPosteriorError, match="penetration"):
        LinkPosteriorConfig(penetration=1.0, penetration_prior_mean=0)
    with pytest.raises(LinkPosteriorError, match=r"penetration_prior_mean: 0\.1 .* penetration: 0\.3"):
        LinkPosteriorConfig(penetration=0.3, penetration_prior_mean=0.1)
    with pytest.raises(LinkPosteriorError, match="penetration_prior_mean: -0.1"):
        LinkPosteriorConfig(penetration_prior_mean=-0.1)
    # the prior mean not given resolves in the config: learnt unless p is fixed
    assert LinkPosteriorConfig().prior_mean == 0.1
    assert LinkPosteriorConfig(penetration=0.35).prior_mean == 0.0
    # ... and is not stored: a copy of the default config with p fixed fixes p (it used to raise "exclude")
    fixed = replace(LinkPosteriorConfig(), penetration=0.35)
    assert fixed.prior_mean == 0.0 and fixed.penetration_grid.tolist() == [0.35]
    assert replace(fixed, penetration=0.0).prior_mean == 0.1
    with pytest.raises(LinkPosteriorError, match=r"penetration_prior_mean: 0\.2 .* penetration: 0\.35"):
        replace(fixed, penetration_prior_mean=0.2)
    learn = LinkPosteriorConfig(penetration_prior_mean=0.1)          # Beta(1, 9): ∝ (1 − p)^8 on 0, 0.1, …, 0.9
    assert np.exp(learn.penetration_log_prior).sum() == pytest.approx(1.0)
    assert np.exp(learn.penetration_log_prior[3] - learn.penetration_log_prior[0]) == pytest.approx(0.7 ** 8)
    assert learn.segment_prior[0] == pytest.approx(np.full(8, 1 / 8))        # p = 0 is the uniform prior


@pytest.mark.parametrize("n_far", [2, 3])
def test_the_segment_between_two_broadcasters_is_averaged_over_the_ticks_both_are_heard(n_far):
    """The traffic's spacing breathes (0.6 → 1.0 → 1.4 → 1.0 × H_av, as in stop-and-go) and each broadcaster's
    packets are lost in a different phase: the near one (n = 1) is heard at 0.6 and 1.0, the far one at 1.0 and
    1.4. Their mean ratios cover different times, so their difference counts one car too many; the segment
    averaged over the ticks where both are heard is the true one."""
    got = {}
    for together in (True, False):
        sp = PlatoonSpacing(LinkPosteriorConfig(own_gap_is_traffic=False))
        base = sp.spacing(20.0)
        for k, heard in ((0.6, "A"), (1.0, "AB"), (1.4, "B"), (1.0, "AB")):
            for _ in range(300):
                s = {x: (n * k * base, 20.0) for x, n in (("A", 1), ("B", n_far)) if x in heard}
                if together:
                    sp.observe_senders(s, 20.0)
                else:                                 # one at a time: no segment statistic, difference of means
                    for x, (d, v) in s.items():
                        sp.observe_sender(x, d, v, 20.0)
        got[together] = [LinkPosteriorEstimator(sp, x).estimate for x in "AB"]
    assert got[True] == [1, n_far]
    assert got[False] == [1, n_far + 1]


def test_one_broadcaster_teaches_no_penetration_and_keeps_the_uniform_answers():
    """A single broadcaster is one segment: nothing tells p, so the learnt prior stays near its mean and the
    link length is what the uniform prior gives — right for n = 2..5 in H_av traffic. (The fixed 35 % prior
    pulled n = 4 and 5 down to 3 and 4 under σ_between 0.35, the single-broadcaster cost found on the road
    files; the narrower κ prior holds them.)"""
    got = {}
    for name, kw in (("uniform", {"penetration_prior_mean": 0.0}), ("learnt", {}),
                     ("fixed", {"penetration": 0.35, "penetration_prior_mean": 0.0})):
        got[name] = []
        for n in (2, 3, 4, 5):
            sp = PlatoonSpacing(LinkPosteriorConfig(own_gap_is_traffic=False, **kw))
            for _ in range(300):
                sp.observe_sender(1, n * sp.spacing(20.0), 20.0, 20.0)
            got[name].append(LinkPosteriorEstimator(sp, 1).estimate)
            if name == "learnt":
                assert sp.penetration < 0.12
    assert got["uniform"] == got["learnt"] == [2, 3, 4, 5]
    assert got["fixed"][2:] == [4, 5]


def test_posterior_ignores_unusable_samples_and_rejects_bad_settings():
    sp = PlatoonSpacing()
    est = LinkPosteriorEstimator(sp, "j")
    assert est.update(math.nan, 20.0, 20.0) is None               # lost packet
    assert est.update(100.0, 20.0, 10.0) is None                  # spacing in transit (10 m/s apart)
    assert est.update(-5.0, 20.0, 20.0) is None                   # behind the vehicle ahead
    with pytest.raises(LinkPosteriorError, match="sigma_within"):
        LinkPosteriorConfig(sigma_within=0.0)
    with pytest.raises(LinkPosteriorError, match="n_max"):
        LinkPosteriorConfig(n_max=0)


def test_pipeline_posterior_method_on_a_synthetic_chain_with_a_cut_in():
    """Three cars between the broadcaster and the vehicle ahead (n = 3); at 120 s a car cuts in ahead of
    the observer's predecessor chain (n becomes 4): the link is found, its n̂ moves to 4."""
    sp = PlatoonSpacing()
    spacing = sp.spacing(20.0)
    vj = leader(np.arange(0, 260, DT), events=((40, -4.0), (80, 3.0), (150, -3.0), (200, 3.5)))
    t = np.arange(0, 260, DT)
    lag = np.where(t < 120, 4.0, 5.3)
    vi = np.where(t < 120, follower(vj, 4.0), follower(vj, 5.3))
    n_true = np.where(t < 120, 3, 4)
    pipe = PerceptionPipeline(PipelineConfig(method="posterior", identify=False, ahead_length_m=4.5))
    reps = []
    for k in range(len(t)):
        gap = spacing - 4.5
        dist = n_true[k] * spacing + gap + 4.5          # s_j − s_own
        reps.append(pipe.update(t[k], vi[k], vi[k], gap, {1: (dist, vj[k])})[1])
    assert reps[1150].causal and reps[1150].link_length == 3
    assert reps[-1].causal and reps[-1].link_length == 4
    assert lag[-1] > lag[0]


def drivers_chain(t, n_cars, swing_mps, events, seed=3):
    """A leader and n_cars human followers (1 s lag each); every driver adds a slow swing of its own (20-45 s
    period): the far end's speed is the leader's changes plus n private swings, a neighbour's only one."""
    rng = np.random.default_rng(seed)
    v = [leader(t, events)]
    for _ in range(n_cars):
        period, phase = rng.uniform(20, 45), rng.uniform(0, 2 * np.pi)
        v.append(follower(v[-1], 1.0, tau=0.5) + swing_mps * np.sin(2 * np.pi * t / period + phase))
    return v


def flagged_fractions(v, broadcasters, relay, ahead=None, t0=60.0, spacing=30.0):
    """Fraction of the ticks after ``t0`` each broadcaster is causal; v[-1] is the vehicle ahead unless
    ``ahead`` is given, broadcaster j sits (len(v) − 1 − j) spacings ahead of it."""
    t = np.arange(len(v[0])) * DT
    ahead = v[-1] if ahead is None else ahead
    # (the uniform segment prior: one value of p, ten times cheaper; the link length is not asserted here)
    pipe = PerceptionPipeline(PipelineConfig(identify=False, distance_reference="ahead", relay_neighbours=relay,
                                             posterior=LinkPosteriorConfig(penetration_prior_mean=0.0)))
    flags = {j: np.zeros(len(t), bool) for j in broadcasters}
    via = {}
    for m in range(len(t)):
        reps = pipe.update(t[m], ahead[m], ahead[m], spacing - 4.5,
                           {j: ((len(v) - 1 - j) * spacing, v[j][m]) for j in broadcasters})
        for j in broadcasters:
            flags[j][m] = reps[j].causal
            if reps[j].causal and reps[j].relay is not None:
                via[j] = reps[j].relay
    return {j: float(f[t >= t0].mean()) for j, f in flags.items()}, via


EVENTS = ((40, -4.0), (80, 3.0), (130, -3.0), (170, 3.5), (220, -3.0), (260, 3.0))


def test_a_far_broadcaster_is_held_causal_through_the_broadcasters_between():
    """Seven human drivers between the far broadcaster and the vehicle ahead, each with a ±1 m/s swing of
    its own: the far broadcasters' own tests fail most of the time (≤ 0.55 of the ticks flagged; their
    speed differs from the vehicle ahead's by six private swings), the chain of neighbour tests holds them
    (≥ 0.85), relayed through the next broadcaster behind."""
    t = np.arange(0, 300, DT)
    v = drivers_chain(t, 7, 1.0, EVENTS)
    direct, _ = flagged_fractions(v, range(7), relay=0)
    relayed, via = flagged_fractions(v, range(7), relay=2)
    assert max(direct[j] for j in range(4)) <= 0.55 and direct[6] >= 0.99
    assert min(relayed[j] for j in range(7)) >= 0.85
    assert via[0] in (1, 2) and via[3] in (4, 5)


def test_a_platoon_in_the_next_lane_is_not_relayed():
    """Two broadcasters of another platoon (the far one leads the near one: their own test passes) next to
    a vehicle ahead that follows a different leader: the near one is not causal for the vehicle ahead, so
    it relays nothing — neither is ever flagged. A cut-out of the vehicle ahead ends every relayed link."""
    t = np.arange(0, 300, DT)
    ours = drivers_chain(t, 3, 0.5, EVENTS)
    theirs = drivers_chain(t, 1, 0.5, ((60, 3.0), (110, -4.0), (150, 3.0), (200, -3.5), (245, 3.0)), seed=9)
    v = [theirs[0], theirs[1], ours[3]]
    flags, via = flagged_fractions(v, (0, 1), relay=2, t0=0.0)
    assert flags == {0: 0.0, 1: 0.0} and via == {}
    # the vehicle ahead of our chain leaves at 150 s: the observer then follows the other platoon's car
    ahead = np.where(t < 150, ours[3], theirs[1] + (ours[3][t < 150][-1] - theirs[1][t >= 150][0]))
    chain = ours[:3] + [ahead]
    t0 = 150.0 + 40.0 + 10 * 1.0 + 5.0    # the old window flushed, then drop_after failing tests
    flags, _ = flagged_fractions(chain, (0, 1, 2), relay=2, ahead=ahead, t0=t0)
    before, _ = flagged_fractions([x[t < 150] for x in chain], (0, 1, 2), relay=2, t0=60.0)
    assert min(before.values()) >= 0.9
    assert max(flags.values()) <= 0.1


def test_relay_settings_are_checked():
    from ccc_ros.perception.significance import RelayedCausality
    with pytest.raises(ValueError, match="relay_neighbours"):
        PipelineConfig(relay_neighbours=-1)
    with pytest.raises(SignificanceError, match="neighbours"):
        RelayedCausality(neighbours=0)


def test_the_chain_posterior_is_refreshed_once_a_second_and_at_once_when_the_chain_changes():
    """refresh_s = 1 s gives the same link lengths as recomputing every tick over a breathing platoon (the
    means move on a 100 s memory), and a broadcaster that joins the chain is counted on its first tick."""
    res = {}
    for refresh in (0.0, 1.0):
        sp = PlatoonSpacing(LinkPosteriorConfig(own_gap_is_traffic=False, refresh_s=refresh))
        base = sp.spacing(20.0)
        ests = {j: LinkPosteriorEstimator(sp, j, observe=False) for j in range(1, 6)}
        trace = []
        for k in range(400):
            scale = 1.2 * (1 + 0.1 * math.sin(0.05 * k))
            heard = {j: (j * scale * base, 20.0) for j in range(1, 5 if k < 300 else 6)}
            sp.observe_senders(heard, 20.0)
            trace.append(tuple(ests[j].estimate for j in range(1, 6)))
        res[refresh] = trace
    assert res[1.0][299][:4] == res[0.0][299][:4] == (1, 2, 3, 4) and res[1.0][299][4] is None
    assert res[1.0][300] == res[0.0][300] == (1, 2, 3, 4, 5)      # the new broadcaster at once
    assert sum(a != b for a, b in zip(res[0.0], res[1.0])) <= 10
    with pytest.raises(LinkPosteriorError, match="refresh_s"):
        LinkPosteriorConfig(refresh_s=-1.0)
