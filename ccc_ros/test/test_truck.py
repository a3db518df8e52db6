"""Truck powertrain (4.2), engine limits, torque allocation and the shift map (Fig. 4.2a)."""
import math

import numpy as np
import pytest

from ccc_ros.models.truck import (RPM, ShiftMap, TruckParams, TruckParamsError, TruckPlant, allocate_axle_torque,
                                  axle_torque_range, demand_fraction, engine_speed, engine_torque_limits,
                                  theta_from_physical, truck_acceleration)

P = TruckParams()


def test_appendix_b_values():
    assert (P.mass, P.drag, P.wheel_radius, P.rolling_resistance, P.engine_inertia, P.g) == \
        (15876.0, 3.8448, 0.504, 0.006, 5.0, 9.81)
    assert P.max_engine_torque == 2314.3 and P.final_drive == 3.73
    assert P.gear_ratios == (12.94, 9.29, 6.75, 4.90, 3.62, 2.64, 1.90, 1.38, 1.00, 0.74)
    assert P.effective_mass == pytest.approx(15876 + 5 / 0.504 ** 2)
    # (4.4): theta = [m_eff R, m g R, r m g R, k R]
    np.testing.assert_allclose(P.theta(), [(15876 + 5 / 0.504 ** 2) * 0.504, 15876 * 9.81 * 0.504,
                                           0.006 * 15876 * 9.81 * 0.504, 3.8448 * 0.504])
    np.testing.assert_allclose(theta_from_physical(30000, 7.7, 0.01, 0.6), [18008.333333, 176580.0, 1765.8, 4.62])


@pytest.mark.parametrize("field,value,match", [
    ("mass", -1.0, "truck.mass: -1.0"), ("drag", float("nan"), "truck.drag"),
    ("min_engine_torque", 10.0, "truck.min_engine_torque: 10.0"), ("max_brake_force", -5.0, "truck.max_brake_force"),
    ("gear_ratios", (3.0, 4.0), "truck.gear_ratios"), ("gear_ratios", (), "truck.gear_ratios"),
    ("max_engine_speed", 10.0, "truck.max_engine_speed: 10.0"), ("shift_time", "x", "truck.shift_time")])
def test_params_are_validated_by_name(field, value, match):
    with pytest.raises(TruckParamsError, match=match.replace("(", r"\(")):
        TruckParams(**{field: value})


def test_from_dict_rejects_unknown_keys():
    assert TruckParams.from_dict({"mass": 20000.0}).mass == 20000.0
    with pytest.raises(TruckParamsError, match="truck.masss: unknown"):
        TruckParams.from_dict({"masss": 1.0})


def test_gear_is_checked():
    with pytest.raises(TruckParamsError, match="gear: 11"):
        engine_speed(P, 10.0, 11)
    with pytest.raises(TruckParamsError, match="gear: 0"):
        P.eta(0)


def test_engine_speed_follows_gear_ratio():
    # omega_e = gear ratio x final drive x v / R
    assert engine_speed(P, 20.0, 10) == pytest.approx(0.74 * 3.73 * 20 / 0.504)
    assert engine_speed(P, 20.0, 10) / RPM == pytest.approx(1045.9, abs=0.1)
    assert engine_speed(P, 2.0, 1) / RPM == pytest.approx(1829.1, abs=0.1)
    for g in range(1, 10):
        assert engine_speed(P, 15.0, g) / engine_speed(P, 15.0, g + 1) == pytest.approx(
            P.gear_ratios[g - 1] / P.gear_ratios[g])
    assert engine_speed(P, 0.0, 3) == 0.0 and engine_speed(P, -1.0, 3) == 0.0


def test_engine_torque_limits():
    assert engine_torque_limits(P, 1200 * RPM) == (-500.0, 2314.3)
    assert engine_torque_limits(P, 2200 * RPM) == (-500.0, 0.0)        # governed: no drive above 2100 rpm
    lo, hi = engine_torque_limits(P, 300 * RPM)                          # below idle the engine brake fades
    assert lo == pytest.approx(-250.0) and hi == 2314.3
    assert engine_torque_limits(P, 0.0) == (0.0, 2314.3)


def test_steady_state_torque_balance():
    """At constant speed the engine torque balances grade, rolling resistance and drag exactly (4.2)."""
    v, wind, phi, gear = 25.0, 0.0, 0.0, 10
    force = 0.006 * 15876 * 9.81 + 3.8448 * 25 ** 2      # 934.5 N rolling + 2403.0 N drag
    assert force == pytest.approx(3337.5, abs=0.1)
    t_e = force * 0.504 / (0.74 * 3.73)
    assert t_e == pytest.approx(609.4, abs=0.1)
    assert truck_acceleration(P, v, t_e, gear, 0.0, wind, phi) == pytest.approx(0.0, abs=1e-12)
    # uphill 1 deg with 2 m/s headwind at 20 m/s in 9th gear
    v, wind, phi, gear = 20.0, 2.0, math.radians(1.0), 9
    th = P.theta()
    t_a = th[1] * math.sin(phi) + th[2] * math.cos(phi) + th[3] * (v + wind) ** 2
    assert truck_acceleration(P, v, t_a / P.eta(gear), gear, 0.0, wind, phi) == pytest.approx(0.0, abs=1e-12)
    # an extra 1000 N at the wheels accelerates the effective mass m + J/R^2
    extra = 1000.0 * 0.504 / P.eta(gear)
    assert truck_acceleration(P, v, t_a / P.eta(gear) + extra, gear, 0.0, wind, phi) == pytest.approx(
        1000.0 / (15876 + 5 / 0.504 ** 2))


def test_brakes_oppose_motion_and_truck_does_not_roll_back():
    a0 = truck_acceleration(P, 10.0, 0.0, 6, 0.0, 0.0, 0.0)
    a1 = truck_acceleration(P, 10.0, 0.0, 6, 20000.0, 0.0, 0.0)
    assert a1 - a0 == pytest.approx(-20000.0 / P.effective_mass)
    assert truck_acceleration(P, 10.0, 0.0, 6, 1e9, 0.0, 0.0) == pytest.approx(
        a0 - P.max_brake_force / P.effective_mass)                    # service brakes bounded
    # stopped on a 3 % uphill with no torque: held, not rolling backwards
    assert truck_acceleration(P, 0.0, 0.0, 1, 0.0, 0.0, math.atan(0.03)) == 0.0
    assert truck_acceleration(P, 0.0, 0.0, 1, 5e4, 0.0, 0.0) == 0.0
    # but it does pull away when the engine gives torque
    assert truck_acceleration(P, 0.0, 1000.0, 1, 0.0, 0.0, 0.0) > 0.0
    # commanded torque beyond the limits is clipped by the engine
    assert truck_acceleration(P, 10.0, 1e6, 6, 0.0, 0.0, 0.0) == truck_acceleration(P, 10.0, 2314.3, 6, 0.0, 0.0, 0.0)


def test_allocation_engine_first_then_brakes():
    gear, v = 8, 15.0
    eta = P.eta(gear)
    t_e, fb = allocate_axle_torque(P, 5000.0, gear, v)
    assert (t_e, fb) == (pytest.approx(5000.0 / eta), 0.0)
    t_e, fb = allocate_axle_torque(P, -300.0 * eta, gear, v)           # within engine braking
    assert (t_e, fb) == (pytest.approx(-300.0), 0.0)
    t_e, fb = allocate_axle_torque(P, -20000.0, gear, v)               # beyond: the rest to the brakes
    assert t_e == -500.0 and fb == pytest.approx((20000.0 - 500.0 * eta) / 0.504)
    assert eta * t_e - fb * 0.504 == pytest.approx(-20000.0)
    t_e, fb = allocate_axle_torque(P, -1e7, gear, v)                   # brakes bounded
    assert fb == P.max_brake_force
    t_e, fb = allocate_axle_torque(P, 1e6, gear, v)                    # drive bounded by the engine
    assert (t_e, fb) == (2314.3, 0.0)
    lo, hi = axle_torque_range(P, gear, v)
    assert lo == pytest.approx(-500.0 * eta - 80000.0 * 0.504) and hi == pytest.approx(2314.3 * eta)
    assert demand_fraction(P, hi / 2, gear) == pytest.approx(0.5) and demand_fraction(P, -1.0, gear) == 0.0


def test_shift_curves_have_hysteresis():
    sm = ShiftMap()
    d = np.linspace(0, 1, 11)
    up, down = sm.curves(d)
    assert up.shape == (9, 11)
    assert np.all(up > down)                          # up-shift g->g+1 above down-shift g+1->g
    assert np.all(np.diff(up, axis=0) > 0) and np.all(np.diff(down, axis=0) > 0)
    assert np.all(np.diff(up, axis=1) > 0)            # more demand, later up-shift
    # after an up-shift at the curve, the engine lands at least 15 % above the down-shift curve
    for g in range(1, 10):
        for x in d:
            v = sm.up_speed(x) * P.wheel_radius / P.eta(g)
            assert engine_speed(P, v, g + 1) >= 1.15 * sm.down_speed(x) - 1e-9


def test_shift_map_validates():
    with pytest.raises(TruckParamsError, match="shift_map"):
        ShiftMap(up_lo_rpm=700.0)
    with pytest.raises(TruckParamsError, match="shift_map.min_dwell: -1"):
        ShiftMap(min_dwell=-1)
    with pytest.raises(TruckParamsError, match="margin"):
        ShiftMap(down_hi_rpm=1400.0)


def test_full_throttle_run_up_goes_through_the_gears_once():
    sm = ShiftMap()
    gear, gears = 1, []
    for k, v in enumerate(np.linspace(0.0, 30.0, 3000)):       # 0 -> 30 m/s in 60 s at 50 Hz
        gear = sm.select(gear, v, 1.0, k * 0.02)
        gears.append(gear)
        assert engine_speed(P, v, gear) <= P.max_engine_speed
    assert np.all(np.diff(gears) >= 0) and gears[-1] == 10
    # constant speed and demand: the gear settles and stays
    g = sm.select(gears[-1], 18.0, 0.4, 100.0)
    assert all(sm.select(g, 18.0, 0.4, 100.0 + 0.02 * k) == g for k in range(1, 500))


def test_shift_map_never_reverses_within_two_seconds_on_a_demanding_profile():
    """Stop-and-go speed with a demand fraction that jumps between 0 and 1: no up-down hunting."""
    rng = np.random.default_rng(3)
    sm = ShiftMap()
    dt, n = 0.02, 15000                                           # 300 s at 50 Hz
    t = np.arange(n) * dt
    v = np.clip(10 + 10 * np.sin(0.15 * t) + 4 * np.sin(0.9 * t), 0.0, None)
    demand = np.repeat(rng.uniform(0, 1, size=n // 10 + 1) > 0.5, 10)[:n].astype(float)
    gear, shifts = sm.initial_gear(v[0]), []
    for k in range(n):
        new = sm.select(gear, v[k], demand[k], t[k])
        if new != gear:
            shifts.append((t[k], np.sign(new - gear)))
        gear = new
    assert len(shifts) > 20
    for (t0, d0), (t1, d1) in zip(shifts, shifts[1:]):
        assert t1 - t0 >= sm.min_dwell - 1e-9 or (d0 == d1)
        if d0 != d1:
            assert t1 - t0 >= 2.0
    state = sm.state_dict()
    sm2 = ShiftMap()
    sm2.load_state_dict(state)
    assert sm2.select(gear, 12.0, 0.5, t[-1] + 0.5) == sm.select(gear, 12.0, 0.5, t[-1] + 0.5)


def test_plant_interrupts_torque_during_a_shift():
    plant = TruckPlant(TruckParams(shift_time=0.5), gear=5)
    a_drive = plant.acceleration(0.0, 8.0, 1500.0, 5, 0.0, 0.0, 0.0)
    a_shift = plant.acceleration(1.0, 8.0, 1500.0, 6, 0.0, 0.0, 0.0)
    assert a_shift == truck_acceleration(P, 8.0, 0.0, 6, 0.0, 0.0, 0.0) < a_drive
    assert plant.acceleration(1.6, 8.0, 1500.0, 6, 0.0, 0.0, 0.0) == truck_acceleration(P, 8.0, 1500.0, 6, 0.0, 0.0, 0.0)
    instant = TruckPlant(P, gear=5)
    assert instant.acceleration(1.0, 8.0, 1500.0, 6, 0.0, 0.0, 0.0) == truck_acceleration(P, 8.0, 1500.0, 6, 0.0, 0.0, 0.0)


def test_forced_upshift_after_a_kickdown_waits_two_seconds_but_not_the_full_lockout():
    """Kick-down, then full-throttle acceleration: the engine reaches the top of the map before the 3 s
    reverse lockout ends; the up-shift comes as soon as 2 s have passed, before the governor cuts torque."""
    sm = ShiftMap()
    gear = sm.select(10, 12.4, 0.0, 0.0)           # cruising low in 8th/9th
    gear = sm.select(gear, 12.4, 1.0, 5.0)         # kick-down at full demand
    assert sm.last_direction == -1
    t_kick, v = 5.0, 12.4
    t = t_kick
    while True:
        t += 0.02
        v += 0.02 * 1.5
        new = sm.select(gear, v, 1.0, t)
        if new != gear:
            break
        assert engine_speed(P, v, gear) <= P.max_engine_speed
    assert new > gear and 2.0 - 1e-9 <= t - t_kick < sm.reverse_lockout   # dwell times to the nanosecond


@pytest.mark.parametrize("v, expected", [(12.0, 1.95), (17.0, 1.36), (25.0, 0.87)])
def test_acceleration_envelope_is_full_torque_in_the_lowest_gear_under_the_governor(v, expected):
    # flat road, still air: the 15.9 t truck's best acceleration (TruckAccelBound's docstring figures), and the
    # same from (4.2) worked by hand: the lowest gear whose engine speed eta v / R stays at or below 2100 rpm
    from ccc_ros.models.truck import acceleration_envelope
    p = TruckParams()
    lo, hi = acceleration_envelope(p, v)
    assert hi == pytest.approx(expected, abs=0.005)
    eta = next(r * p.final_drive for r in p.gear_ratios if r * p.final_drive * v / p.wheel_radius <= 2100 * RPM)
    m_eff = p.mass + p.engine_inertia / p.wheel_radius ** 2
    by_hand = (eta * p.max_engine_torque / p.wheel_radius - p.rolling_resistance * p.mass * p.g - p.drag * v * v) / m_eff
    assert hi == pytest.approx(by_hand, rel=1e-12)
    # braking: 80 kN of service brakes plus the strongest engine brake, about 5.5 m/s^2 on 15.9 t
    assert -5.7 < lo < -5.4


def test_the_planners_bound_holds_a_gear_only_when_asked_and_then_plans_less():
    # at 25 m/s the gear the shift map may hold at full demand is a higher one than the best: less force
    from ccc_ros.planning.planner import TruckAccelBound
    best, held = TruckAccelBound()(25.0), TruckAccelBound(hold_gear=True)(25.0)
    assert best[1] == pytest.approx(0.53, abs=0.005)     # the docstring's 0.9 x the envelope on +1.3 deg, 4 m/s wind
    assert held[1] < best[1] - 0.1
    assert held[0] == best[0]                             # braking is planned on a flat road either way
