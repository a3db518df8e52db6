#!/usr/bin/env bash
# Bootstrap the workspace: .venv with the pinned wheels, the cmake fix-up, colcon build.
# Idempotent and fast when nothing changed (each step is skipped when its inputs are unchanged).
set -euo pipefail
cd "$(dirname "$0")/.."
VENV="$PWD/.venv"
PYTHON="${PYTHON:-python3}"

if [ ! -x "$VENV/bin/python" ] || ! cmp -s requirements.lock "$VENV/.requirements.lock"; then
  echo "[bootstrap] creating $VENV from requirements.lock (about a minute on a fresh machine)"
  "$PYTHON" -m venv "$VENV"
  "$VENV/bin/pip" install -q --disable-pip-version-check -r requirements.lock
  # The exported *_rosidl_generator_py cmake targets name the wheel build host's Python include dirs.
  PYINC=$("$VENV/bin/python" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')
  NPINC=$("$VENV/bin/python" -c 'import numpy; print(numpy.get_include())')
  # (grep finds nothing in a venv fixed up before, when only the lock changed: that is not an error)
  { grep -rl /opt/python/cp311-cp311 "$VENV"/share/*/cmake/*.cmake 2>/dev/null || true; } | xargs -r sed -i \
    "s|/opt/python/cp311-cp311/include/python3.11|$PYINC|g; s|/opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include|$NPINC|g"
  cp requirements.lock "$VENV/.requirements.lock"
  rm -rf build install
fi

# Rebuild when a package's build inputs changed (python sources are symlinked and need no rebuild).
inputs=$(find ccc_msgs ccc_ros/setup.py ccc_ros/setup.cfg ccc_ros/package.xml sim_node/setup.py \
  sim_node/setup.cfg sim_node/package.xml ccc_studies/setup.py ccc_studies/setup.cfg ccc_studies/package.xml \
  colcon.meta -type f -newer install/.built 2>/dev/null | head -1 || true)
if [ ! -f install/.built ] || [ -n "$inputs" ]; then
  echo "[bootstrap] colcon build"
  mkdir -p log
  export VIRTUAL_ENV="$VENV" PATH="$VENV/bin:$PATH" AMENT_PREFIX_PATH="$VENV"
  "$VENV/bin/colcon" --log-base log build --symlink-install --metas colcon.meta \
    --event-handlers console_cohesion- summary- status- terminal_title- > log/colcon-build.txt 2>&1 \
    || { cat log/colcon-build.txt; echo "[bootstrap] colcon build failed (log/colcon-build.txt)"; exit 1; }
  touch install/.built
fi
