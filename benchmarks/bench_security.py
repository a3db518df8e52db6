"""Benchmark (issue 4): signature verification cost per BSM, CPU share for 10 senders at 10 Hz, and the
plausibility validation cost per message, on this machine.

Usage: . tools/env.sh && python benchmarks/bench_security.py
"""
import time

from cryptography.hazmat.primitives import serialization

from ccc_ros.security.signing import BsmVerifier, CertificateAuthority, bsm_payload
from ccc_ros.security.validation import BsmFields, BsmValidator


def per_call(fn, n):
    t = time.perf_counter()
    for k in range(n):
        fn(k)
    return (time.perf_counter() - t) / n


def main():
    ca = CertificateAuthority(valid_until_s=1e6)
    verifier = BsmVerifier(ca.certificate.public_bytes(serialization.Encoding.PEM))
    senders = [ca.issue(f"vehicle {k}") for k in range(10)]
    payloads = [bsm_payload(k, 0, 0, k * 100_000_000, 42.0, -83.0, 0.0, 20.0, 90.0, 0.0, 0.0, 4.5, 1.8, 0, 10.0 * k)
                for k in range(1000)]
    sigs = [senders[k % 10].sign(p) for k, p in enumerate(payloads)]
    sign = per_call(lambda k: senders[k % 10].sign(payloads[k]), 1000)
    verify = per_call(lambda k: verifier.verify(payloads[k], sigs[k], senders[k % 10].certificate_der, 1.0), 1000)
    fresh = BsmVerifier(ca.certificate.public_bytes(serialization.Encoding.PEM))
    cold = per_call(lambda k: fresh.verify(payloads[k], sigs[k], senders[k].certificate_der, 1.0), 10)
    val = BsmValidator()
    msgs = [BsmFields(k % 10, (k // 10) % 128, 0, 0.1 * (k // 10), 0.1 * (k // 10) + 0.01, 42.0, -83.0, 20.0, 90.0,
                      0.0, 4.5, 1.8, 100.0 * (k % 10) + 2.0 * (k // 10)) for k in range(20000)]
    check = per_call(lambda k: val.check(msgs[k]), 20000)
    print(f"sign (ECDSA P-256)                 {sign * 1e6:8.1f} us per BSM")
    print(f"verify, certificate cached         {verify * 1e6:8.1f} us per BSM")
    print(f"verify, first message of a sender  {cold * 1e6:8.1f} us (certificate chain checked once)")
    print(f"validation (plausibility)          {check * 1e6:8.1f} us per BSM ({val.accepted} accepted)")
    print(f"CPU share, 10 senders x 10 Hz      {100 * (verify + check) * 100:8.2f} % of one core")


if __name__ == "__main__":
    main()
