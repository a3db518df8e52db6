"""BSM authentication in the spirit of IEEE 1609.2: ECDSA P-256 signatures and X.509 certificates of a test CA.

The Fast DDS wheels here have no DDS-Security, so authenticity is checked per message in the application.
Each broadcaster holds a P-256 key and a certificate issued by the scenario's test CA; every BSM carries its
signature over the canonical payload (:func:`bsm_payload`) and the sender's certificate (DER). The truck
trusts only the CA certificate (the trust anchor): it checks the certificate chain, the validity window
against the generation time, and the signature. Replays are caught by the validator (duplicates, age).
"""
from __future__ import annotations

import datetime
import hashlib
import math
import struct
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import NameOID

_EPOCH = datetime.datetime(1970, 1, 1, tzinfo=datetime.timezone.utc)
_PAYLOAD = struct.Struct("<IBHqdddddddddBd")
# the rest of part I, then part II's scalars; the path history points follow as a count and 6 doubles each
_EXTENSION = struct.Struct("<dddBddd5BiddBdd")
_POINT = struct.Struct("<6d")
#: the fields after road_position, in message order, and their "unavailable" values (ccc_msgs/BasicSafetyMessage)
EXTENSION_DEFAULTS = {"semi_major_accuracy": math.nan, "semi_minor_accuracy": math.nan,
                      "semi_major_orientation": math.nan, "transmission_state": 7, "steering_wheel_angle": math.nan,
                      "accel_lat": math.nan, "accel_vert": math.nan, "traction_control": 0, "abs_status": 0,
                      "stability_control": 0, "brake_boost": 0, "auxiliary_brakes": 0, "path_history_count": -1,
                      "radius_of_curvature": math.nan, "path_confidence": math.nan, "vehicle_class": 0,
                      "mass": math.nan, "height": math.nan}
_POINT_FIELDS = ("latitude_offset", "longitude_offset", "elevation_offset", "time_offset", "speed", "heading")


def extension_fields(m) -> dict:
    """The keyword arguments of :func:`bsm_payload` beyond the core fields, read from anything with the message's
    attribute names (a ``ccc_msgs/BasicSafetyMessage``, the sim's ``BsmSample``)."""
    out = {name: getattr(m, name) for name in EXTENSION_DEFAULTS}
    out["path_history"] = m.path_history
    return out


def bsm_payload(temporary_id: int, msg_count: int, sec_mark: int, generation_time_ns: int, latitude: float,
                longitude: float, elevation: float, speed: float, heading: float, accel_long: float,
                yaw_rate: float, length: float, width: float, brake_status: int, road_position: float,
                path_history=(), **extension) -> bytes:
    """The signed bytes of a BSM: every field but the certificate and the signature, little endian, fixed layout.

    ``extension``: the part I fields after road_position and part II's scalars by message name
    (:data:`EXTENSION_DEFAULTS`; one left out is signed as "unavailable"); ``path_history``: its points (objects
    with the ``ccc_msgs/PathHistoryPoint`` attribute names), newest first. Everything a receiver acts on is
    signed, so a forged brake status or path is caught like a forged speed.

    Raises:
        TypeError: an extension field that the message does not have (named).
    """
    unknown = set(extension) - set(EXTENSION_DEFAULTS)
    if unknown:
        raise TypeError(f"bsm_payload: no BSM field {', '.join(sorted(unknown))}")
    ext = [extension.get(name, default) for name, default in EXTENSION_DEFAULTS.items()]
    points = b"".join(_POINT.pack(*(getattr(p, f) for f in _POINT_FIELDS)) for p in path_history)
    return (_PAYLOAD.pack(temporary_id, msg_count, sec_mark, generation_time_ns, latitude, longitude, elevation,
                          speed, heading, accel_long, yaw_rate, length, width, brake_status, road_position)
            + _EXTENSION.pack(*ext) + struct.pack("<I", len(path_history)) + points)


def _name(common: str) -> x509.Name:
    return x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "ccc test PKI"),
                      x509.NameAttribute(NameOID.COMMON_NAME, common)])


def _cert(subject: str, key, issuer: str, issuer_key, not_before_s: float, not_after_s: float, ca: bool):
    builder = (x509.CertificateBuilder().subject_name(_name(subject)).issuer_name(_name(issuer))
               .public_key(key.public_key()).serial_number(x509.random_serial_number())
               .not_valid_before(_EPOCH + datetime.timedelta(seconds=not_before_s))
               .not_valid_after(_EPOCH + datetime.timedelta(seconds=not_after_s))
               .add_extension(x509.BasicConstraints(ca=ca, path_length=None), critical=True))
    return builder.sign(issuer_key, hashes.SHA256())


@dataclass
class Credentials:
    """A sender's signing key and certificate (DER)."""

    key: ec.EllipticCurvePrivateKey
    certificate_der: bytes

    def sign(self, payload: bytes) -> bytes:
        """ECDSA P-256 / SHA-256 signature (DER)."""
        return self.key.sign(payload, ec.ECDSA(hashes.SHA256()))


class CertificateAuthority:
    """The scenario's certificate authority. Times are seconds of the clock the BSMs are stamped with.

    Args:
        name: CA common name.
        valid_from_s, valid_until_s: the validity window of every certificate it issues.
    """

    def __init__(self, name: str = "ccc test CA", valid_from_s: float = 0.0, valid_until_s: float = 86400.0):
        self.name = name
        self.key = ec.generate_private_key(ec.SECP256R1())
        self.valid = (valid_from_s, valid_until_s)
        self.certificate = _cert(name, self.key, name, self.key, valid_from_s, valid_until_s, ca=True)

    def issue(self, subject: str, valid_from_s: float | None = None, valid_until_s: float | None = None
              ) -> Credentials:
        """A new key and certificate for ``subject``."""
        key = ec.generate_private_key(ec.SECP256R1())
        lo = self.valid[0] if valid_from_s is None else valid_from_s
        hi = self.valid[1] if valid_until_s is None else valid_until_s
        cert = _cert(subject, key, self.name, self.key, lo, hi, ca=False)
        return Credentials(key, cert.public_bytes(serialization.Encoding.DER))

    def write_trust_anchor(self, path: str | Path) -> None:
        """The CA certificate as PEM (what the truck trusts)."""
        Path(path).write_bytes(self.certificate.public_bytes(serialization.Encoding.PEM))


def write_credentials(cred: Credentials, key_path: str | Path, cert_path: str | Path) -> None:
    """Store a sender's key (PEM, unencrypted: test PKI) and certificate (DER)."""
    Path(key_path).write_bytes(cred.key.private_bytes(serialization.Encoding.PEM,
                                                      serialization.PrivateFormat.PKCS8,
                                                      serialization.NoEncryption()))
    Path(cert_path).write_bytes(cred.certificate_der)


def read_credentials(key_path: str | Path, cert_path: str | Path) -> Credentials:
    """Load what :func:`write_credentials` stored."""
    key = serialization.load_pem_private_key(Path(key_path).read_bytes(), password=None)
    return Credentials(key, Path(cert_path).read_bytes())


class BsmVerifier:
    """Checks BSM signatures against one trust anchor; certificates are verified once and cached.

    Args:
        trust_anchor_pem: the CA certificate (PEM bytes).
    """

    def __init__(self, trust_anchor_pem: bytes) -> None:
        self.ca = x509.load_pem_x509_certificate(trust_anchor_pem)
        self._cache: dict[bytes, tuple[object | None, str | None, float, float]] = {}

    def _certificate(self, der: bytes):
        digest = hashlib.sha256(der).digest()
        hit = self._cache.get(digest)
        if hit is not None:
            return hit
        try:
            cert = x509.load_der_x509_certificate(der)
        except ValueError:
            out = (None, "bad_certificate", 0.0, 0.0)
        else:
            out = (None, "untrusted_issuer", 0.0, 0.0)
            if cert.issuer == self.ca.subject:
                try:
                    self.ca.public_key().verify(cert.signature, cert.tbs_certificate_bytes,
                                                ec.ECDSA(cert.signature_hash_algorithm))
                    out = (cert.public_key(), None, (cert.not_valid_before_utc - _EPOCH).total_seconds(),
                           (cert.not_valid_after_utc - _EPOCH).total_seconds())
                except InvalidSignature:
                    out = (None, "untrusted_issuer", 0.0, 0.0)
        if len(self._cache) > 10000:
            self._cache.clear()
        self._cache[digest] = out
        return out

    def verify(self, payload: bytes, signature: bytes, certificate_der: bytes, generation_time_s: float
               ) -> str | None:
        """None when authentic, else the reason: unsigned, bad_certificate, untrusted_issuer,
        certificate_not_valid_at_generation_time, bad_signature."""
        if not signature or not certificate_der:
            return "unsigned"
        key, reason, lo, hi = self._certificate(bytes(certificate_der))
        if reason is not None:
            return reason
        if not lo <= generation_time_s <= hi:
            return "certificate_not_valid_at_generation_time"
        try:
            key.verify(bytes(signature), payload, ec.ECDSA(hashes.SHA256()))
        except InvalidSignature:
            return "bad_signature"
        return None


def create_run_pki(network, directory: str | Path, valid_until_s: float) -> Path | None:
    """The scenario's test PKI in ``directory``: ca.pem (the truck's trust anchor), a key + certificate per
    broadcaster when the scenario signs, and per attacker the credentials it signs with (an outsider's from
    a rogue CA the truck does not trust, an insider's = its target's). Returns the trust anchor path, or
    None when nothing is signed."""
    directory = Path(directory)
    sec = network.security
    if not sec.sign and not sec.attackers:
        return None
    directory.mkdir(parents=True, exist_ok=True)
    ca = CertificateAuthority(valid_from_s=0.0, valid_until_s=valid_until_s)
    ca.write_trust_anchor(directory / "ca.pem")
    issued = {}
    if sec.sign:
        for v in network.vehicles:
            if v.broadcasts:
                issued[v.index] = ca.issue(f"vehicle {v.index}")
                write_credentials(issued[v.index], directory / f"vehicle_{v.index}.key.pem",
                                  directory / f"vehicle_{v.index}.cert.der")
    rogue = CertificateAuthority(name="rogue CA", valid_until_s=valid_until_s)
    for n, atk in enumerate(sec.attackers):
        cred = issued.get(atk.impersonate) if atk.kind == "insider" else None
        cred = cred or rogue.issue(f"phantom {n}")
        write_credentials(cred, directory / f"attacker_{n}.key.pem", directory / f"attacker_{n}.cert.der")
    return directory / "ca.pem" if sec.sign else None
