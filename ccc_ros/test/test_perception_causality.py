"""Causality detector (5.1)-(5.13): known answers from the dissertation's remarks in §5.1."""
import numpy as np
import pytest

from ccc_ros.perception.causality import (CausalityConfig, CausalityDetector, CausalityError, concentration,
                                          discrepancy, kl_divergence, lag_weights)

T = np.arange(0, 120, 0.1)
WAVY = 12 + 2 * np.sin(0.31 * T) + 0.8 * np.sin(0.93 * T + 0.4)


def shifted_copy(v, lag):
    return np.r_[np.full(lag, v[0]), v[:-lag]]


def test_pure_time_shifted_copy_gives_single_weight_one_at_true_lag():
    cfg = CausalityConfig(window=200, n_lags=60, gamma=0.1)
    det = CausalityDetector(cfg)
    lag = 23                                                      # 2.3 s
    det.run(shifted_copy(WAVY, lag), WAVY)                        # v_i(t) = v_j(t − 2.3 s)
    w = det.weights
    assert w[lag - 1] == 1.0 and np.count_nonzero(w) == 1         # weight one at τ_23, zeros elsewhere
    st = det.state
    assert st.lag_instant_s == pytest.approx(2.3) and st.lag_s == pytest.approx(2.3)
    assert st.indicator and st.concentration > 0.99 and st.discrepancy == 0.0


def test_constant_speed_sender_vs_varying_follower_gives_uniform_distribution():
    det = CausalityDetector(CausalityConfig(window=200, n_lags=60, gamma=1.0))
    det.run(WAVY, np.full_like(WAVY, 15.0))
    assert np.allclose(det.weights, 1 / 60, rtol=0, atol=1e-15)
    assert np.allclose(det.P, 1 / 60) and det.state.concentration < 1e-12 and not det.state.indicator


def test_unrelated_varying_sender_is_not_causal():
    rng = np.random.default_rng(3)
    other = 10 + np.cumsum(rng.normal(0, 0.05, len(T)))
    det = CausalityDetector(CausalityConfig(window=200, n_lags=60, gamma=0.1))
    out = det.run(WAVY, other)
    assert not out["indicator"].any()


def test_lag_weights_match_definition_5_3_to_5_6():
    rng = np.random.default_rng(0)
    vi = 10 + rng.random(50)
    vj = 10 + rng.random((7, 50))
    d = np.linalg.norm(vj / vj.max(axis=1, keepdims=True) - vi / vi.max(), axis=1)
    assert np.allclose(lag_weights(vi, vj), (1 / d) / np.sum(1 / d))


def test_kl_concentration_discrepancy_basic_properties():
    p = np.array([0.1, 0.2, 0.7])
    assert kl_divergence(p, p) == 0.0 and kl_divergence(p, np.ones(3) / 3) > 0
    assert concentration(np.ones(4)) == 0.0
    assert concentration(np.array([0.25, 0.5, 1.0])) == pytest.approx(0.75)
    assert discrepancy(p, 2) == 0.0 and discrepancy(p, 0) == pytest.approx(np.log(7))


def test_lost_packets_hold_the_state_and_standing_still_is_uniform():
    det = CausalityDetector(CausalityConfig(window=50, n_lags=10))
    for _ in range(80):
        det.update(0.0, 0.0)                                      # both at rest: (5.4) is 0/0 → zeros
    assert np.allclose(det.weights, 0.1) and det.state.ready
    before = det.P.copy()
    det.update(1.0, np.nan)
    assert np.array_equal(det.P, before)


def test_bad_settings_raise():
    with pytest.raises(CausalityError):
        CausalityConfig(dtau_s=0.15)
    with pytest.raises(CausalityError):
        CausalityConfig(threshold=1.0)
