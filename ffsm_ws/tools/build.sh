#!/usr/bin/env bash
# Build the colcon workspace ffsm_ws, unless nothing under ffsm_ws/src changed.
#   FFSM_FORCE_BUILD=1 build.sh     # build even if the stamp matches
#   extra arguments are passed to colcon build
set -euo pipefail
REPO_ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)"
WS="${REPO_ROOT}/ffsm_ws"
STAMP_DIR="${REPO_ROOT}/.stamps"
stamp="${STAMP_DIR}/build.sha256"

# shellcheck source=env.sh
source "${WS}/tools/env.sh"

# Stamp = contents and paths of every source file (tracked or not) + the venv stamp.
src_hash() {
  {
    cd "${REPO_ROOT}"
    find ffsm_ws/src -type f \
      ! -path '*/__pycache__/*' ! -name '*.pyc' \
      ! -path '*/.pytest_cache/*' ! -path '*/.ruff_cache/*' ! -path '*.egg-info/*' \
      -print0 | LC_ALL=C sort -z | xargs -0 sha256sum
    cat "${STAMP_DIR}/bootstrap.sha256" 2>/dev/null || true
    echo "FFSM_USE_SYSTEM_ROS=${FFSM_USE_SYSTEM_ROS:-0} $*"
  } | sha256sum | cut -d' ' -f1
}

want="$(src_hash "$@")"
if [[ "${FFSM_FORCE_BUILD:-0}" != "1" && -f "${stamp}" && -f "${WS}/install/local_setup.bash" \
      && "$(cat "${stamp}")" == "${want}" ]]; then
  echo "[build] ffsm_ws up to date (no source change)" >&2
  exit 0
fi

cd "${WS}"
rm -f "${stamp}"
colcon build --base-paths src --symlink-install \
  --cmake-args -DPython3_EXECUTABLE="$(command -v python3)" -DBUILD_TESTING=ON \
  --event-handlers console_cohesion- status- summary+ \
  "$@"
mkdir -p "${STAMP_DIR}"
echo "${want}" > "${stamp}"
