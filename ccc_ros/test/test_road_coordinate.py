"""GNSS -> along-road coordinate on synthetic roads with known answers (circle, laps, straight, jumps, stops)."""
import math

import numpy as np
import pytest

from ccc_ros.road import AlongRoadTracker, LocalFrame, Trail
from ccc_ros.road.coordinate import arc_from_chord, ecef_to_geodetic, geodetic_to_ecef

R = 143.4
FRAME = LocalFrame(46.8937, 16.8425)          # ZalaZONE


def circle(s, r=R):
    th = np.asarray(s) / r
    return r * np.cos(th), r * np.sin(th)


def run(gap, v=8.0, T=60.0, r=R, dt=0.1, sender_start=0.0, tracker=None, latlon=True, jitter=0.0, seed=0):
    """Ego at s = v t, sender at s = v t + gap, on a circle; returns the tracker and the last estimate."""
    tr = tracker or AlongRoadTracker(FRAME)
    rng = np.random.default_rng(seed)
    est = None
    for k in range(int(round(T / dt)) + 1):
        t = k * dt
        for sid, s in ((None, v * t), (1, v * t + gap)):
            e, n = circle(s, r)
            e, n = e + jitter * rng.standard_normal(), n + jitter * rng.standard_normal()
            if sid is None:
                if latlon:
                    la, lo, _ = FRAME.to_geodetic(e, n)
                    tr.update_ego(t, float(la), float(lo), v)
                else:
                    tr.update_ego_enu(t, e, n, v)
            elif t >= sender_start:
                if latlon:
                    la, lo, _ = FRAME.to_geodetic(e, n)
                    tr.update_sender(sid, t, float(la), float(lo), v)
                else:
                    tr.update_sender_enu(sid, t, e, n, v)
        est = tr.estimate(1, t)
    return tr, est


def test_geodesy_round_trip_and_scale():
    la, lo, h = 46.8937, 16.8425, 245.0
    x, y, z = geodetic_to_ecef(la, lo, h)
    la2, lo2, h2 = ecef_to_geodetic(x, y, z)
    assert abs(la2 - la) < 1e-9 and abs(lo2 - lo) < 1e-9 and abs(h2 - h) < 1e-3
    e, n, u = FRAME.to_enu(46.8937 + 0.001, 16.8425)
    assert abs(e) < 1e-6 and n == pytest.approx(111.19, abs=0.05)   # 1 mdeg of latitude at 46.9 N
    la3, lo3, _ = FRAME.to_geodetic(123.4, -56.7)
    e3, n3, _ = FRAME.to_enu(la3, lo3)
    assert abs(e3 - 123.4) < 1e-6 and abs(n3 + 56.7) < 1e-6
    with pytest.raises(ValueError):
        LocalFrame(91.0, 0.0)


@pytest.mark.parametrize("gap", [15.0, 40.0, 120.0])
def test_circle_gap_is_the_arc_not_the_chord(gap):
    tr, est = run(gap, T=40.0)
    chord = 2 * R * math.sin(gap / (2 * R))
    assert est.method == "sender-trail"
    assert est.gap == pytest.approx(gap, abs=0.02 + 2e-4 * gap)
    assert abs(est.gap - gap) < 0.2 * (gap - chord)        # much closer to the arc than the chord is


def test_many_laps_pick_the_current_passage():
    # 4 laps of a ~900 m circle: the sender's trail passes the ego's position every lap; the newest passage wins
    tr, est = run(30.0, v=15.0, T=4 * 2 * math.pi * R / 15.0, latlon=False)
    assert est.method == "sender-trail" and est.gap == pytest.approx(30.0, abs=0.05)


def test_sender_behind_is_negative():
    tr, est = run(-25.0, T=30.0)
    assert est.method == "ego-trail" and est.gap == pytest.approx(-25.0, abs=0.05)


def test_first_samples_use_the_arc_fallback_exact_on_a_circle():
    tr, est = run(40.0, T=0.5, latlon=False)   # the sender's trail is 4 m long: cannot reach back to the ego
    assert est.method == "arc" and est.gap == pytest.approx(40.0, abs=0.05)
    assert arc_from_chord(2 * R * math.sin(40 / (2 * R)), R) == pytest.approx(40.0)


def test_chain_through_a_vehicle_in_between():
    tr = AlongRoadTracker(FRAME)
    v, dt = 8.0, 0.1
    for k in range(300):
        t = k * dt
        for sid, s in ((None, v * t), (2, v * t + 20.0), (1, v * t + 45.0)):
            e, n = circle(s)
            if sid is None:
                tr.update_ego_enu(t, e, n, v)
            elif sid == 2 or t >= 26.5:   # vehicle 1 only heard from t = 26.5 s: its 27 m trail misses the ego
                tr.update_sender_enu(sid, t, e, n, v)
    est = tr.estimate(1)
    assert est.method == "chain" and est.gap == pytest.approx(45.0, abs=0.05)
    assert tr.estimate(2).method == "sender-trail"


def test_straight_road_and_time_alignment():
    tr = AlongRoadTracker(FRAME)
    for k in range(100):
        t = k * 0.1
        tr.update_ego_enu(t, 10.0 * t, 0.0, 10.0)
        if k <= 96:       # the sender's last 3 messages are lost: its last fix is 0.3 s old
            tr.update_sender_enu("x", t, 10.0 * t + 30.0, 0.5, 10.0)
    est = tr.estimate("x")
    assert est.gap == pytest.approx(30.0, abs=1e-6) and est.lateral == pytest.approx(0.5)
    assert tr.estimate("nobody").method == "none" and math.isnan(tr.gap("nobody"))


def test_opposite_direction_trail_is_not_used():
    # a hairpin: the sender drove south along x=3 to n=0, turned, and is coming back north along x=0; its newest
    # fixes pass 3 m beside the (southbound) ego, but in the opposite direction
    tr = AlongRoadTracker(None, lateral_tol=4.0)
    for k in range(161):
        t = k * 0.1
        if k < 100:
            tr.update_sender_enu(1, t, 3.0, 100.0 - 1.0 * k, 10.0)
        else:
            tr.update_sender_enu(1, t, 0.0, 1.0 * (k - 100), 10.0)
            tr.update_ego_enu(t, 3.0, 50.0 + 0.5 * (160 - k), 5.0)
    est = tr.estimate(1)
    # the sender passed the ego's spot (n=50) southbound, drove 50 m to the turn and 60 m back: 110 m ahead
    assert est.method == "sender-trail" and est.gap == pytest.approx(110.0, abs=3.5)


def test_gnss_jump_does_not_add_length():
    # the sender's fix jumps 5 m sideways for 1 s (an RTK fix loss), then comes back
    res = {}
    for param in ("hybrid", "geometry", "speed"):
        tr = AlongRoadTracker(FRAME, param=param)
        v = 8.0
        for k in range(400):
            t = k * 0.1
            e, n = circle(v * t)
            tr.update_ego_enu(t, e, n, v)
            e, n = circle(v * t + 30.0)
            if 370 <= k < 380:      # inside the stretch between the ego and the sender
                e, n = e + 5.0, n
            tr.update_sender_enu(1, t, e, n, v)
        res[param] = tr.estimate(1).gap
    assert res["hybrid"] == pytest.approx(30.0, abs=0.1) and res["speed"] == pytest.approx(30.0, abs=0.1)
    assert res["geometry"] > 30.0 + 4.0      # the polyline length counts the jump out and back


def _stop_profile(t):
    """8 m/s, brake at 2 m/s^2 from t=20 s to a stop at 24 s, stand until 124 s, accelerate at 2 m/s^2 to 8 m/s."""
    if t < 20.0:
        return 8.0 * t, 8.0
    if t < 24.0:
        d = t - 20.0
        return 160.0 + 8.0 * d - d * d, 8.0 - 2.0 * d
    if t < 124.0:
        return 176.0, 0.0
    if t < 128.0:
        d = t - 124.0
        return 176.0 + d * d, 2.0 * d
    return 192.0 + 8.0 * (t - 128.0), 8.0


def test_stop_with_jitter_does_not_drift():
    rng = np.random.default_rng(1)
    tr = AlongRoadTracker(FRAME)
    for k in range(1500):        # drive, stop for 100 s with 2 cm GNSS jitter and 0.03 m/s Doppler noise, drive on
        t = k * 0.1
        s, v = _stop_profile(t)
        for sid, off in ((None, 0.0), (1, 25.0)):
            e, n = circle(s + off)
            e, n = e + 0.02 * rng.standard_normal(), n + 0.02 * rng.standard_normal()
            vm = v if v > 0 else abs(0.03 * rng.standard_normal())
            if sid is None:
                tr.update_ego_enu(t, e, n, vm)
            else:
                tr.update_sender_enu(1, t, e, n, vm)
        if k == 1100:
            assert tr.estimate(1).gap == pytest.approx(25.0, abs=0.1)
    assert tr.estimate(1).gap == pytest.approx(25.0, abs=0.1)
    assert tr.ego_odometer == pytest.approx(_stop_profile(149.9)[0], abs=0.3)


def test_trail_memory_is_bounded_and_bad_param():
    tr = Trail(min_spacing=1.0, max_length=200.0)
    for k in range(20000):
        tr.add(k * 0.1, 1.0 * k, 0.0, 10.0)
    assert len(tr) < 1200 and tr.head_s == pytest.approx(19999.0)
    with pytest.raises(ValueError):
        Trail(param="gps")
    tr.add(1e6, float("nan"), 0.0)        # a fix without position is ignored
    assert tr.head_s == pytest.approx(19999.0)


def test_outage_of_the_ego_and_of_the_sender():
    # 6 s without fixes of the ego, later 6 s without the sender (a logger / radio dropout) on the circle
    tr = AlongRoadTracker(FRAME)
    v = 10.0
    for k in range(600):
        t = k * 0.1
        e, n = circle(v * t)
        if not 200 <= k < 260:
            tr.update_ego_enu(t, e, n, v)
        e, n = circle(v * t + 35.0)
        if not 400 <= k < 460:
            tr.update_sender_enu(1, t, e, n, v)
        if k in (262, 300, 462, 500):
            est = tr.estimate(1, t)
            assert est.gap == pytest.approx(35.0, abs=0.5), (k, est)
    # the sender's odometer across its outage is the speed times the time, not the (shorter) chord
    assert tr.senders[1].head_s == pytest.approx(v * 59.9, abs=0.5)


def test_ego_gnss_jump_is_dead_reckoned():
    # the ego's fix jumps 8 m sideways for 1 s: it is off every trail, so the last good gap is carried on by the
    # odometers (which ride through the jump on the speed)
    tr = AlongRoadTracker(FRAME)
    v = 8.0
    seen = set()
    for k in range(400):
        t = k * 0.1
        e, n = circle(v * t)
        if 300 <= k < 310:
            e, n = e * (1 + 8.0 / R), n * (1 + 8.0 / R)
        tr.update_ego_enu(t, e, n, v)
        e, n = circle(v * t + 30.0)
        tr.update_sender_enu(1, t, e, n, v)
        if k >= 100:
            est = tr.estimate(1, t)
            seen.add(est.method)
            # during the jump the displaced fixes still add ~5 % per step to the ego's odometer: <= 0.5 m here
            assert est.gap == pytest.approx(30.0, abs=0.5), (k, est)
    assert "dead-reckoning" in seen
    tr2 = AlongRoadTracker(FRAME, dead_reckoning=0.0)
    tr2.update_ego_enu(0.0, 0.0, 0.0, 1.0)
    assert tr2.estimate(1).method == "none"
