#!/usr/bin/env bash
# Run every test of the workspace inside the built environment (called by `make test`).
set -euo pipefail
cd "$(dirname "$0")/.."
. tools/env.sh
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-OFF}"  # in-process tests: no network
export MPLBACKEND=Agg
exec python -m pytest "$@"
