"""Network-dynamics identifier (5.27)-(5.35)."""
import numpy as np
import pytest

from ccc_ros.perception.identifier import (IdentifierConfig, IdentifierError, NetworkIdentifier,
                                           coefficients_from_roots, is_stable, sample_denominators, simulate)

T = np.arange(401) * 0.1
U = 12 + 2 * np.sin(0.2 * T) + np.sin(0.7 * T + 1)
IDF = NetworkIdentifier(IdentifierConfig(pool=1500, clusters=25, iterations=30))


def test_coefficients_5_32_are_the_characteristic_polynomial():
    lam = np.array([0.3 + 0.2j, 0.3 - 0.2j, -0.5, 0.1])
    assert np.allclose(coefficients_from_roots(lam), np.poly(-lam).real[1:])


def test_candidate_pool_is_stable_and_real():
    pool = sample_denominators(6, 300, np.random.default_rng(1))
    assert pool.shape == (300, 6) and np.isrealobj(pool)
    assert all(is_stable(a) for a in pool)
    with pytest.raises(IdentifierError):
        sample_denominators(3, 10, np.random.default_rng(1))


def test_recovers_a_known_arx_model_whose_denominator_is_a_candidate():
    a = IDF.representatives(4)[5]
    b = (1 + a.sum()) * np.array([0.1, 0.4, 0.3, 0.2])            # DC gain one
    u = U + np.random.default_rng(2).normal(0, 0.5, len(U))       # rich input: θ_b identifiable
    y = simulate(a, b, u, np.full(4, 12.0))
    m = IDF.fit(u, y, 4)
    assert np.array_equal(m.a, a)
    assert np.allclose(m.b, b, rtol=0.02, atol=1e-4) and m.rms_mps < 1e-2
    assert m.dc_gain == pytest.approx(1, abs=1e-2)


def test_approximates_a_known_arx_model_outside_the_pool():
    a = np.poly([0.95 + 0.05j, 0.95 - 0.05j, 0.9, 0.85]).real[1:]
    b = np.full(4, (1 + a.sum()) / 4)
    y = simulate(a, b, U, np.full(4, 12.0))
    m = IDF.fit(U, y, 4)
    assert is_stable(m.a)
    assert m.rms_mps < 0.1 * np.std(y)                            # < 10 % of the signal's spread
    assert m.dc_gain == pytest.approx(1.0, abs=0.02)
    assert all(b2 <= b1 + 1e-15 for b1, b2 in zip(m.history[:30], m.history[1:30]))   # (5.35) never increases J


def test_too_short_window_raises():
    with pytest.raises(IdentifierError):
        IDF.fit(U[:10], U[:10], 4)
