"""Execution controllers without ROS: benchmark (4.6), ASMC (4.15)-(4.19), Theorem 12."""
import json
import math

import numpy as np
import pytest

from ccc_ros.execution.asmc import (TUNED_GAINS, AdaptiveSlidingModeController, AsmcGains, UncertaintyBounds,
                                    adaptation_rate, asmc_torque, headwind_disturbance, lyapunov, regressor,
                                    sliding_variable)
from ccc_ros.execution.benchmark import PAPER_ESTIMATE, BenchmarkController, ParameterEstimate
from ccc_ros.models.truck import TruckParams, allocate_axle_torque, axle_torque_range, truck_acceleration

P = TruckParams()


def test_wrong_estimates_of_section_4_2():
    th = BenchmarkController().theta_hat
    np.testing.assert_allclose(th, [(30000 + 5 / 0.36) * 0.6, 30000 * 9.81 * 0.6, 0.01 * 30000 * 9.81 * 0.6, 7.7 * 0.6])
    np.testing.assert_allclose(AdaptiveSlidingModeController().theta_hat, th)


def test_benchmark_with_exact_parameters_reproduces_the_desired_dynamics_exactly():
    """(4.2) + (4.6) with theta_hat = theta and v_w = v_w_hat gives v' = u, including through the brakes."""
    rng = np.random.default_rng(0)
    for wind in (0.0, 2.5):
        ctrl = BenchmarkController(ParameterEstimate.exact(P, headwind=wind))
        for _ in range(200):
            v = rng.uniform(0.5, 28.0)
            u = rng.uniform(-2.5, 1.0)
            phi = rng.uniform(-0.02, 0.02)
            gear = 10 if v > 15 else (8 if v > 8 else 5)
            lo, hi = axle_torque_range(P, gear, v)
            t_a = ctrl.axle_torque(u, v, phi)
            if not lo <= t_a <= hi:
                continue
            t_e, fb = allocate_axle_torque(P, t_a, gear, v)
            assert truck_acceleration(P, v, t_e, gear, fb, wind, phi) == pytest.approx(u, abs=1e-10)
    # and along a trajectory: the truck driven by (4.6) follows the desired x_d' = (v_d, u) to rounding
    ctrl = BenchmarkController(ParameterEstimate.exact(P, headwind=2.0))
    s = s_d = 0.0
    v = v_d = 15.0
    dt = 0.01
    for k in range(3000):
        t = k * dt
        u = 0.8 * math.sin(0.4 * t)
        t_e, fb = allocate_axle_torque(P, ctrl.axle_torque(u, v, 0.01), 9, v)
        a = truck_acceleration(P, v, t_e, 9, fb, 2.0, 0.01)
        s, v = s + dt * v, v + dt * a
        s_d, v_d = s_d + dt * v_d, v_d + dt * u
    assert abs(s - s_d) < 1e-8 and abs(v - v_d) < 1e-10


def test_benchmark_with_wrong_estimates_does_not():
    ctrl = BenchmarkController()
    t_e, fb = allocate_axle_torque(P, ctrl.axle_torque(0.5, 20.0, 0.0), 10, 20.0)
    assert abs(truck_acceleration(P, 20.0, t_e, 10, fb, 2.0, 0.0) - 0.5) > 0.05


def test_disturbance_bound_4_14_covers_the_headwind_disturbance_4_13():
    b = UncertaintyBounds()
    assert b.headwind_hat == 2.0
    assert b.disturbance_bound(20.0) == pytest.approx(8.0 * 0.6 * (4.0 * 22.0 + 4.0))
    rng = np.random.default_rng(1)
    theta4 = P.theta()[3]
    for _ in range(1000):
        v, vw = rng.uniform(0, 32), rng.uniform(b.v_w_low, b.v_w_bar)
        assert abs(headwind_disturbance(theta4, v, vw, b.headwind_hat)) <= b.disturbance_bound(v)
    # and (4.12)+(4.13) is (4.3): the split of the headwind is exact
    v, vw = 17.0, 3.1
    assert -theta4 * (v + vw) ** 2 == pytest.approx(-theta4 * (v + 2.0) ** 2 + headwind_disturbance(theta4, v, vw, 2.0))


def _closed_loop_rhs(y, t, theta, gamma, lam1, lam2, phi_bl, bounds, desired, grade):
    """Continuous-time (4.12) under (4.16)/(4.18) with the worst-case disturbance of (A.58), delta = delta_bar sgn(S)."""
    s, v, th_hat = y[0], y[1], y[2:]
    s_d, v_d, a_d = desired(t)
    phi = grade(t)
    S = sliding_variable(s, v, s_d, v_d, lam1)
    w = regressor(v, v_d, a_d, phi, lam1, bounds.headwind_hat)
    dbar = bounds.disturbance_bound(v)
    t_a = asmc_torque(th_hat, w, S, dbar, lam2, phi_bl)
    delta = dbar * np.sign(S)
    vdot = (-theta[1] * math.sin(phi) - theta[2] * math.cos(phi) - theta[3] * (v + bounds.headwind_hat) ** 2
            + delta + t_a) / theta[0]
    return np.concatenate([[v, vdot], adaptation_rate(S, gamma, w)]), S


def _simulate_lyapunov(phi_bl, lam2=3.0e4, duration=20.0, dt=2e-3):
    theta = P.theta()
    gains = AsmcGains(lambda2=lam2, boundary_layer=phi_bl)
    gamma = np.array(gains.gamma)
    bounds = UncertaintyBounds()

    def desired(t):
        return 15.0 * t - 10.0 * math.cos(0.3 * t) + 10.0, 15.0 + 3.0 * math.sin(0.3 * t), 0.9 * math.cos(0.3 * t)

    def grade(t):
        return 0.01 * math.sin(0.05 * t)

    args = (theta, gamma, gains.lambda1, gains.lambda2, phi_bl, bounds, desired, grade)
    y = np.concatenate([[2.0, 14.0], PAPER_ESTIMATE.theta()])
    Ls, Ss = [], []
    for k in range(int(duration / dt)):
        t = k * dt
        k1, S = _closed_loop_rhs(y, t, *args)
        Ls.append(lyapunov(theta[0], S, y[2:] - theta, gamma))
        Ss.append(S)
        k2, _ = _closed_loop_rhs(y + 0.5 * dt * k1, t + 0.5 * dt, *args)
        k3, _ = _closed_loop_rhs(y + 0.5 * dt * k2, t + 0.5 * dt, *args)
        k4, _ = _closed_loop_rhs(y + dt * k3, t + dt, *args)
        y = y + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return np.array(Ls), np.array(Ss)


def test_theorem_12_lyapunov_function_does_not_increase_with_worst_case_disturbance():
    """L = theta1 S^2/2 + theta_tilde' Gamma^-1 theta_tilde/2 (A.52): L' = -lambda2 S^2 <= 0 (A.58), sgn controller."""
    L, S = _simulate_lyapunov(phi_bl=0.0)
    assert np.all(np.diff(L) <= 1e-9 * L[0])
    assert L[-1] < L[0]
    # S = 1 m/s at the start; it decays while theta_tilde' w (slow adaptation) keeps it from 0 for a while
    assert abs(S[0]) == pytest.approx(1.0) and np.max(np.abs(S[-500:])) < 0.35
    # and the decrease is the one (A.58) predicts: dL/dt = -lambda2 S^2
    dt = 2e-3
    np.testing.assert_allclose(np.diff(L)[:200] / dt, -3.0e4 * (0.5 * (S[:-1] + S[1:])[:200]) ** 2, rtol=1e-3)


def test_boundary_layer_version_decreases_outside_the_layer():
    """With sat(S/Phi) (4.19) the worst case can raise L only inside the boundary layer |S| < Phi."""
    L, S = _simulate_lyapunov(phi_bl=0.1, duration=10.0)
    dL = np.diff(L)
    out = np.minimum(np.abs(S[:-1]), np.abs(S[1:])) > 0.1
    assert out.sum() > 50 and np.all(dL[out] <= 1e-9 * L[0])
    assert L[-1] < L[0] and abs(S[-1]) < abs(S[0])


def test_update_matches_the_equations_and_adapts_by_4_18():
    c = AdaptiveSlidingModeController(TUNED_GAINS)
    th0 = c.theta_hat
    args = dict(s=100.3, v=19.5, s_d=100.0, v_d=20.0, a_d=0.4, grade=0.01)
    t_a = c.update(**args, dt=0.02)
    g = TUNED_GAINS
    S = sliding_variable(100.3, 19.5, 100.0, 20.0, g.lambda1)
    w = regressor(19.5, 20.0, 0.4, 0.01, g.lambda1, 2.0)
    assert S == pytest.approx(-0.5 + 2.0 * 0.3)
    assert t_a == pytest.approx(asmc_torque(th0, w, S, UncertaintyBounds().disturbance_bound(19.5), g.lambda2, 0.1))
    np.testing.assert_allclose(c.theta_hat, th0 + 0.02 * np.asarray(adaptation_rate(S, g.gamma, w)))


def test_anti_windup_freezes_adaptation_only_against_the_limit():
    # truck too slow (S < 0) while the engine is at its maximum: adaptation would wind up
    slow = dict(s=0.0, v=18.0, s_d=1.0, v_d=20.0, a_d=1.0, grade=0.0, dt=0.02)
    c = AdaptiveSlidingModeController()
    th0 = c.theta_hat
    c.update(**slow, axle_torque_limits=(-40000.0, 5000.0))
    assert c.last.saturation == 1 and not c.last.adapted and np.array_equal(c.theta_hat, th0)
    c.update(**slow, saturated=True)
    assert np.array_equal(c.theta_hat, th0)
    c.update(**slow, saturated=-1)              # saturated at the other end: adapting pulls back inside
    assert not np.array_equal(c.theta_hat, th0)
    off = AdaptiveSlidingModeController(anti_windup=False)
    off.update(**slow, axle_torque_limits=(-40000.0, 5000.0))
    assert not np.array_equal(off.theta_hat, th0)
    # the command is clipped to the limits when they are given
    assert c.update(**slow, axle_torque_limits=(-40000.0, 5000.0)) == 5000.0


def test_state_is_serialisable_and_resettable():
    c = AdaptiveSlidingModeController(TUNED_GAINS)
    for k in range(50):
        c.update(0.1 * k, 20.0, 0.0, 20.5, 0.2, 0.005, 0.02)
    state = json.loads(json.dumps(c.state_dict()))
    d = AdaptiveSlidingModeController(TUNED_GAINS)
    d.load_state_dict(state)
    np.testing.assert_array_equal(d.theta_hat, c.theta_hat)
    assert d.update(1.0, 20.0, 0.5, 20.2, 0.1, 0.0, 0.02) == c.update(1.0, 20.0, 0.5, 20.2, 0.1, 0.0, 0.02)
    c.reset()
    np.testing.assert_array_equal(c.theta_hat, PAPER_ESTIMATE.theta())
    with pytest.raises(ValueError, match="theta_hat"):
        d.load_state_dict({"theta_hat": [1.0, 2.0]})


def test_non_finite_input_is_rejected_without_poisoning_the_estimate():
    c = AdaptiveSlidingModeController()
    th0 = c.theta_hat
    with pytest.raises(ValueError, match="non-finite"):
        c.update(0.0, 20.0, float("nan"), 20.0, 0.0, 0.0, 0.02)
    np.testing.assert_array_equal(c.theta_hat, th0)
    # numpy scalars are fine and give plain floats
    out = c.update(*np.array([1.0, 20.0, 0.0, 20.0, 0.1, 0.01]), np.float64(0.02), saturated=np.int64(-1))
    assert type(out) is float and c.last.saturation == -1


def test_gains_are_validated():
    with pytest.raises(ValueError, match="asmc.lambda2"):
        AsmcGains(lambda2=-1.0)
    with pytest.raises(ValueError, match="asmc.gamma"):
        AsmcGains(gamma=(1.0, 2.0, 3.0))
    with pytest.raises(ValueError, match="bounds.v_w_bar"):
        UncertaintyBounds(v_w_low=3.0, v_w_bar=1.0)


def test_asmc_tracks_with_the_truck_plant_despite_wrong_estimates():
    """Discrete ASMC at 50 Hz on the real plant (4.2) with varying headwind: the error shrinks to centimetres."""
    c = AdaptiveSlidingModeController(TUNED_GAINS)
    dt, sub = 0.02, 4
    s, v, gear = 0.5, 14.0, 9
    errs = []
    for k in range(4000):
        t = k * dt
        s_d, v_d, a_d = 15.0 * t + 10 * (1 - math.cos(0.2 * t)), 15.0 + 2 * math.sin(0.2 * t), 0.4 * math.cos(0.2 * t)
        errs.append(s - s_d)
        wind = 2.0 + 0.9 * math.sin(0.05 * t)
        lim = axle_torque_range(P, gear, v)
        t_e, fb = allocate_axle_torque(P, c.update(s, v, s_d, v_d, a_d, 0.005, dt, axle_torque_limits=lim), gear, v)
        for _ in range(sub):
            a = truck_acceleration(P, v, t_e, gear, fb, wind, 0.005)
            s, v = s + dt / sub * v, v + dt / sub * a
    errs = np.abs(errs)
    assert errs[0] == 0.5 and errs[-1000:].max() < 0.03
