"""Benchmark (issue 25): wall time of ``./ccc --help`` against ``python -c pass`` measured alongside, idle and
beside two CPU hogs (``yes > /dev/null``; this machine has 2 cores), and what ``--help`` imports.

Each command runs ROUNDS times, alternating, and the median is reported; the ratio to ``python -c pass`` says
what the CLI adds to an interpreter start on the same machine at the same moment, so it can be compared across
machines and loads. The issue's target is ``./ccc --help`` under 1 s.

Usage: . tools/env.sh && python benchmarks/bench_cli.py [--rounds N]
"""
import argparse
import statistics
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
HEAVY = ("numpy", "scipy", "matplotlib", "rclpy", "mcap", "rosbags", "yaml", "tqdm")


def wall(cmd: list[str]) -> float:
    t = time.perf_counter()
    subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=True)
    return time.perf_counter() - t


def measure(rounds: int) -> tuple[float, float]:
    """Median wall seconds of ``./ccc --help`` and of ``python -c pass`` (interleaved)."""
    ccc, bare = [], []
    for _ in range(rounds):
        ccc.append(wall([str(REPO / "ccc"), "--help"]))
        bare.append(wall([sys.executable, "-c", "pass"]))
    return statistics.median(ccc), statistics.median(bare)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=7)
    args = ap.parse_args()
    code = ("import sys; from ccc_ros.cli.main import build_parser; build_parser(); "
            f"print(','.join(m for m in {HEAVY!r} if m in sys.modules))")
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.strip()
    print(f"modules --help imports of {', '.join(HEAVY)}: {loaded or 'none'}")
    rows = []
    ccc, bare = measure(args.rounds)
    rows.append(("idle", ccc, bare))
    hogs = [subprocess.Popen(["yes"], stdout=subprocess.DEVNULL) for _ in range(2)]
    try:
        time.sleep(0.5)
        ccc, bare = measure(args.rounds)
        rows.append(("two `yes` hogs", ccc, bare))
    finally:
        for h in hogs:
            h.kill()
            h.wait()
    print(f"{'load':<16} {'./ccc --help [s]':>17} {'python -c pass [s]':>19} {'ratio':>6}   (median of {args.rounds})")
    for load, c, b in rows:
        print(f"{load:<16} {c:17.3f} {b:19.3f} {c / b:6.1f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
