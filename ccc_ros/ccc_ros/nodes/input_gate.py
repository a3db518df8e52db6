"""The gate every received BSM and radar message passes before an algorithm sees it (node-side glue)."""
from __future__ import annotations

from pathlib import Path

from ccc_msgs.msg import BasicSafetyMessage, RadarTrack

from ..security.signing import BsmVerifier, bsm_payload, extension_fields
from ..security.validation import BsmFields, BsmValidator, RadarValidator
from .common import from_time


class InputGate:
    """Signature check (when a trust anchor is given: unsigned messages are then rejected too), then the
    plausibility checks of :mod:`ccc_ros.security.validation`; counts every rejection by reason.

    Args:
        trust_anchor: path of the CA certificate (PEM), or '' to accept unsigned BSMs.
    """

    def __init__(self, trust_anchor: str = "") -> None:
        self.verifier = BsmVerifier(Path(trust_anchor).read_bytes()) if trust_anchor else None
        self.bsm = BsmValidator()
        self.radar = RadarValidator()
        self.auth_rejected: dict[str, int] = {}

    def check(self, msg: BasicSafetyMessage) -> str | None:
        """None if the BSM may be used, else why not."""
        gen = from_time(msg.generation_time)
        if self.verifier is not None:
            gen_ns = msg.generation_time.sec * 1_000_000_000 + msg.generation_time.nanosec
            payload = bsm_payload(msg.temporary_id, msg.msg_count, msg.sec_mark, gen_ns, msg.latitude,
                                  msg.longitude, msg.elevation, msg.speed, msg.heading, msg.accel_long,
                                  msg.yaw_rate, msg.length, msg.width, msg.brake_status, msg.road_position,
                                  **extension_fields(msg))
            reason = self.verifier.verify(payload, bytes(msg.signature), bytes(msg.certificate), gen)
            if reason is not None:
                self.auth_rejected[reason] = self.auth_rejected.get(reason, 0) + 1
                return reason
        return self.bsm.check(BsmFields(msg.temporary_id, msg.msg_count, msg.sec_mark, gen,
                                        from_time(msg.header.stamp), msg.latitude, msg.longitude, msg.speed,
                                        msg.heading, msg.accel_long, msg.length, msg.width, msg.road_position))

    def check_radar(self, msg: RadarTrack) -> str | None:
        """None if the radar message may be used, else why not."""
        return self.radar.check(from_time(msg.header.stamp), msg.range, msg.range_rate, msg.valid)

    def rejected(self) -> dict[str, int]:
        """All rejections so far, by reason (radar reasons prefixed)."""
        out = dict(self.auth_rejected)
        for k, n in self.bsm.rejected.items():
            out[k] = out.get(k, 0) + n
        for k, n in self.radar.rejected.items():
            out[f"radar_{k}"] = n
        return out
