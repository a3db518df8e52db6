#!/usr/bin/env bash
# Run every test of the workspace inside the built environment (called by `make test`).
set -euo pipefail
cd "$(dirname "$0")/.."
. tools/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-OFF}"  # in-process tests: no network
export MPLBACKEND=Agg
# Two pytest workers (pytest-xdist), a test file each at a time: the graph tests are wall-clock bound on our
# 2 cores (a lockstep graph keeps about 1.4 busy), so a unit-test file beside a graph one nearly halves the
# suite's time (10 min 13 s serial, 6 min 56 s with two workers, same machine and commit). CCC_TEST_JOBS=0 runs
# it in one process; module fixtures stay per file, so a graph a file starts once runs once.
exec python -m pytest -n "${CCC_TEST_JOBS:-2}" --dist loadfile "$@"
