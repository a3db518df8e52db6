"""Link-length estimator (5.24)/(5.26), H_av of §5.4 and Theorem 13 (5.25)."""
import numpy as np
import pytest

from ccc_ros.perception.link_length import (EmpiricalRangePolicy, LinkLengthConfig, LinkLengthEstimator,
                                            SpacingCalibrator, inverse_range_policy, theorem13_holds)

H_AV = EmpiricalRangePolicy()
L_AV = 4.5


def test_h_av_table_is_deterministic_monotone_and_inside_the_sampled_family():
    v = np.linspace(0, 30, 61)
    h = H_AV(v)
    assert np.array_equal(h, EmpiricalRangePolicy()(v))
    assert np.all(np.diff(h) > 0)
    assert H_AV(0.0) == pytest.approx(5.5, abs=0.1)               # mean of h_st ~ U[3, 8]
    lo, hi = inverse_range_policy(v, 37.0, 3.0, 35.0), inverse_range_policy(v, 30.0, 8.0, 45.0)
    assert np.all(h >= lo) and np.all(h <= hi)


def equilibrium_run(n, true_spacing_fn, k=3000, seed=0):
    """Chain at v* with zero-mean perturbations: s_j − s_i = n · spacing(v*) + ripple."""
    rng = np.random.default_rng(seed)
    t = np.arange(k) * 0.1
    v_star = 15.0
    d = n * true_spacing_fn(v_star) + 3.0 * np.sin(0.2 * t) + rng.normal(0, 0.5, k)
    vj = v_star + 1.0 * np.sin(0.2 * t + 1.0)
    vi = v_star + 1.0 * np.sin(0.2 * t)
    return d, vj, vi


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5])
@pytest.mark.parametrize("mu", [1.0, 0.99])
def test_converges_to_n_when_theorem13_holds(n, mu):
    factor = 1 + 0.8 * 0.5 / n                                    # inside (5.25): ratio < 1 + 1/(2n)
    true = lambda v: factor * (L_AV + H_AV(v))
    assert theorem13_holds(n, true(15.0), L_AV + H_AV(15.0))
    est = LinkLengthEstimator(LinkLengthConfig(mu=mu), H_AV)
    est.run(*equilibrium_run(n, true))
    assert est.estimate == n


@pytest.mark.parametrize("n", [2, 3, 4, 5])
def test_does_not_converge_to_n_outside_theorem13(n):
    factor = 1 + 1.3 * 0.5 / n                                    # outside (5.25)
    true = lambda v: factor * (L_AV + H_AV(v))
    assert not theorem13_holds(n, true(15.0), L_AV + H_AV(15.0))
    est = LinkLengthEstimator(LinkLengthConfig(mu=1.0), H_AV)
    est.run(*equilibrium_run(n, true))
    assert est.estimate == n + 1                                  # int(ratio · n), (A.65)


def test_mu_one_is_the_plain_running_mean_5_24():
    d, vj, vi = equilibrium_run(3, lambda v: L_AV + H_AV(v), k=200)
    est = LinkLengthEstimator(LinkLengthConfig(mu=1.0, eta=0.5), H_AV)
    xi3 = est.run(d, vj, vi)
    xi1 = np.cumsum(d) / np.arange(1, 201)
    xi2 = np.cumsum(0.5 * vj + 0.5 * vi) / np.arange(1, 201)
    ratio = xi1 / (L_AV + H_AV(xi2))
    assert np.allclose(xi3, np.cumsum(ratio) / np.arange(1, 201))
    assert est.xi1 == pytest.approx(d.mean())


def test_online_calibration_recovers_n_for_long_gap_traffic():
    n, kappa = 4, 1.6                                             # ACC long gap: gaps 1.6 × H_av
    true = lambda v: L_AV + kappa * H_AV(v)
    d, vj, vi = equilibrium_run(n, true)
    fixed = LinkLengthEstimator(LinkLengthConfig(mu=0.99), H_AV)
    fixed.run(d, vj, vi)
    cal = SpacingCalibrator(H_AV)
    for a, b in zip(vi, vi + 0.1):
        cal.update(kappa * H_AV(a), a, b)                         # radar: the observer's gap behind i
    assert cal.kappa == pytest.approx(kappa, rel=0.02)
    calibrated = LinkLengthEstimator(LinkLengthConfig(mu=0.99), cal)
    calibrated.run(d, vj, vi)
    assert fixed.estimate != n and calibrated.estimate == n


def test_nonfinite_samples_are_skipped():
    est = LinkLengthEstimator()
    est.update(60.0, 10.0, 10.0)
    state = (est.xi1, est.xi2, est.xi3, est.k)
    est.update(np.nan, 10.0, 10.0)
    assert (est.xi1, est.xi2, est.xi3, est.k) == state
