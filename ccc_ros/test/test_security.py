"""BSM validation and signatures (no ROS)."""
import math
from dataclasses import replace

import pytest
from cryptography.hazmat.primitives import serialization

from ccc_ros.j2735 import RADIUS_STRAIGHT_M, PathHistoryPoint
from ccc_ros.security.signing import BsmVerifier, CertificateAuthority, bsm_payload
from ccc_ros.security.validation import BsmFields, BsmValidator, RadarValidator

GOOD = BsmFields(temporary_id=2, msg_count=10, sec_mark=1000, generation_time=1.0, received=1.1, latitude=42.0,
                 longitude=-83.0, speed=20.0, heading=90.0, accel_long=0.0, length=4.5, width=1.8,
                 road_position=100.0)


def stream(n=5, **kw):
    return [replace(GOOD, msg_count=(10 + k) % 128, generation_time=1.0 + 0.1 * k, received=1.1 + 0.1 * k,
                    road_position=100.0 + 2.0 * k, **kw) for k in range(n)]


def test_a_plausible_stream_is_accepted():
    v = BsmValidator()
    assert [v.check(b) for b in stream()] == [None] * 5 and v.accepted == 5


@pytest.mark.parametrize("change, reason", [
    ({"speed": math.inf}, "non_finite_speed"), ({"speed": 90.0}, "speed_range"),
    ({"accel_long": -math.inf}, "non_finite_accel_long"), ({"length": math.nan}, "non_finite_length"),
    ({"accel_long": -30.0}, "accel_range"), ({"length": 0.0}, "length_range"), ({"heading": 400.0}, "heading_range"),
    ({"msg_count": 200}, "msg_count_range"), ({"generation_time": 5.0}, "from_the_future"),
    ({"received": 9.0}, "too_old"), ({"latitude": 123.0}, "position_range"),
    ({"road_position": math.inf}, "non_finite_road_position"),
])
def test_each_implausible_field_is_rejected_by_name(change, reason):
    v = BsmValidator()
    assert v.check(replace(GOOD, **change)) == reason and v.rejected[reason] == 1


def test_j2735_unavailable_is_accepted_and_infinity_is_not():
    """NaN is J2735's "unavailable" (speed 8191, heading 28800, acceleration 2001): a road-experiment import
    without GNSS (latitude, longitude and heading NaN) and a sender whose speed, heading or acceleration is
    unavailable next to a fix pass the gate; an infinite value never does."""
    no_fix = stream(3, latitude=math.nan, longitude=math.nan, heading=math.nan)
    v = BsmValidator()
    assert [v.check(b) for b in no_fix] == [None] * 3
    unavailable = stream(3, speed=math.nan, heading=math.nan, accel_long=math.nan)
    v = BsmValidator()
    assert [v.check(b) for b in unavailable] == [None] * 3 and v.accepted == 3 and not v.rejected
    assert v.check(replace(GOOD, heading=math.inf, latitude=math.nan, longitude=math.nan)) == "non_finite_heading"
    assert v.check(replace(GOOD, speed=-math.inf)) == "non_finite_speed"


def test_stream_checks_duplicates_jumps_and_counts():
    v = BsmValidator()
    s = stream(3)
    for b in s:
        v.check(b)
    assert v.check(s[-1]) == "duplicate"
    nxt = replace(s[-1], msg_count=13, generation_time=1.3, received=1.35, road_position=106.0 + 40.0)
    assert v.check(nxt) == "position_jump"
    assert v.check(replace(nxt, road_position=106.0, msg_count=20)) == "msg_count_discontinuity"
    assert v.check(replace(nxt, road_position=106.0)) is None     # the genuine next one still passes
    # a lost packet (two periods) is not a discontinuity
    assert v.check(replace(nxt, msg_count=15, generation_time=1.5, received=1.5, road_position=110.0)) is None


def test_radar_validation():
    r = RadarValidator()
    assert r.check(0.0, 20.0, -1.0, True) is None
    assert r.check(0.1, math.nan, 0.0, True) == "non_finite_value"
    assert r.check(0.1, math.nan, math.nan, False) is None         # an honest "no target"
    assert r.check(0.05, 20.0, 0.0, True) == "out_of_order"
    assert r.check(0.2, 20.0, 150.0, True) == "range_rate_range"


def test_signatures_chain_validity_and_forgery():
    ca = CertificateAuthority(valid_until_s=100.0)
    anchor = ca.certificate.public_bytes(serialization.Encoding.PEM)
    verifier = BsmVerifier(anchor)
    cred = ca.issue("vehicle 1")
    payload = bsm_payload(2, 10, 1000, 1_000_000_000, 42.0, -83.0, 0.0, 20.0, 90.0, 0.0, 0.0, 4.5, 1.8, 0, 100.0)
    sig = cred.sign(payload)
    assert verifier.verify(payload, sig, cred.certificate_der, 1.0) is None
    assert verifier.verify(payload, b"", b"", 1.0) == "unsigned"
    tampered = bsm_payload(2, 10, 1000, 1_000_000_000, 42.0, -83.0, 0.0, 5.0, 90.0, -8.0, 0.0, 4.5, 1.8, 15,
                           100.0)
    assert verifier.verify(tampered, sig, cred.certificate_der, 1.0) == "bad_signature"
    # the fields beyond the core are signed too: a forged brake boost or path history fails
    full = dict(brake_boost=1, path_history=[PathHistoryPoint(0.0, -1e-4, 0.0, 0.5, 20.0, 90.0)],
                path_history_count=1, radius_of_curvature=RADIUS_STRAIGHT_M)
    core = (2, 10, 1000, 1_000_000_000, 42.0, -83.0, 0.0, 20.0, 90.0, 0.0, 0.0, 4.5, 1.8, 0, 100.0)
    sig_full = cred.sign(bsm_payload(*core, **full))
    assert verifier.verify(bsm_payload(*core, **full), sig_full, cred.certificate_der, 1.0) is None
    assert bsm_payload(*core) != bsm_payload(*core, **full)
    for forged in (dict(full, brake_boost=2),
                   dict(full, path_history=[PathHistoryPoint(0.0, -2e-4, 0.0, 0.5, 20.0, 90.0)]),
                   dict(full, path_history=[]), dict(full, radius_of_curvature=50.0)):
        assert verifier.verify(bsm_payload(*core, **forged), sig_full, cred.certificate_der, 1.0) == "bad_signature"
    with pytest.raises(TypeError, match="no BSM field brake_boosts"):
        bsm_payload(*core, brake_boosts=2)
    rogue = CertificateAuthority(name="ccc test CA").issue("vehicle 1")      # same names, other key: not trusted
    assert verifier.verify(payload, rogue.sign(payload), rogue.certificate_der, 1.0) == "untrusted_issuer"
    assert verifier.verify(payload, sig, cred.certificate_der, 500.0) == "certificate_not_valid_at_generation_time"
    assert verifier.verify(payload, sig, b"garbage", 1.0) == "bad_certificate"
