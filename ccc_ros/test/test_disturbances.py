"""Headwind and grade processes (4.20).

Stationary moments, derived. x_k + c1 x_k-1 = rho + eps_k + e1 eps_k-1 with eps ~ U[0, 1] (mean 1/2, var 1/12):
  mean:  mu (1 + c1) = rho + (1 + e1)/2                                         -> mu = (rho + (1+e1)/2) / (1+c1)
  y = x - mu is ARMA(1,1) with AR coefficient -c1, MA coefficient e1, noise variance 1/12:
  var:   (1/12) (1 - 2 c1 e1 + e1^2) / (1 - c1^2);   lag-1 correlation (1 - c1 e1)(e1 - c1) / (1 - 2 c1 e1 + e1^2).
Headwind (0.9, 3, 0.8): mu = 3.9/1.9 = 2.0526 m/s, var = 0.2/(12 * 0.19) = 0.08772, r1 = -0.1400.
Grade (0.3, 0, -0.6 deg): mu = 0.2/1.3 = 0.1538 deg, var = 1.72/(12 * 0.91) = 0.1575, r1 = -0.6174.
"""
import numpy as np
import pytest

from ccc_ros.models.disturbances import (GRADE_DEG, HEADWIND, ArmaSpec, ConstantSignal, SampledSignal, arma_knots,
                                         arma_process, disturbances, grade_process, headwind_process)


def test_derived_moments_of_the_presets():
    assert HEADWIND.mean == pytest.approx(3.9 / 1.9)
    assert HEADWIND.variance == pytest.approx(0.2 / (12 * 0.19))
    assert HEADWIND.lag1_autocorrelation == pytest.approx(0.28 * -0.1 / 0.2)
    assert GRADE_DEG.mean == pytest.approx(0.2 / 1.3)
    assert GRADE_DEG.variance == pytest.approx(1.72 / (12 * 0.91))
    assert HEADWIND.bounds == pytest.approx((3 / 1.9 - 0.1 / 0.19, 3 / 1.9 + 1 + 0.09 / 0.19))


@pytest.mark.parametrize("spec", [HEADWIND, GRADE_DEG], ids=["headwind", "grade"])
def test_sample_statistics_match_the_derivation(spec):
    x = arma_knots(spec.c1, spec.rho, spec.e1, 200_000, np.random.default_rng(11))
    n = len(x)
    # standard error of the mean of an ARMA(1,1): sqrt(long-run variance / n); long-run var = (1/12)((1+e1)/(1+c1))^2
    se = np.sqrt((1 / 12) * ((1 + spec.e1) / (1 + spec.c1)) ** 2 / n)
    assert abs(x.mean() - spec.mean) < 5 * se + 1e-12
    assert x.var() == pytest.approx(spec.variance, rel=0.02)
    r1 = np.corrcoef(x[:-1], x[1:])[0, 1]
    assert r1 == pytest.approx(spec.lag1_autocorrelation, abs=0.01)
    lo, hi = spec.bounds
    assert lo - 1e-12 <= x.min() and x.max() <= hi + 1e-12


def test_interpolated_every_tenth_of_a_second_between_20_s_knots():
    t, x = arma_process(0.9, 3.0, 0.8, period=20.0, duration=300.0, dt=0.1, rng=np.random.default_rng(5))
    assert t[0] == 0.0 and t[-1] == pytest.approx(300.0) and np.allclose(np.diff(t), 0.1)
    knots = x[np.isclose(t % 20.0, 0.0) | np.isclose(t % 20.0, 20.0)]
    assert len(knots) == 16
    k10 = np.argmin(abs(t - 10.0))
    assert x[k10] == pytest.approx(0.5 * (x[0] + x[200]))
    # piecewise linear: second differences vanish away from the knots
    d2 = np.diff(x, 2)
    inner = ~np.isclose((t[1:-1] + 1e-9) % 20.0, 0.0, atol=1e-6)
    assert np.allclose(d2[inner], 0.0, atol=1e-12)


def test_deterministic_per_seed():
    a = disturbances(300.0, seed=7)
    b = disturbances(300.0, seed=7)
    c = disturbances(300.0, seed=8)
    assert np.array_equal(a[0].x, b[0].x) and np.array_equal(a[1].x, b[1].x)
    assert not np.array_equal(a[0].x, c[0].x)


def test_presets_units_and_signal_class():
    rng = np.random.default_rng(1)
    wind = headwind_process(400.0, rng)
    grade = grade_process(400.0, rng)
    assert 1.05 <= wind.x.min() and wind.x.max() <= 3.06               # m/s, provable bounds
    assert np.abs(grade.x).max() <= np.deg2rad(1.3)                    # radians
    assert isinstance(wind(12.34), float) and wind(np.array([0.0, 0.05])).shape == (2,)
    assert wind(0.05) == pytest.approx(0.5 * (wind.x[0] + wind.x[1]))
    assert wind(1e6) == wind.x[-1]                                       # held after the end
    assert ConstantSignal(2.0)(5.0) == 2.0 and SampledSignal([0, 1], [0, 2])(0.25) == 0.5


def test_bad_arguments():
    with pytest.raises(ValueError, match="period"):
        arma_process(0.9, 3, 0.8, period=0.0, rng=np.random.default_rng(0))
    with pytest.raises(ValueError, match="c1"):
        arma_process(1.0, 3, 0.8, rng=np.random.default_rng(0))
    assert ArmaSpec(0.5, 1.0, 0.0).mean == pytest.approx(1.5 / 1.5)


def test_one_instant_on_floats_is_np_interp_to_the_bit():
    """The scalar path (and the instant it keeps) gives np.interp's value exactly: at samples, between them,
    before and after them, and when the same instant is asked twice."""
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.05, 0.2, 200))
    x = rng.normal(0.0, 2.0, 200)
    sig = SampledSignal(t, x)
    asks = np.concatenate([t[:20], rng.uniform(t[0] - 1.0, t[-1] + 1.0, 500), [t[0] - 5.0, t[-1] + 5.0]])
    for q in asks.tolist():
        want = float(np.interp(q, t, x))
        assert sig(q) == want and sig(q) == want
    assert np.array_equal(sig(asks), np.interp(asks, t, x))
